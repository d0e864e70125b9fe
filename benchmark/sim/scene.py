"""The MuJoCo scene: Gen3 + 2F-85 on a table with one free object (MjModel + MjData), where the
object starts (ObjectPose) and how it settles.

World frame: origin at the robot base on the table top, +x away from the robot (the workspace is in
front of it), +z up. The table top is the plane z = `SceneConfig.table_top_z`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from assets.kinova_gen3.robot import (
    GRIPPER_CTRL_OPEN,
    OBSERVATION_QPOS,
    build_robot_spec,
    set_arm_configuration,
)

OBJECT_PREFIX = "object/"
OBJECT_BODY = OBJECT_PREFIX + "object"
TABLE_GEOM = "table"
SETTLE_WINDOW_S = 0.05
SETTLE_WINDOWS = 2


@dataclass(frozen=True)
class Workspace:
    """Where objects are placed: an axis-aligned rectangle on the table top (world frame, m)."""

    x_range_m: tuple[float, float] = (0.45, 0.65)
    y_range_m: tuple[float, float] = (-0.15, 0.15)

    @property
    def centre_m(self) -> tuple[float, float]:
        return (sum(self.x_range_m) / 2.0, sum(self.y_range_m) / 2.0)


@dataclass(frozen=True)
class SceneConfig:
    """Physics and layout of the scene. Written into each run's metadata."""

    table_top_z: float = 0.0
    # Table extent in x/y (m) and its friction (sliding, torsional, rolling): wood-like.
    table_half_size_m: tuple[float, float] = (0.6, 0.6)
    table_centre_xy_m: tuple[float, float] = (0.45, 0.0)
    table_friction: tuple[float, float, float] = (0.8, 0.005, 0.0001)
    table_height_m: float = 0.75
    timestep_s: float = 0.002
    # MuJoCo's noslip pass removes the creep of soft friction that lets a held object slide out
    # of the pads within a second (docs/physics.md).
    noslip_iterations: int = 10
    # MuJoCo's arena (contacts and constraints) per MjData, MB. Its default (~14 MB here) overflows
    # on 059_chain: 457 hulls make ~1,700 contacts with the table in the first steps, MuJoCo drops
    # constraints (mjWARN_CNSTRFULL) and the chain falls through the table. 64 MB is twice the
    # chain's peak; the arena's size changes nothing else.
    arena_mb: int = 64
    workspace: Workspace = field(default_factory=Workspace)
    # Drop height of the object's lowest point above the table before settling (m).
    drop_height_m: float = 0.003
    settle_max_s: float = 3.0
    settle_move_tol_m: float = 1e-4
    settle_turn_tol_rad: float = 1e-3


@dataclass(frozen=True)
class ObjectPose:
    """Initial placement of the object: lowest point on the table at (x, y), turned by yaw."""

    index: int
    seed: int
    x_m: float
    y_m: float
    yaw_rad: float


# Additive recurrence with the plastic number: a low-discrepancy sequence in 2-D, so that the
# first ten poses (and any prefix) spread evenly over the workspace instead of clumping.
_PLASTIC = 1.32471795724474602596
_R2_STEP = (1.0 / _PLASTIC, 1.0 / _PLASTIC**2)


def object_pose(index: int, seed: int, workspace: Workspace | None = None) -> ObjectPose:
    """Pose number `index` for `seed`. Pose k is the same however many poses are asked for."""
    if index < 0:
        raise ValueError(f"pose index must be >= 0, got {index}")
    workspace = workspace or Workspace()
    offset = np.random.default_rng([seed, 0]).random(2)
    u = (offset + (index + 1) * np.array(_R2_STEP)) % 1.0
    yaw = float(np.random.default_rng([seed, 1, index]).uniform(-math.pi, math.pi))
    (x0, x1), (y0, y1) = workspace.x_range_m, workspace.y_range_m
    return ObjectPose(index, seed, x0 + u[0] * (x1 - x0), y0 + u[1] * (y1 - y0), yaw)


def build_scene_spec(object_mjcf: Path, config: SceneConfig | None = None) -> mujoco.MjSpec:
    """Robot + table + the object from its MJCF fragment (a body named `object` with a freejoint).

    The object's frame has its lowest point at z = 0 (the asset importer recentres meshes), so a
    body position of (x, y, table_top_z) puts it on the table.
    """
    config = config or SceneConfig()
    spec = build_robot_spec()
    spec.option.timestep = config.timestep_s
    spec.option.noslip_iterations = config.noslip_iterations
    spec.memory = config.arena_mb << 20
    spec.worldbody.add_light(pos=[0.4, 0.0, 1.5], dir=[0.0, 0.0, -1.0], diffuse=[0.8, 0.8, 0.8])
    hx, hy = config.table_half_size_m
    cx, cy = config.table_centre_xy_m
    # A solid table down to the floor: nothing below the top can show up as a stray cluster.
    thickness = 0.5 * config.table_height_m
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[3.0, 3.0, 0.1],
        pos=[0.0, 0.0, config.table_top_z - config.table_height_m],
        rgba=[0.3, 0.3, 0.32, 1.0],
    )
    spec.worldbody.add_geom(
        name=TABLE_GEOM,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hx, hy, thickness],
        pos=[cx, cy, config.table_top_z - thickness],
        friction=config.table_friction,
        rgba=[0.55, 0.42, 0.3, 1.0],
    )
    object_spec = mujoco.MjSpec.from_file(str(object_mjcf))
    frame = spec.worldbody.add_frame(pos=[0.0, 0.0, config.table_top_z])
    frame.attach_body(object_spec.body("object"), OBJECT_PREFIX, "")
    return spec


