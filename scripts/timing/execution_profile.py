"""Where a grasp execution's physics time goes: MuJoCo's own timers over whole scripted trials.

For each object and pose: settle, plan the scripted grasps
(benchmark.execution.scripted_trial.plan_scripted_grasps), execute them, and read mjData.timer: the
share of mj_step spent in collision detection (broad and narrow phase), the constraint solver and
the rest, with the object's collision geom count and the mean number of contacts per step; and
the share of the execution's wall time that is not mj_step: the IK check (the plan) and the
Python around the steps (the executor's per-control-period work: targets, state checks, stop
rules). Timers are wall clock: on a shared machine compare shares, not seconds.

    OMP_NUM_THREADS=1 MENAGERIE_ROOT=../shared/menagerie YCB_ROOT=../shared/ycb \\
        python scripts/timing/execution_profile.py --objects gelatin,mug,clamp --poses 2
"""

from __future__ import annotations

import argparse
import time

import mujoco

from assets.ycb.build import build_object
from assets.ycb.catalog import load_catalog
from benchmark.execution.executor import GraspExecutor
from benchmark.execution.scripted_trial import plan_scripted_grasps
from benchmark.sim.scene import Scene, object_pose

TIMERS = {
    "step": mujoco.mjtTimer.mjTIMER_STEP,
    "collision": mujoco.mjtTimer.mjTIMER_POS_COLLISION,
    "solver": mujoco.mjtTimer.mjTIMER_CONSTRAINT,
}


def _count_contacts(model: mujoco.MjModel, data: mujoco.MjData, counts: list[int]) -> None:
    counts.append(data.ncon)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", default="gelatin,mug,clamp", help="catalogue selector")
    parser.add_argument("--poses", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    print(
        "| object | pose | outcome | hull geoms | contacts / step | wall s | steps | "
        "collision | solver | rest | ik / wall | python / wall |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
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
            contacts: list[int] = []
            mujoco.set_mjcb_control(lambda m, d, c=contacts: _count_contacts(m, d, c))
            try:
                t0 = time.perf_counter()
                result = executor.execute(grasps)
                wall = time.perf_counter() - t0
            finally:
                mujoco.set_mjcb_control(None)
            spent = {k: scene.data.timer[v].duration for k, v in TIMERS.items()}
            step = spent["step"] or float("nan")
            rest = step - spent["collision"] - spent["solver"]
            ik = result.timings_s["ik"]
            n_hulls = len(built.hulls)
            per_step = sum(contacts) / max(1, len(contacts))
            print(
                f"| {spec.name} | {pose_index} | {result.reason or 'success'} | {n_hulls} | "
                f"{per_step:.1f} | {wall:.2f} | {scene.data.timer[TIMERS['step']].number} | "
                f"{spent['collision'] / step:.0%} | {spent['solver'] / step:.0%} | "
                f"{rest / step:.0%} | {ik / wall:.0%} | {(wall - ik - step) / wall:.0%} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
