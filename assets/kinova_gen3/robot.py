"""The project's robot: Menagerie's Kinova Gen3 with a Robotiq 2F-85, a wrist D430 and a TCP site.

Everything is composed with MjSpec from the official `mujoco-menagerie` models; no Menagerie file is
copied into this repository. Offline, `MENAGERIE_ROOT` points the package at a local copy.

Frames
- `bracelet_link`: the Gen3's last link. Its -z axis points out of the flange.
- `pinch_site` (Menagerie, on the flange) and `gripper/pinch` (Menagerie, 0.145 m past the 2F-85
  base along the gripper axis). The TCP is the latter: the point between the finger pads.
- `wrist_depth`: the simulated RealSense D430. MuJoCo cameras look along their -z axis with +y up
  in the image; it sits where the Gen3 vision module has its sensors, looking along the approach.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from assets.errors import UserError

# Mount of the 2F-85 on the Gen3 bracelet (Menagerie kinova_gen3 README): the 2F-85's own
# `base_mount` coupling is left out because the Gen3's interface module replaces it.
GRIPPER_MOUNT_POS = (0.0, 0.0, -0.06149039)
GRIPPER_MOUNT_QUAT = (0.0, -1.0, 1.0, 0.0)
GRIPPER_PREFIX = "gripper/"

ARM_JOINTS = tuple(f"joint_{i}" for i in range(1, 8))
GRIPPER_ACTUATOR = GRIPPER_PREFIX + "fingers_actuator"
GRIPPER_CTRL_OPEN = 0.0
GRIPPER_CTRL_CLOSED = 255.0
TCP_SITE = GRIPPER_PREFIX + "pinch"
LEFT_PADS = (GRIPPER_PREFIX + "left_pad1", GRIPPER_PREFIX + "left_pad2")
RIGHT_PADS = (GRIPPER_PREFIX + "right_pad1", GRIPPER_PREFIX + "right_pad2")
# The pads have contact priority 1 in Menagerie, so their condim decides every pad-object
# contact; 4 adds torsional friction (Menagerie's 3 has none), see docs/physics.md.
PAD_CONDIM = 4
FLANGE_SITE = "pinch_site"
DEPTH_CAMERA = "wrist_depth"
# A site at the camera's pose, so that mink (which targets bodies, geoms and sites) can aim it.
DEPTH_CAMERA_SITE = "wrist_depth_site"

# gen3.xml `home` keyframe (7 arm joints, rad). Keyframes of the bare arm stop being valid once
# the gripper adds joints, so the values live here.
HOME_QPOS = (0.0, 0.26179939, 3.14159265, -2.26892803, 0.0, 0.95993109, 1.57079633)

# Observation pose (rad): the wrist camera 0.5 m from the middle of the workspace, looking down
# at it at 53 degrees. Found once with mink IK by scripts/tools/find_observation_pose.py (camera at
# (0.25, 0, 0.45) m looking at (0.55, 0, 0.05) m, image up = world up) and frozen here so that
# every trial starts from the same joint configuration, as on the real robot.
OBSERVATION_QPOS = (
    0.00591991,
    -0.45963744,
    3.14499606,
    -2.40235324,
    -0.00791615,
    -0.55540917,
    1.58560459,
)


@dataclass(frozen=True)
class DepthCameraSpec:
    """The simulated D430 depth stream as mounted on the wrist: 848x480 at 87 x 58 degrees.

    The MuJoCo camera gets explicit intrinsics (`focal_pixel`, `sensor_size`), so it renders the
    D430's non-square field of view exactly: f_px = 0.5 * size / tan(fov / 2) on each axis.
    """

    width: int = 848
    height: int = 480
    hfov_deg: float = 87.0
    vfov_deg: float = 58.0
    # The D430's OV9282 imagers have 3 um pixels; only the ratio to the focal length matters.
    pixel_pitch_m: float = 3e-6
    # In bracelet_link: beside the Gen3 colour camera (Menagerie `wrist`), same orientation.
    pos: tuple[float, float, float] = (0.0, -0.05639, -0.058475)
    quat: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    @property
    def focal_px(self) -> tuple[float, float]:
        """(fx, fy) in pixels."""
        return (
            0.5 * self.width / math.tan(math.radians(self.hfov_deg) / 2.0),
            0.5 * self.height / math.tan(math.radians(self.vfov_deg) / 2.0),
        )


class MenagerieError(UserError, RuntimeError):
    """The robot models could not be loaded from mujoco-menagerie."""


def _load_menagerie_spec(robot: str, entry: str) -> mujoco.MjSpec:
    try:
        import mujoco_menagerie
    except ImportError as exc:  # pragma: no cover - dependency of the package
        raise MenagerieError(
            "mujoco-menagerie is not installed: `pip install mujoco-menagerie`"
        ) from exc
    try:
        return mujoco_menagerie.get(robot).spec(entry)
    except Exception as exc:
        raise MenagerieError(
            f"could not load the Menagerie model {robot!r} ({exc}). On a machine with internet "
            "mujoco-menagerie downloads it by itself; offline, set MENAGERIE_ROOT to a folder that "
            f"holds {robot}/ in the Menagerie layout (e.g. MENAGERIE_ROOT=../shared/menagerie)."
        ) from exc


def build_robot_spec(camera: DepthCameraSpec | None = None) -> mujoco.MjSpec:
    """Gen3 + 2F-85 + wrist depth camera as one MjSpec, with the physics fixes the models need.

    - 2F-85 `base` mounted on `bracelet_link` at the documented pose (identity inside the mount
      frame: `attach_body` would otherwise keep 2f85.xml's 3.8 mm offset and 90 deg turn).
    - `cone = elliptic`, `impratio = 10`: the 2F-85 is tuned for them and attach drops options.
    - base_link/shoulder_link contact excluded: base_link is welded to the world, so MuJoCo's
      parent-child filter does not catch their permanent 12 mm overlap.
    - Gravity compensation on every robot body: the arm would sag ~7 mm at the fingertips.
    - Finger pads with torsional friction (`PAD_CONDIM`), so a pinched object cannot pivot freely
      about the closing axis.
    """
    camera = camera or DepthCameraSpec()
    arm = _load_menagerie_spec("kinova_gen3", "gen3")
    gripper = _load_menagerie_spec("robotiq_2f85", "2f85")

    # Attach does not carry options over; set the 2F-85's own before attaching so they agree.
    arm.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    arm.option.impratio = 10.0
    mount = arm.body("bracelet_link").add_frame(pos=GRIPPER_MOUNT_POS, quat=GRIPPER_MOUNT_QUAT)
    base = mount.attach_body(gripper.body("base"), GRIPPER_PREFIX, "")
    base.pos = [0.0, 0.0, 0.0]
    base.quat = [1.0, 0.0, 0.0, 0.0]
    arm.delete(arm.mesh(GRIPPER_PREFIX + "base_mount"))

    arm.add_exclude(bodyname1="base_link", bodyname2="shoulder_link")
    for body in arm.bodies:
        if body.name != "world":
            body.gravcomp = 1.0
    for pad in LEFT_PADS + RIGHT_PADS:
        arm.geom(pad).condim = PAD_CONDIM

    arm.body("bracelet_link").add_camera(
        name=DEPTH_CAMERA,
        pos=camera.pos,
        quat=camera.quat,
        resolution=[camera.width, camera.height],
        focal_pixel=list(camera.focal_px),
        sensor_size=[camera.width * camera.pixel_pitch_m, camera.height * camera.pixel_pitch_m],
    )
    arm.body("bracelet_link").add_site(name=DEPTH_CAMERA_SITE, pos=camera.pos, quat=camera.quat)
    arm.visual.global_.offwidth = max(arm.visual.global_.offwidth, camera.width)
    arm.visual.global_.offheight = max(arm.visual.global_.offheight, camera.height)
    return arm


def arm_qpos_adr(model: mujoco.MjModel) -> np.ndarray:
    """qpos addresses of the seven arm joints, in order joint_1..joint_7."""
    return np.array([model.joint(name).qposadr[0] for name in ARM_JOINTS])


def arm_dof_adr(model: mujoco.MjModel) -> np.ndarray:
    """qvel addresses of the seven arm joints, in order joint_1..joint_7."""
    return np.array([model.joint(name).dofadr[0] for name in ARM_JOINTS])


def gripper_dof_adr(model: mujoco.MjModel) -> np.ndarray:
    """qvel addresses of the 2F-85's joints (its driver, coupler, spring and follower links)."""
    return np.array(
        [
            model.jnt_dofadr[j]
            for j in range(model.njnt)
            if model.joint(j).name.startswith(GRIPPER_PREFIX)
        ]
    )


def arm_actuator_ids(model: mujoco.MjModel) -> np.ndarray:
    """Actuator ids of the seven arm position servos, in order joint_1..joint_7."""
    return np.array([model.actuator(name).id for name in ARM_JOINTS])


def set_arm_configuration(
    model: mujoco.MjModel, data: mujoco.MjData, qpos_arm: ArrayLike, gripper_ctrl: float
) -> None:
    """Put the arm at `qpos_arm` (rad) at rest, with the servos holding it there."""
    q = np.asarray(qpos_arm, dtype=float)
    data.qpos[arm_qpos_adr(model)] = q
    data.qvel[arm_dof_adr(model)] = 0.0
    data.ctrl[arm_actuator_ids(model)] = q
    data.ctrl[model.actuator(GRIPPER_ACTUATOR).id] = gripper_ctrl
