"""Where an execution's simulated seconds and step time go: per phase and per contact-pair kind.

For each object and pose: settle, plan the scripted grasps
(benchmark.execution.scripted_trial.plan_scripted_grasps) and execute them with a Recorder that,
after every control period, notes the simulated time, the period's wall time and the contacts by
pair kind (object-table, object-gripper, object-arm, gripper-table, robot-robot, other). Prints
one table per phase (the segments between the executor's snapshots: to pre-grasp, approach,
close, lift, hold) with its simulated seconds, its share of the wall time, the wall time per
step and the mean contacts per step of each kind, summed over all trials; and MuJoCo's
collision / solver shares of the whole.

    OMP_NUM_THREADS=1 MENAGERIE_ROOT=../shared/menagerie YCB_ROOT=../shared/ycb \\
        python scripts/timing/execution_phases.py --objects all --poses 2
"""

from __future__ import annotations

import argparse
import collections
import time

import mujoco
import numpy as np

from assets.kinova_gen3.robot import GRIPPER_PREFIX
from assets.ycb.build import build_object
from assets.ycb.catalog import load_catalog
from benchmark.execution.executor import GraspExecutor
from benchmark.execution.scripted_trial import plan_scripted_grasps
from benchmark.sim.scene import TABLE_GEOM, Scene, object_pose

# The executor's snapshot labels -> the phase that begins there (the dwells belong to the motion
# before them).
NEXT_PHASE = {
    "start": "to pre-grasp",
    "pre-grasp": "approach",
    "grasp": "close",
    "closed": "lift",
    "lifted": "hold",
}
PHASES = tuple(NEXT_PHASE.values())
KINDS = ("object-table", "object-gripper", "object-arm", "gripper-table", "robot-robot", "other")


class PhaseRecorder:
    """Per phase: simulated s, wall s, steps and contacts by pair kind (a Recorder that only
    reads the data)."""

    def __init__(self, model: mujoco.MjModel, object_body: int, steps_per_tick: int) -> None:
        self.steps_per_tick = steps_per_tick
        body_name = [model.body(int(b)).name for b in model.geom_bodyid]
        self.part = np.array(
            [
                "object"
                if model.geom_bodyid[g] == object_body
                else "table"
                if model.geom(g).name in (TABLE_GEOM, "floor")
                else "gripper"
                if body_name[g].startswith(GRIPPER_PREFIX)
                else "arm"
                for g in range(model.ngeom)
            ]
        )
        self.phase = ""
        self.sim_s: dict[str, float] = collections.Counter()
        self.wall_s: dict[str, float] = collections.Counter()
        self.steps: dict[str, int] = collections.Counter()
        self.contacts: dict[tuple[str, str], float] = collections.Counter()
        self._t = time.perf_counter()
        self._sim = 0.0

    def _kind(self, a: str, b: str) -> str:
        pair = {a, b}
        if pair == {"object", "table"}:
            return "object-table"
        if "object" in pair:
            return f"object-{(pair - {'object'}).pop()}" if len(pair) == 2 else "other"
        if pair == {"gripper", "table"}:
            return "gripper-table"
        return "robot-robot" if pair <= {"gripper", "arm"} else "other"

    def snap(self, data: mujoco.MjData, label: str) -> None:
        self.phase = NEXT_PHASE.get(label, "")
        self._t, self._sim = time.perf_counter(), data.time

    def tick(self, data: mujoco.MjData) -> None:
        now = time.perf_counter()
        self.wall_s[self.phase] += now - self._t
        self.sim_s[self.phase] += data.time - self._sim
        self.steps[self.phase] += self.steps_per_tick
        for c in data.contact[: data.ncon]:
            kind = self._kind(self.part[c.geom1], self.part[c.geom2])
            self.contacts[(self.phase, kind)] += self.steps_per_tick
        self._t, self._sim = time.perf_counter(), data.time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", default="all", help="catalogue selector")
    parser.add_argument("--poses", type=int, default=2)
    parser.add_argument("--seed", type=int, default=1000, help="pose seed (not a table's)")
    args = parser.parse_args()

    totals: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    timers = collections.Counter()
    trials = 0
    for spec in load_catalog().select(args.objects):
        built = build_object(spec)
        scene = Scene(built.mjcf_path)
        executor = GraspExecutor(scene)
        for pose_index in range(args.poses):
            scene.reset(object_pose(pose_index, args.seed, scene.config.workspace))
            scene.settle()
            grasps = plan_scripted_grasps(scene, spec.id, pose_index, args.seed)
            for timer in scene.data.timer:
                timer.duration, timer.number = 0.0, 0
            nstep = max(1, round(executor.config.control_period_s / scene.model.opt.timestep))
            rec = PhaseRecorder(scene.model, scene.object_body_id, nstep)
            result = executor.execute(grasps, rec)
            trials += 1
            print(f"{spec.name} pose {pose_index}: {result.reason or 'success'}", flush=True)
            for key in ("sim_s", "wall_s", "steps"):
                totals[key].update(getattr(rec, key))
            totals["contacts"].update(rec.contacts)
            for name in ("STEP", "POS_COLLISION", "CONSTRAINT"):
                timers[name] += scene.data.timer[
                    getattr(mujoco.mjtTimer, f"mjTIMER_{name}")
                ].duration

    wall = sum(totals["wall_s"].values())
    print(f"\n{trials} trials, {wall / trials:.3f} s execution wall per trial (ik excluded)")
    print("| phase | sim s / trial | wall share | us / step | " + " | ".join(KINDS) + " |")
    print("|---|---|---|---|" + "---|" * len(KINDS))
    for phase in PHASES:
        steps = max(1, totals["steps"][phase])
        per_kind = [totals["contacts"][(phase, k)] / steps for k in KINDS]
        print(
            f"| {phase} | {totals['sim_s'][phase] / trials:.2f} | "
            f"{totals['wall_s'][phase] / wall:.0%} | {1e6 * totals['wall_s'][phase] / steps:.0f} | "
            + " | ".join(f"{v:.1f}" for v in per_kind)
            + " |"
        )
    step = timers["STEP"] or float("nan")
    print(
        f"\nmj_step: collision {timers['POS_COLLISION'] / step:.0%}, "
        f"solver {timers['CONSTRAINT'] / step:.0%}"
    )


if __name__ == "__main__":
    main()
