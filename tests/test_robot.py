"""The composed Gen3 + 2F-85: mount pose, physics fixes, and the error when models are missing."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from assets.kinova_gen3 import robot
from benchmark.sim.camera import camera_intrinsics


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return robot.build_robot_spec().compile()


def _site_pose(data: mujoco.MjData, name: str) -> tuple[np.ndarray, np.ndarray]:
    site = data.site(name)
    return site.xpos.copy(), site.xmat.reshape(3, 3).copy()


def test_gripper_mounted_at_documented_pose(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    robot.set_arm_configuration(model, data, robot.HOME_QPOS, robot.GRIPPER_CTRL_OPEN)
    mujoco.mj_forward(model, data)
    flange_pos, flange_rot = _site_pose(data, robot.FLANGE_SITE)
    tcp_pos, _ = _site_pose(data, robot.TCP_SITE)
    # Flange site at bracelet z = -0.061525 (z out of the flange), gripper base at z = -0.06149039,
    # pinch 0.145 m past the base along the same axis.
    expected = np.array([0.0, 0.0, 0.145 - (0.061525 - 0.06149039)])
    np.testing.assert_allclose(flange_rot.T @ (tcp_pos - flange_pos), expected, atol=1e-6)

    # The base's rotation in the bracelet frame is exactly the mount quaternion: attach_body's
    # own 90-degree turn from 2f85.xml was reset.
    bracelet = data.body("bracelet_link")
    base = data.body(robot.GRIPPER_PREFIX + "base")
    rot_mount = np.zeros(9)
    quat = np.array(robot.GRIPPER_MOUNT_QUAT) / np.linalg.norm(robot.GRIPPER_MOUNT_QUAT)
    mujoco.mju_quat2Mat(rot_mount, quat)
    relative = bracelet.xmat.reshape(3, 3).T @ base.xmat.reshape(3, 3)
    np.testing.assert_allclose(relative, rot_mount.reshape(3, 3), atol=1e-9)
    offset = bracelet.xmat.reshape(3, 3).T @ (base.xpos - bracelet.xpos)
    np.testing.assert_allclose(offset, robot.GRIPPER_MOUNT_POS, atol=1e-9)


def test_physics_fixes_applied(model: mujoco.MjModel) -> None:
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert model.opt.impratio == pytest.approx(10.0)
    assert np.all(model.body_gravcomp[1:] == 1.0)
    base, shoulder = model.body("base_link").id, model.body("shoulder_link").id
    pairs = {tuple(sorted(divmod(int(sig), 1 << 16))) for sig in model.exclude_signature}
    assert tuple(sorted((base, shoulder))) in pairs
    assert model.mesh(robot.GRIPPER_PREFIX + "base") is not None
    with pytest.raises(KeyError):
        model.mesh(robot.GRIPPER_PREFIX + "base_mount")


@pytest.mark.parametrize("qpos", [robot.HOME_QPOS, robot.OBSERVATION_QPOS])
def test_arm_holds_pose_without_self_contact(model: mujoco.MjModel, qpos: tuple) -> None:
    data = mujoco.MjData(model)
    robot.set_arm_configuration(model, data, qpos, robot.GRIPPER_CTRL_OPEN)
    mujoco.mj_forward(model, data)
    start, _ = _site_pose(data, robot.TCP_SITE)
    for _ in range(int(1.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    end, _ = _site_pose(data, robot.TCP_SITE)
    assert np.linalg.norm(end - start) < 1e-3
    assert data.ncon == 0


def test_depth_camera_intrinsics(model: mujoco.MjModel) -> None:
    cam = robot.DepthCameraSpec()
    cam_id = model.cam(robot.DEPTH_CAMERA).id
    assert tuple(model.cam_resolution[cam_id]) == (cam.width, cam.height)
    K = camera_intrinsics(model, cam_id)
    assert K.fovx_deg == pytest.approx(87.0)
    assert K.fovy_deg == pytest.approx(58.0)
    assert (K.cx, K.cy) == (cam.width / 2, cam.height / 2)
    assert model.vis.global_.offwidth >= cam.width


def test_missing_menagerie_says_how_to_get_it(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("MENAGERIE_ROOT", str(tmp_path))
    with pytest.raises(robot.MenagerieError, match="MENAGERIE_ROOT"):
        robot.build_robot_spec()
