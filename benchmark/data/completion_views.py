"""The views of the completion data: one settled object seen by the wrist D430, as the benchmark
sees it or from a free camera, and its partial cloud + complete GT pair (benchmark.data.completion
writes them into splits).

Viewpoints (`CompletionDataConfig.viewpoints`):
- "benchmark": the benchmark's own observation, i.e. exactly what a trial sees: the arm at the
  observation pose, the wrist camera, object pose k of the pose seed settled by physics, one view
  per pose (`World.snapshot`, with the trial's noise and segmentation streams).
- "free": the wrist camera itself is re-posed per view: with the arm's root body moved far below
  the floor (out of every view; restored before the next settle), the camera's pose relative to
  its parent body (`model.cam_pos`, `model.cam_quat`) is set so that it sits on a spherical cap
  around the object (distance, elevation, any azimuth), looking at the object's GT centre with a
  small jitter and roll. The intrinsics, resolution and noise model are the benchmark's D430.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, Literal

import mujoco
import numpy as np
from scipy.spatial import cKDTree

from assets.ycb.mesh import sample_surface
from benchmark.perception.observation import Observation
from benchmark.perception.pipeline import perceive
from benchmark.perception.sensor import apply_d430_noise, look_at
from benchmark.sim.camera import DepthCamera
from benchmark.sim.scene import object_pose
from benchmark.sim.seeding import Stage, stream_rng, trial_rng
from benchmark.sim.world import World, WorldConfig
from completion.completer import sample_input

ROBOT_ROOT_BODY = "base_link"
# Far below the floor and the solid table: the arm can neither be seen nor touch the object.
ROBOT_HIDDEN_OFFSET_M = (0.0, 0.0, -20.0)

# Streams of this module, keyed like benchmark.sim.seeding.trial_rng but outside its Stage values.
_VIEWPOINT_STREAM = 100
_GT_STREAM = 101


@dataclass(frozen=True)
class ViewSampling:
    """Camera poses on a spherical cap around the object (world frame, z up).

    distance_m: camera centre to the look-at point; elevation_deg: above the table plane; the
    azimuth is uniform. The look-at point is the GT centre plus a uniform jitter of
    +-target_jitter_m per axis; roll about the optical axis is uniform in +-roll_deg.
    views_per_pose: views rendered from one settled object pose before the next pose.
    """

    distance_m: tuple[float, float] = (0.35, 0.7)
    elevation_deg: tuple[float, float] = (20.0, 70.0)
    target_jitter_m: float = 0.02
    roll_deg: float = 10.0
    views_per_pose: int = 4

    def __post_init__(self) -> None:
        if not 0.0 < self.distance_m[0] <= self.distance_m[1]:
            raise ValueError(f"distance_m must be 0 < lo <= hi metres, got {self.distance_m}")
        if not 0.0 < self.elevation_deg[0] <= self.elevation_deg[1] < 90.0:
            raise ValueError(f"elevation_deg must be in (0, 90), got {self.elevation_deg}")
        if self.views_per_pose < 1:
            raise ValueError(f"views_per_pose must be >= 1, got {self.views_per_pose}")


@dataclass(frozen=True)
class CompletionDataConfig:
    """Everything that defines the generated data (written into the manifest)."""

    world: WorldConfig = field(default_factory=WorldConfig)
    viewpoints: Literal["free", "benchmark"] = "free"
    views: ViewSampling = field(default_factory=ViewSampling)
    n_partial: int = 2048
    n_gt: int = 8192
    min_points: int = 256


@dataclass(frozen=True)
class ViewSample:
    """One stored sample; points in the world frame (m)."""

    partial_world: np.ndarray
    gt_world: np.ndarray
    camera_pos_world: np.ndarray
    pose_index: int
    view_index: int
    n_segmented: int
    median_gt_distance_m: float


def view_rng(seed: int, object_id: str, key: int, stream: int) -> np.random.Generator:
    """Independent generator per (seed, object, view key, stream): benchmark.sim.seeding's rule."""
    return stream_rng(seed, object_id, key, stream)


