"""Find the arm's observation pose: the wrist D430 at a chosen point, looking at the workspace.

Prints the joint angles that assets/kinova_gen3/robot.py freezes as OBSERVATION_QPOS.

    MENAGERIE_ROOT=../shared/menagerie python scripts/tools/find_observation_pose.py
"""

from __future__ import annotations

import argparse

import mink
import numpy as np

from assets.kinova_gen3.robot import (
    ARM_JOINTS,
    DEPTH_CAMERA_SITE,
    HOME_QPOS,
    arm_qpos_adr,
    build_robot_spec,
)
from benchmark.perception.sensor import look_at


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--eye", type=float, nargs=3, default=[0.25, 0.0, 0.45])
    parser.add_argument("--target", type=float, nargs=3, default=[0.55, 0.0, 0.05])
    args = parser.parse_args()

    model = build_robot_spec().compile()
    configuration = mink.Configuration(model)
    q = configuration.q.copy()
    q[arm_qpos_adr(model)] = HOME_QPOS
    configuration.update(q)

    eye, target = np.array(args.eye), np.array(args.target)
    rotation = look_at(eye, target)[:3, :3]
    task = mink.FrameTask(DEPTH_CAMERA_SITE, "site", position_cost=1.0, orientation_cost=1.0)
    task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(rotation), eye))
    posture = mink.PostureTask(model, cost=1e-3)
    posture.set_target(q)
    limits = [mink.ConfigurationLimit(model)]
    for _ in range(2000):
        velocity = mink.solve_ik(configuration, [task, posture], 0.01, "daqp", 1e-3, limits=limits)
        configuration.integrate_inplace(velocity, 0.01)
    error = task.compute_error(configuration)
    qpos_arm = configuration.q[arm_qpos_adr(model)]
    print(
        "position error (m):",
        np.linalg.norm(error[:3]),
        "orientation error (rad):",
        np.linalg.norm(error[3:]),
    )
    print("OBSERVATION_QPOS = (" + ", ".join(f"{v:.8f}" for v in qpos_arm) + ")")
    print(dict(zip(ARM_JOINTS, np.round(qpos_arm, 4), strict=True)))


if __name__ == "__main__":
    main()
