"""`bench scene`: one object, one pose -> settled scene, wrist depth image, segmented object cloud.

Stages: ObjectSpec -> built asset -> Scene (settled) -> Observation -> Perception, each timed.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

from assets import paths
from assets.ycb.build import BuildParams, BuiltObject, build_object
from assets.ycb.catalog import ObjectSpec, UnknownObjectError, load_catalog, required_ids
from assets.ycb.download import ensure_objects
from benchmark.io import write_depth_png, write_json, write_ply, write_rgb_png
from benchmark.observation import DepthCamera, Observation
from benchmark.perception import Perception, perceive
from benchmark.scene import ObjectPose, Scene, SceneConfig, SettleResult, object_pose
from benchmark.seeding import Stage, trial_rng
from benchmark.segmentation import SegmentationConfig
from benchmark.sensor import D430Config

# An object whose frame ends up this far below the table top has fallen off it.
FELL_OFF_TABLE_M = 0.05


@dataclass(frozen=True)
class WorldConfig:
    """Everything that defines the simulated world and the sensor, written into each output."""

    scene: SceneConfig = field(default_factory=SceneConfig)
    noise: Literal["d430", "none"] = "d430"
    segmentation: SegmentationConfig = field(default_factory=SegmentationConfig)
    build: BuildParams = field(default_factory=BuildParams)

    def sensor(self) -> D430Config:
        return D430Config(noise=self.noise)


@dataclass(frozen=True)
class Snapshot:
    """A settled scene's observation and the perception of it, with a note when something is off."""

    pose: ObjectPose
    settle: SettleResult
    observation: Observation
    perception: Perception
    message: str
    timings_s: dict[str, float]


class World:
    """A compiled scene for one object and its wrist camera; reuse it across poses."""

    def __init__(self, built: BuiltObject, config: WorldConfig | None = None) -> None:
        self.config = config or WorldConfig()
        self.built = built
        self.scene = Scene(built.mjcf_path, self.config.scene)
        self.camera = DepthCamera(self.scene.model, self.config.sensor())

    def snapshot(self, pose_index: int, seed: int, with_rgb: bool = False) -> Snapshot:
        """Reset to pose `pose_index` of `seed`, settle, observe and segment."""
        object_id = self.built.spec.id
        pose = object_pose(pose_index, seed, self.config.scene.workspace)
        t0 = time.perf_counter()
        self.scene.reset(pose)
        settle = self.scene.settle()
        t1 = time.perf_counter()
        observation = self.camera.observe(
            self.scene.data,
            self.scene.object_geom_ids,
            trial_rng(seed, object_id, pose_index, Stage.SENSOR_NOISE),
            with_rgb=with_rgb,
        )
        perception = perceive(
            observation,
            self.config.segmentation,
            trial_rng(seed, object_id, pose_index, Stage.SEGMENTATION),
        )
        timings = {"settle": t1 - t0, **observation.timings_s, **perception.timings_s}
        # What a robot pays per frame: render, sensor model, back-projection, segmentation.
        timings["perception_total"] = sum(
            timings[k] for k in ("render_depth", "sensor_model", "cloud", "segmentation")
        )
        message = self._message(observation, perception)
        return Snapshot(pose, settle, observation, perception, message, timings)

    def _message(self, observation: Observation, perception: Perception) -> str:
        if self.scene.object_position[2] < self.config.scene.table_top_z - FELL_OFF_TABLE_M:
            return "the object fell off the table while settling: no object in the cloud"
        if not observation.gt_object_mask.any():
            return "the object is outside the camera's view at this pose: the object cloud is empty"
        if not perception.segmentation.ok:
            return f"segmentation found no object: {perception.segmentation.reason}"
        return ""

    def close(self) -> None:
        self.camera.close()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def fetch_missing(selector: str, ycb_root: Path | None = None) -> Path:
    """Download the YCB meshes that `selector` ("all", "ycb", "user" or names) needs and the
    folder lacks, from the official server (as mujoco-menagerie does for the robot). Returns the
    YCB folder.

    Names that are not YCB objects (the user's objects, typos) are left for the catalogue, which
    knows the user's objects and rejects the rest with the list of valid names.
    """
    root = paths.ycb_root(ycb_root)
    ids: list[str] = []
    for part in selector.split(","):
        with contextlib.suppress(UnknownObjectError):
            ids += required_ids(part)
    ensure_objects(list(dict.fromkeys(ids)), root, progress=True)
    return root


