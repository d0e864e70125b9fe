"""Physics sanity suite: the scripted grasp (full object geometry) on every object and pose.

For each object and pose the object is dropped and settled, benchmark.execution.scripted_grasps
ranks grasps on its complete visual mesh, and the executor runs the first feasible one
(benchmark.execution.executor).
Writes <out>.csv (one row per trial) and <out>.md (object x pose table, with this command line).
This file, its result results/oracle_suite.md and that table's title keep the name from when
these grasps were called "oracle grasps"; they have nothing to do with the gpd+oracle methods.

    OMP_NUM_THREADS=1 MENAGERIE_ROOT=../shared/menagerie YCB_ROOT=../shared/ycb MUJOCO_GL=egl \
        python scripts/experiments/oracle_suite.py --objects all --poses 10 \
        --out results/oracle_suite
"""

from __future__ import annotations

import argparse
import csv
import shlex
import sys
import time
from pathlib import Path

from tqdm import tqdm

from assets.ycb.build import build_object
from assets.ycb.catalog import load_catalog
from benchmark.execution.executor import SUCCESS_CRITERION
from benchmark.execution.scripted_trial import run_scripted_grasp

COLUMNS = (
    "object",
    "pose",
    "success",
    "reason",
    "executed_rank",
    "n_candidates",
    "n_infeasible",
    "lift_height_m",
    "displacement_before_close_m",
    "touches_left_pad",
    "touches_right_pad",
    "wall_s",
    "detail",
)
SHORT = {"pushed": "P", "missed": "M", "slipped": "S", "unstable": "U", "infeasible": "I"}


def _markdown(rows: list[dict], n_poses: int, command: str) -> str:
    objects = list(dict.fromkeys(r["object"] for r in rows))
    header = "| object | " + " | ".join(str(k) for k in range(n_poses)) + " | success |"
    lines = [
        "# Oracle grasp suite",
        "",
        f"Command: `{command}`",
        "",
        "Each cell is one trial: `ok` = success, otherwise the failure reason "
        "(P pushed, M missed, S slipped, U unstable, I infeasible).",
        "",
        f"Success criterion: {SUCCESS_CRITERION}",
        "",
        header,
        "|---|" + "---|" * n_poses + "---|",
    ]
    for name in objects:
        trials = sorted((r for r in rows if r["object"] == name), key=lambda r: r["pose"])
        cells = ["ok" if r["success"] else SHORT.get(r["reason"], "?") for r in trials]
        wins = sum(bool(r["success"]) for r in trials)
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {wins}/{len(trials)} |")
    total = sum(bool(r["success"]) for r in rows)
    lines += ["", f"Overall: {total}/{len(rows)} trials."]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--objects", default="all", help="catalogue selector (default: all)")
    parser.add_argument("--poses", type=int, default=10, help="poses 0..N-1 (default 10)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/oracle_suite"))
    parser.add_argument(
        "--frames-dir", type=Path, default=None, help="save result.json + frames.png per trial"
    )
    args = parser.parse_args()
    command = "python " + " ".join(shlex.quote(a) for a in sys.argv)

    specs = load_catalog().select(args.objects)
    built = [build_object(spec, progress=True) for spec in tqdm(specs, desc="build")]
    rows: list[dict] = []
    with tqdm(total=len(built) * args.poses, desc="trials") as bar:
        for obj in built:
            for pose in range(args.poses):
                out_dir = None
                if args.frames_dir is not None:
                    out_dir = args.frames_dir / f"{obj.spec.name}_pose{pose}"
                t0 = time.perf_counter()
                summary = run_scripted_grasp(obj, pose, args.seed, "scripted", out_dir)
                row = {key: summary.get(key) for key in COLUMNS}
                row.update(object=obj.spec.name, pose=pose, wall_s=time.perf_counter() - t0)
                rows.append(row)
                bar.set_postfix_str(f"{obj.spec.name} {pose}: {row['reason'] or 'ok'}")
                bar.update()

    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.with_suffix(".csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    args.out.with_suffix(".md").write_text(_markdown(rows, args.poses, command))
    print(_markdown(rows, args.poses, command))


if __name__ == "__main__":
    main()