def sample_viewpoint(
    centre_world: np.ndarray, sampling: ViewSampling, rng: np.random.Generator
) -> np.ndarray:
    """T_world_cam on the spherical cap of `sampling` around `centre_world` (m)."""
    distance = rng.uniform(*sampling.distance_m)
    elevation = math.radians(rng.uniform(*sampling.elevation_deg))
    azimuth = rng.uniform(-math.pi, math.pi)
    target = np.asarray(centre_world, float) + rng.uniform(-1, 1, 3) * sampling.target_jitter_m
    direction = np.array(
        [
            math.cos(elevation) * math.cos(azimuth),
            math.cos(elevation) * math.sin(azimuth),
            math.sin(elevation),
        ]
    )
    roll = math.radians(rng.uniform(-sampling.roll_deg, sampling.roll_deg))
    return look_at(target + distance * direction, target, roll)


def observe_depth_only(
    camera: DepthCamera, data: mujoco.MjData, rng: np.random.Generator
) -> Observation:
    """`DepthCamera.observe` without the evaluation-only mask render (an empty mask instead)."""
    depth_m = apply_d430_noise(camera.render_depth_ideal(data), camera.sensor, rng)
    empty = np.zeros(depth_m.shape, dtype=bool)
    return Observation(depth_m, camera.intrinsics, camera.T_world_cam(data), empty)


class FreeViewRig:
    """Poses the wrist camera of a `World` anywhere, with the arm hidden below the floor.

    `hide_arm()` after settling, `place_camera(T_world_cam)` per view, `restore()` before the next
    `Scene.reset` so that settling sees the benchmark's model unchanged.
    """

    def __init__(self, world: World) -> None:
        self.world = world
        model = world.scene.model
        self._root = model.body(ROBOT_ROOT_BODY).id
        self._cam = world.camera.camera_id
        self._root_pos = model.body_pos[self._root].copy()
        self._cam_pos = model.cam_pos[self._cam].copy()
        self._cam_quat = model.cam_quat[self._cam].copy()

    def hide_arm(self) -> None:
        model, data = self.world.scene.model, self.world.scene.data
        model.body_pos[self._root] = self._root_pos + np.array(ROBOT_HIDDEN_OFFSET_M)
        mujoco.mj_kinematics(model, data)

    def place_camera(self, T_world_cam: np.ndarray) -> None:
        """Set the camera's pose relative to its parent body so that its world pose is
        T_world_cam (4x4), and update the kinematics."""
        model, data = self.world.scene.model, self.world.scene.data
        body = model.cam_bodyid[self._cam]
        R_wb = data.xmat[body].reshape(3, 3)
        R_bc = R_wb.T @ T_world_cam[:3, :3]
        model.cam_pos[self._cam] = R_wb.T @ (T_world_cam[:3, 3] - data.xpos[body])
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, R_bc.reshape(-1))
        model.cam_quat[self._cam] = quat
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)

    def restore(self) -> None:
        model = self.world.scene.model
        model.body_pos[self._root] = self._root_pos
        model.cam_pos[self._cam] = self._cam_pos
        model.cam_quat[self._cam] = self._cam_quat


def _gt_world(
    world: World, gt_mesh_object: Any, seed: int, pose_index: int, config: CompletionDataConfig
) -> np.ndarray:
    """config.n_gt points on the visual mesh in the object's current (settled) pose (world, m)."""
    T_wo = world.scene.T_world_object
    rng = view_rng(seed, world.built.spec.id, pose_index, _GT_STREAM)
    return sample_surface(gt_mesh_object, config.n_gt, rng) @ T_wo[:3, :3].T + T_wo[:3, 3]