def resolve_objects(
    selector: str, ycb_root: Path | None = None, objects_dir: Path | None = None
) -> list[ObjectSpec]:
    """The catalogue objects of `selector` (with the user's objects.csv in `objects_dir`, default
    $SIM3DSGRASP_OBJECTS_DIR), fetching missing YCB meshes first."""
    return load_catalog(fetch_missing(selector, ycb_root), objects_dir).select(selector)


def resolve_and_build(
    name: str,
    ycb_root: Path | None = None,
    cache_dir: Path | None = None,
    params: BuildParams | None = None,
    objects_dir: Path | None = None,
) -> tuple[ObjectSpec, BuiltObject]:
    """Look one object up (fetching its mesh if missing; user objects from `objects_dir`) and
    build or load its simulation asset."""
    spec = load_catalog(fetch_missing(name, ycb_root), objects_dir).resolve(name)
    return spec, build_object(spec, cache_dir, params or BuildParams())


def capture_scene(
    object_name: str,
    pose_index: int,
    seed: int = 0,
    noise: Literal["d430", "none"] = "d430",
    out_dir: Path | None = None,
    ycb_root: Path | None = None,
    cache_dir: Path | None = None,
    objects_dir: Path | None = None,
) -> dict[str, Any]:
    """Run `bench scene` and return its summary; with `out_dir`, also write the files:

    depth.png (16-bit mm), rgb.png, scene_cloud.ply, object_cloud.ply (world frame, m),
    perception.png (depth with the segmented object) and summary.json.
    """
    config = WorldConfig(noise=noise)
    t0 = time.perf_counter()
    spec, built = resolve_and_build(object_name, ycb_root, cache_dir, config.build, objects_dir)
    t1 = time.perf_counter()
    with World(built, config) as world:
        t2 = time.perf_counter()
        snap = world.snapshot(pose_index, seed, with_rgb=out_dir is not None)
    timings = {"asset_build": t1 - t0, "compile": t2 - t1, **snap.timings_s}
    summary = _summary(spec, snap, seed, noise, timings)
    if out_dir is not None:
        write_outputs(Path(out_dir), snap, summary)
    return summary


def _summary(
    spec: ObjectSpec, snap: Snapshot, seed: int, noise: str, timings: dict[str, float]
) -> dict[str, Any]:
    seg = snap.perception.segmentation
    return {
        "object": spec.name,
        "object_id": spec.id,
        "pose_index": snap.pose.index,
        "seed": seed,
        "noise": noise,
        "object_pose": {"x_m": snap.pose.x_m, "y_m": snap.pose.y_m, "yaw_rad": snap.pose.yaw_rad},
        "settle": asdict(snap.settle),
        "num_scene_points": len(snap.perception.scene_cloud),
        "num_object_points": len(snap.perception.object_cloud),
        "num_gt_object_pixels": int(snap.observation.gt_object_mask.sum()),
        "segmentation_iou": snap.perception.segmentation_iou,
        "segmentation": {
            "reason": seg.reason,
            "plane": seg.plane,
            "n_cropped": seg.n_cropped,
            "n_plane_inliers": seg.n_plane_inliers,
            "n_above_plane": seg.n_above_plane,
            "n_clusters": seg.n_clusters,
            "n_chosen_cluster": seg.n_chosen_cluster,
            "n_outliers_removed": seg.n_outliers_removed,
        },
        "camera_pos_world": snap.observation.camera_pos_world,
        "T_world_cam": snap.observation.T_world_cam,
        "message": snap.message,
        "timings_s": timings,
    }


def write_outputs(out_dir: Path, snap: Snapshot, summary: dict[str, Any]) -> None:
    """The files of `bench scene` (see `capture_scene`)."""
    from benchmark.figures import save_perception_figure

    out_dir.mkdir(parents=True, exist_ok=True)
    write_depth_png(out_dir / "depth.png", snap.observation.depth_m)
    if snap.observation.rgb is not None:
        write_rgb_png(out_dir / "rgb.png", snap.observation.rgb)
    write_ply(out_dir / "scene_cloud.ply", snap.perception.scene_cloud.points_world)
    write_ply(out_dir / "object_cloud.ply", snap.perception.object_cloud.points_world)
    save_perception_figure(out_dir / "perception.png", snap.observation, snap.perception)
    write_json(out_dir / "summary.json", summary)
