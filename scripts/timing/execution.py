"""Wall time of one grasp execution (IK check, pre-grasp, approach, close, lift, hold).

A 5 x 8 x 12 cm, 0.2 kg box at the workspace centre, grasped top-down across its 5 cm side; the
scene is built and settled outside the timed part. Prints the median and spread of each phase.

    OMP_NUM_THREADS=1 MENAGERIE_ROOT=../shared/menagerie python scripts/timing/execution.py --runs 7
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

import numpy as np

from benchmark.execution.executor import GraspExecutor
from benchmark.sim.scene import ObjectPose, Scene
from grasping.grasp import Grasp

BOX_MJCF = (
    "<mujoco><worldbody><body name='object'><freejoint/>"
    "<geom type='box' size='0.025 0.04 0.06' pos='0 0 0.06' mass='0.2' condim='4'/>"
    "</body></worldbody></mujoco>"
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=7)
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        mjcf = Path(tmp) / "box.xml"
        mjcf.write_text(BOX_MJCF)
        scene = Scene(mjcf)
    executor = GraspExecutor(scene)
    rotation = np.column_stack([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    grasp = Grasp(np.array([0.55, 0.0, 0.085]), rotation, width_m=0.05, score=1.0)

    timings: dict[str, list[float]] = {}
    sim_s: list[float] = []
    for _ in range(args.runs):
        scene.reset(ObjectPose(index=0, seed=0, x_m=0.55, y_m=0.0, yaw_rad=0.0))
        scene.settle()
        t_sim = scene.data.time
        result = executor.execute([grasp])
        if not result.success:
            raise SystemExit(f"benchmark grasp failed ({result.reason}: {result.detail})")
        sim_s.append(scene.data.time - t_sim)
        for key, value in result.timings_s.items():
            timings.setdefault(key, []).append(value)

    print(f"{args.runs} runs, {statistics.median(sim_s):.2f} s simulated each")
    for key, values in timings.items():
        print(
            f"{key:>9}: median {statistics.median(values) * 1e3:7.1f} ms "
            f"(min {min(values) * 1e3:.1f}, max {max(values) * 1e3:.1f})"
        )
    total = statistics.median(timings["total"])
    print(f"real-time factor: {statistics.median(sim_s) / total:.1f}x")


if __name__ == "__main__":
    main()