def _sample(
    points: np.ndarray,
    gt_world: np.ndarray,
    camera_pos_world: np.ndarray,
    pose_index: int,
    view_index: int,
    config: CompletionDataConfig,
    rng: np.random.Generator,
) -> ViewSample:
    """The stored pair of one segmented view: its partial resampled to config.n_partial."""
    partial = sample_input(points, config.n_partial, config.min_points, rng)
    gt_dist, _ = cKDTree(gt_world).query(points)
    return ViewSample(
        partial.astype(np.float32),
        gt_world.astype(np.float32),
        camera_pos_world,
        pose_index,
        view_index,
        len(points),
        float(np.median(gt_dist)),
    )


def object_views(
    world: World,
    gt_mesh_object: Any,
    n_views: int,
    seed: int,
    config: CompletionDataConfig,
    skipped: Counter[str],
) -> Iterator[ViewSample]:
    """Up to `n_views` samples of the world's object from `config.viewpoints`; views that cannot
    be used are counted in `skipped` by reason instead (fell off the table, segmentation failed,
    too few points)."""
    views = benchmark_views if config.viewpoints == "benchmark" else free_views
    return views(world, gt_mesh_object, n_views, seed, config, skipped)


def benchmark_views(
    world: World,
    gt_mesh_object: Any,
    n_views: int,
    seed: int,
    config: CompletionDataConfig,
    skipped: Counter[str],
) -> Iterator[ViewSample]:
    """Poses 0..n_views-1 of `seed`, each seen as a benchmark trial sees it (`World.snapshot`)."""
    object_id = world.built.spec.id
    for pose_index in range(n_views):
        snap = world.snapshot(pose_index, seed)
        if snap.message:
            skipped[snap.message.split(":")[0]] += 1
            continue
        points = snap.perception.object_cloud.points_world
        if len(points) < config.min_points:
            skipped[f"fewer than {config.min_points} segmented points"] += 1
            continue
        gt_world = _gt_world(world, gt_mesh_object, seed, pose_index, config)
        rng = trial_rng(seed, object_id, pose_index, Stage.COMPLETION)
        yield _sample(
            points, gt_world, snap.observation.camera_pos_world, pose_index, 0, config, rng
        )


def free_views(
    world: World,
    gt_mesh_object: Any,
    n_views: int,
    seed: int,
    config: CompletionDataConfig,
    skipped: Counter[str],
) -> Iterator[ViewSample]:
    """`views_per_pose` free viewpoints (ViewSampling) per settled pose, the arm hidden."""
    object_id = world.built.spec.id
    rig = FreeViewRig(world)
    per_pose = config.views.views_per_pose
    n_poses = math.ceil(n_views / per_pose)
    for pose_index in range(n_poses):
        rig.restore()
        world.scene.reset(object_pose(pose_index, seed, world.config.scene.workspace))
        world.scene.settle()
        views_here = min(per_pose, n_views - pose_index * per_pose)
        if world.scene.object_position[2] < world.config.scene.table_top_z - 0.05:
            skipped["fell off the table"] += views_here
            continue
        rig.hide_arm()
        gt_world = _gt_world(world, gt_mesh_object, seed, pose_index, config)
        centre = 0.5 * (gt_world.min(axis=0) + gt_world.max(axis=0))
        for view_index in range(views_here):
            key = pose_index * 1000 + view_index
            rig.place_camera(
                sample_viewpoint(
                    centre, config.views, view_rng(seed, object_id, key, _VIEWPOINT_STREAM)
                )
            )
            observation = observe_depth_only(
                world.camera,
                world.scene.data,
                view_rng(seed, object_id, key, int(Stage.SENSOR_NOISE)),
            )
            perception = perceive(
                observation,
                world.config.segmentation,
                view_rng(seed, object_id, key, int(Stage.SEGMENTATION)),
            )
            if not perception.segmentation.ok:
                skipped[f"segmentation: {perception.segmentation.reason}"] += 1
                continue
            points = perception.object_cloud.points_world
            if len(points) < config.min_points:
                skipped[f"fewer than {config.min_points} segmented points"] += 1
                continue
            rng = view_rng(seed, object_id, key, int(Stage.COMPLETION))
            yield _sample(
                points, gt_world, observation.camera_pos_world, pose_index, view_index, config, rng
            )
    rig.restore()
