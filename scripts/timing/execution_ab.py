"""Execution stage, this checkout against a baseline copy: same outcome, and the time ratio.

For each object and pose (seed 0, method gpd, as `bench run` builds them) the ranked grasps are
detected once; then the trial's execution (IK checks of the top 5, approach, close, lift, hold)
runs from the same settled state with the baseline's GraspExecutor and this checkout's, in
alternating order, `--repeats` times. Prints per trial whether the outcome is identical (result
fields, the executed grasp, the final MuJoCo qpos bit for bit) and the median new/old time ratio,
then the median ratio over all runs. The baseline is benchmark/execution/executor.py and ik.py at a
git
revision, e.g. the one before the change:

    OMP_NUM_THREADS=1 MENAGERIE_ROOT=../shared/menagerie YCB_ROOT=../shared/ycb MUJOCO_GL=egl \\
        python scripts/timing/execution_ab.py --baseline-rev d15134f \\
        --objects 001_chips_can,025_mug,021_bleach_cleanser,052_extra_large_clamp --repeats 3
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType
from typing import Any

from benchmark.run.threads import limit_threads

REPO = Path(__file__).resolve().parents[2]

limit_threads(1)

import mujoco  # noqa: E402

import benchmark.execution.executor as new_execution  # noqa: E402
from assets.ycb.build import build_object  # noqa: E402
from assets.ycb.catalog import load_catalog  # noqa: E402
from benchmark.methods.pipeline import complete_and_detect, snapshot_cloud  # noqa: E402
from benchmark.methods.registry import resolve_method  # noqa: E402
from benchmark.run.trial import TrialRunner  # noqa: E402
from benchmark.sim.world import WorldConfig  # noqa: E402


def load_baseline(folder: Path) -> ModuleType:
    """The baseline execution module, importing the baseline ik module as benchmark.execution.ik."""

    def load(name: str, path: Path) -> ModuleType:
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None:
            raise SystemExit(f"cannot load {path}: copy execution.py and ik.py there first")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        return module

    current_ik = sys.modules["benchmark.execution.ik"]
    sys.modules["benchmark.execution.ik"] = load("baseline_ik", folder / "ik.py")
    try:
        return load("baseline_execution", folder / "execution.py")
    finally:
        sys.modules["benchmark.execution.ik"] = current_ik


def _baseline_folder(rev: str) -> Path:
    """benchmark/execution/executor.py and ik.py at git revision `rev`, in a temporary folder."""
    folder = Path(tempfile.mkdtemp(prefix="old_exec-"))
    for name in ("execution.py", "ik.py"):
        blob = subprocess.run(
            ["git", "show", f"{rev}:benchmark/{name}"], cwd=REPO, check=True, capture_output=True
        ).stdout
        (folder / name).write_bytes(blob)
    return folder


def run_once(runner: TrialRunner, state: mujoco.MjData, grasps: list, executor: Any) -> tuple:
    """(seconds, outcome) of one execution from the settled `state`."""
    scene = runner.world.scene
    mujoco.mj_copyData(scene.data, scene.model, state)
    t0 = time.perf_counter()
    r = executor.execute(grasps)
    seconds = time.perf_counter() - t0
    grasp = None if r.grasp is None else (r.grasp.position_world.tobytes(), r.grasp.width_m)
    outcome = (
        r.success,
        r.reason,
        r.executed_rank,
        r.n_infeasible,
        tuple(r.infeasible_reasons),
        r.lift_height_m,
        r.detail,
        grasp,
        r.flipped,
        scene.data.qpos.tobytes(),
    )
    return seconds, outcome


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--baseline-rev", required=True, help="git revision of the old modules")
    parser.add_argument("--objects", default="001_chips_can,025_mug,021_bleach_cleanser")
    parser.add_argument("--poses", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    baseline = load_baseline(_baseline_folder(args.baseline_rev))
    catalog = load_catalog()
    method = resolve_method("gpd")
    ratios: list[float] = []
    old_s: list[float] = []
    new_s: list[float] = []
    all_identical = True
    for object_id in args.objects.split(","):
        built = build_object(catalog.resolve(object_id), None, WorldConfig().build)
        runner = TrialRunner(built, [method], WorldConfig(), None)
        executors = {
            "old": baseline.GraspExecutor(runner.world.scene),
            "new": new_execution.GraspExecutor(runner.world.scene),
        }
        for pose in range(args.poses):
            prepared = runner.prepare(pose, 0)
            partial, camera = snapshot_cloud(prepared.snapshot)
            context = runner._context(prepared, camera)
            grasps = complete_and_detect(method, runner.detectors["gpd"], partial, context).grasps
            trial_ratios, identical = [], True
            for i in range(args.repeats):
                order = ("old", "new") if i % 2 == 0 else ("new", "old")
                runs = {k: run_once(runner, prepared.state, grasps, executors[k]) for k in order}
                identical &= runs["old"][1] == runs["new"][1]
                old_s.append(runs["old"][0])
                new_s.append(runs["new"][0])
                trial_ratios.append(runs["new"][0] / runs["old"][0])
            ratios += trial_ratios
            all_identical &= identical
            reason = runs["new"][1][1] or "success"
            print(
                f"{object_id:24s} pose {pose}  identical {identical!s:5s}  {reason:10s} "
                f"old {statistics.median(old_s[-args.repeats :]):.3f} s  "
                f"new {statistics.median(new_s[-args.repeats :]):.3f} s  "
                f"ratio {statistics.median(trial_ratios):.3f}"
            )
        runner.close()
    print(
        f"all identical: {all_identical}; median old {statistics.median(old_s):.3f} s, new "
        f"{statistics.median(new_s):.3f} s; median ratio new/old {statistics.median(ratios):.3f} "
        f"over {len(ratios)} paired runs"
    )


if __name__ == "__main__":
    main()
