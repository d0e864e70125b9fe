"""The simulated world of a trial: one object on the table, settled at a pose, seen from the wrist.

World (one MJCF scene per object, reused across poses) -> Snapshot: the settled pose, the
Observation (depth after the D430 model) and the Perception (segmented object cloud), each timed.
Objects are looked up and built here too (resolve_objects, resolve_and_build).
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from assets import paths
from assets.paths import DataPaths
from assets.ycb.build import BuildParams, BuiltObject, build_object
from assets.ycb.catalog import ObjectSpec, UnknownObjectError, load_catalog, required_ids
from assets.ycb.download import ensure_objects
from benchmark.perception.observation import Observation
from benchmark.perception.pipeline import Perception, perceive
from benchmark.perception.segmentation import SegmentationConfig
from benchmark.perception.sensor import D430Config
from benchmark.sim.camera import DepthCamera
from benchmark.sim.scene import ObjectPose, Scene, SceneConfig, SettleResult, object_pose
from benchmark.sim.seeding import Stage, trial_rng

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


def resolve_objects(selector: str, paths: DataPaths = DataPaths()) -> list[ObjectSpec]:  # noqa: B008
    """The catalogue objects of `selector` (with the user's objects.csv in paths.objects_dir,
    default $SIM3DSGRASP_OBJECTS_DIR), fetching missing YCB meshes first."""
    return load_catalog(fetch_missing(selector, paths.ycb_root), paths.objects_dir).select(selector)


def resolve_and_build(
    name: str,
    paths: DataPaths = DataPaths(),  # noqa: B008 (frozen dataclass: immutable default)
    params: BuildParams | None = None,
) -> tuple[ObjectSpec, BuiltObject]:
    """Look one object up (fetching its mesh if missing; user objects from paths.objects_dir) and
    build or load its simulation asset."""
    spec = load_catalog(fetch_missing(name, paths.ycb_root), paths.objects_dir).resolve(name)
    return spec, build_object(spec, paths.cache_dir, params or BuildParams())