@dataclass
class SettleResult:
    """How the object came to rest: time simulated, final speed, whether it is still in contact
    with the table and how far it moved from where it was dropped."""

    settled: bool
    time_s: float
    speed: float
    displacement_m: float


class Scene:
    """A compiled scene with one object: reset to a pose, settle, and read the object state."""

    def __init__(self, object_mjcf: Path, config: SceneConfig | None = None) -> None:
        self.config = config or SceneConfig()
        self.spec = build_scene_spec(object_mjcf, self.config)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self.object_body_id = self.model.body(OBJECT_BODY).id
        joint_id = self.model.body_jntadr[self.object_body_id]
        self._object_qpos = slice(
            self.model.jnt_qposadr[joint_id], self.model.jnt_qposadr[joint_id] + 7
        )
        self._object_qvel = slice(
            self.model.jnt_dofadr[joint_id], self.model.jnt_dofadr[joint_id] + 6
        )
        self.object_geom_ids = np.flatnonzero(self.model.geom_bodyid == self.object_body_id)

    def reset(self, pose: ObjectPose) -> None:
        """Arm at the observation pose, gripper open, object dropped at `pose` (not yet settled)."""
        mujoco.mj_resetData(self.model, self.data)
        set_arm_configuration(self.model, self.data, OBSERVATION_QPOS, GRIPPER_CTRL_OPEN)
        half_yaw = 0.5 * pose.yaw_rad
        self.data.qpos[self._object_qpos] = [
            pose.x_m,
            pose.y_m,
            self.config.table_top_z + self.config.drop_height_m,
            math.cos(half_yaw),
            0.0,
            0.0,
            math.sin(half_yaw),
        ]
        self.data.qvel[self._object_qvel] = 0.0
        mujoco.mj_forward(self.model, self.data)

    @property
    def object_position(self) -> np.ndarray:
        """Object frame origin in the world (m)."""
        return self.data.qpos[self._object_qpos][:3].copy()

    @property
    def object_quat(self) -> np.ndarray:
        """Object orientation in the world (w, x, y, z)."""
        return self.data.qpos[self._object_qpos][3:].copy()

    @property
    def T_world_object(self) -> np.ndarray:
        """4x4 pose of the object frame in the world."""
        T = np.eye(4)
        T[:3, :3] = self.data.xmat[self.object_body_id].reshape(3, 3)
        T[:3, 3] = self.data.xpos[self.object_body_id]
        return T

    def object_speed(self) -> float:
        """Largest of the linear speed (m/s) and angular speed (rad/s) of the object."""
        qvel = self.data.qvel[self._object_qvel]
        lin, ang = qvel[:3], qvel[3:]
        # np.linalg.norm's own arithmetic (sqrt of the dot product) in two numpy calls, not ten:
        # this runs after every control period of a close.
        return max(math.sqrt(lin.dot(lin)), math.sqrt(ang.dot(ang)))

    def settle(self) -> SettleResult:
        """Step until the object is at rest, or `settle_max_s` runs out.

        At rest = in each of the last `SETTLE_WINDOWS` windows of `SETTLE_WINDOW_S` the object
        moved less than `settle_move_tol_m` and turned less than `settle_turn_tol_rad`. A
        pose-change test, not a velocity one: resting mesh contacts keep a harmless velocity
        jitter of ~1e-2 rad/s at an amplitude of a few thousandths of a degree.
        """
        start = self.object_position
        dt = self.model.opt.timestep
        window_steps = max(1, int(round(SETTLE_WINDOW_S / dt)))
        max_windows = int(np.ceil(self.config.settle_max_s / SETTLE_WINDOW_S))
        quiet = 0
        windows = 0
        for windows in range(1, max_windows + 1):  # noqa: B007 - read after the loop
            pos, quat = self.object_position, self.object_quat
            mujoco.mj_step(self.model, self.data, nstep=window_steps)
            moved = np.linalg.norm(self.object_position - pos)
            turned = 2.0 * np.arccos(min(1.0, abs(float(np.dot(self.object_quat, quat)))))
            still = (
                moved < self.config.settle_move_tol_m and turned < self.config.settle_turn_tol_rad
            )
            quiet = quiet + 1 if still else 0
            if quiet >= SETTLE_WINDOWS:
                break
        steps = windows * window_steps
        return SettleResult(
            settled=quiet >= SETTLE_WINDOWS,
            time_s=steps * dt,
            speed=self.object_speed(),
            displacement_m=float(np.linalg.norm(self.object_position - start)),
        )
