"""Completion training data from this project's simulator: wrist-D430 partial clouds + complete GT.

One sample = one view of one settled object:
- partial (2048, 3): the object cloud that the benchmark's perception produces (D430 noise model,
  the same segmentation: `benchmark.perception.pipeline.perceive` with `SegmentationConfig`), FPS
  to 2048
  points (fewer points: all of them plus duplicates, as `completion.completer.sample_input` does);
- gt (8192, 3): points sampled uniformly on the complete visual mesh, object frame, mapped to the
  world with the settled `Scene.T_world_object`.
Both are stored in the WORLD frame (metres), so `completion.dataset.NpzShardDataset` normalises
each pair at read time (paper: GT with the partial's T_p, S_p; "baseline" for Table III).

Viewpoints (`CompletionDataConfig.viewpoints`):
- "benchmark": the benchmark's own observation, i.e. exactly what a trial sees: the arm at the
  observation pose, the wrist camera, object pose k of the pose seed settled by physics, one view
  per pose (`World.snapshot`, with the trial's noise and segmentation streams).
- "free": the wrist camera itself is re-posed per view: with the arm's root body moved far below
the floor (out of every view; restored before the next settle), the camera's pose relative to its
parent body (`model.cam_pos`, `model.cam_quat`) is set so that it sits on a spherical cap around the
object (distance, elevation, any azimuth), looking at the object's GT centre with a small jitter and
roll. The intrinsics, resolution and noise model are the benchmark's D430.

Pose seeds are data seeds (`benchmark.sim.seeding.check_data_seed`, >= 1000), disjoint from every
benchmark seed, so no training or held-out view shows a benchmark scene.

Splits (folders under `out_dir`, each a `write_shards` dataset plus views.csv):
- train: `views_per_object` views of every training object, pose seed `seed`;
- holdout_views: `holdout_views` views of every training object, pose seed `seed + 1` (the paper's
  "seen" test: other views of training objects);
- holdout_models: `holdout_model_views` views of each object in `HOLDOUT_MODELS`, pose seed
  `seed + 2` (the paper's "unseen" test).
views.csv: one row per stored sample, in shard order: object_id, pose_index, view_index,
camera_pos_world (x, y, z m, needed by the mirror baseline), the raw segmented point count and the
median distance of the segmented points to the GT (mm, a segmentation check; the segmentation-mask
render that scores IoU in the benchmark is skipped here for speed). out_dir/manifest.json
summarises counts per split and object, skipped views and why, seeds, generator version and all
simulator settings.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import time
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import mujoco
import numpy as np
from scipy.spatial import cKDTree
from tqdm import tqdm

from assets.paths import DataPaths, cache_dir
from assets.ycb.build import BuiltObject, build_object, load_visual_mesh
from assets.ycb.catalog import ObjectSpec, load_catalog
from assets.ycb.mesh import sample_surface
from benchmark.perception.observation import Observation
from benchmark.perception.pipeline import perceive
from benchmark.perception.sensor import apply_d430_noise, look_at
from benchmark.results.files import write_json
from benchmark.sim.camera import DepthCamera
from benchmark.sim.scene import object_pose
from benchmark.sim.seeding import Stage, check_data_seed, stream_rng, trial_rng
from benchmark.sim.world import World, WorldConfig
from completion.completer import sample_input
from completion.dataset import write_shards
from completion.view_metrics import VIEW_FIELDS, VIEWS_FILE

# 2: viewpoints "benchmark", data pose seeds (>= 1000) enforced.
GENERATOR_VERSION = 2
ROBOT_ROOT_BODY = "base_link"
# Far below the floor and the solid table: the arm can neither be seen nor touch the object.
ROBOT_HIDDEN_OFFSET_M = (0.0, 0.0, -20.0)
HOLDOUT_MODELS: tuple[str, ...] = (
    "036_wood_block",
    "003_cracker_box",
    "011_banana",
    "070-a_colored_wood_blocks",
    "070-b_colored_wood_blocks",
)
PROXY_OBJECTS: tuple[str, ...] = ("drill_box", "pitcher_with_lid")
# Left out of the default object set, with the reason (written into the manifest).
EXCLUDED_OBJECTS: dict[str, str] = {
    # Its coacd build hung when the shipped checkpoints' data was made (it now falls back to one
    # convex hull after assets.ycb.decomposition.COACD_TIMEOUT_S); kept out so the data reproduces.
    "057_racquetball": "its coacd hull build (assets.ycb.build defaults) did not finish in 10 min",
}
SPLITS: tuple[str, ...] = ("train", "holdout_views", "holdout_models")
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


def completion_objects(paths: DataPaths = DataPaths()) -> list[ObjectSpec]:  # noqa: B008
    """Every YCB object found (but `EXCLUDED_OBJECTS`) plus the two proxies (drill box, pitcher
    with lid); paths.objects_dir: the user's objects.csv, whose overrides apply (its own objects
    are chosen only by name)."""
    catalog = load_catalog(paths.ycb_root, paths.objects_dir)
    ycb = [s for s in catalog.select("ycb") if s.id not in EXCLUDED_OBJECTS]
    return ycb + [catalog.resolve(name) for name in PROXY_OBJECTS]


def _write_views(path: Path, rows: list[dict[str, Any]]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=VIEW_FIELDS)
        writer.writeheader()
        writer.writerows(rows)


def _split_plan(
    specs: Sequence[ObjectSpec],
    views_per_object: int,
    holdout_views: int,
    holdout_model_views: int,
    seed: int,
) -> dict[str, list[tuple[ObjectSpec, int, int]]]:
    """split -> [(object, n_views, pose seed)]."""
    train_objs = [s for s in specs if s.id not in HOLDOUT_MODELS]
    holdout_objs = [s for s in specs if s.id in HOLDOUT_MODELS]
    plan = {
        "train": [(s, views_per_object, seed) for s in train_objs],
        "holdout_views": [(s, holdout_views, seed + 1) for s in train_objs],
        "holdout_models": [(s, holdout_model_views, seed + 2) for s in holdout_objs],
    }
    return {k: [e for e in v if e[1] > 0] for k, v in plan.items()}


def generate(
    out_dir: str | Path | None,
    views_per_object: int,
    holdout_views: int,
    seed: int,
    objects: Sequence[str] | None = None,
    holdout_model_views: int = 20,
    progress: bool = True,
    config: CompletionDataConfig | None = None,
    paths: DataPaths = DataPaths(),  # noqa: B008 (frozen dataclass: immutable default)
    splits: Sequence[str] = SPLITS,
) -> Path:
    """Generate the three splits into `out_dir` (default: `default_data_dir()`); returns the path
    of out_dir/manifest.json.

    objects: ids/names to use (default: `completion_objects()`); names in `HOLDOUT_MODELS` go to
    the holdout_models split, all others to train + holdout_views. Counts are views attempted per
    object; skipped views are not replaced. splits: the splits to (re)generate; the others already
    in out_dir's manifest are kept, so splits can be generated by separate processes in parallel
    (same arguments, each with its own `splits`). paths: the YCB folder, the build cache and the
    folder of the user's objects.csv (default $SIM3DSGRASP_OBJECTS_DIR), whose objects `objects`
    may name.
    """
    unknown = set(splits) - set(SPLITS)
    if unknown:
        raise ValueError(f"unknown splits {sorted(unknown)}: choose from {SPLITS}")
    check_data_seed(seed)  # the splits use pose seeds seed, seed + 1, seed + 2
    config = config or CompletionDataConfig()
    out = Path(out_dir) if out_dir is not None else default_data_dir()
    specs = _chosen_objects(objects, paths)
    plan = _split_plan(specs, views_per_object, holdout_views, holdout_model_views, seed)
    plan = {k: v for k, v in plan.items() if k in splits}
    total = sum(n for entries in plan.values() for _, n, _ in entries)
    bar = tqdm(total=total, desc="completion views", unit="view", disable=not progress)
    built: dict[str, BuiltObject] = {}
    summary: dict[str, Any] = {}
    t0 = time.perf_counter()
    for split, entries in plan.items():
        if entries:
            summary[split] = _write_split(
                out / split, split, entries, config, paths.cache_dir, built, bar
            )
    bar.close()
    manifest = {
        "generator_version": GENERATOR_VERSION,
        "seed": seed,
        "views_per_object": views_per_object,
        "holdout_views": holdout_views,
        "holdout_model_views": holdout_model_views,
        "holdout_models": list(HOLDOUT_MODELS),
        "excluded_objects": EXCLUDED_OBJECTS if objects is None else {},
        "objects": [s.id for s in specs],
        "config": dataclasses.asdict(config),
    }
    path = out / "manifest.json"
    _write_manifest(path, manifest, ",".join(plan), time.perf_counter() - t0, summary)
    return path


def _chosen_objects(objects: Sequence[str] | None, paths: DataPaths) -> list[ObjectSpec]:
    """The objects `generate` was asked for (unique, in order), or `completion_objects()`."""
    if objects is None:
        return completion_objects(paths)
    catalog = load_catalog(paths.ycb_root, paths.objects_dir)
    return list(dict.fromkeys(catalog.select(",".join(objects))))


@dataclass
class _SplitRecord:
    """What a split leaves besides its pairs: views.csv's rows and the per-object counts."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    objects: dict[str, dict[str, Any]] = field(default_factory=dict)


def _split_pairs(
    split: str,
    entries: list[tuple[ObjectSpec, int, int]],
    config: CompletionDataConfig,
    build_cache: Path | None,
    built: dict[str, BuiltObject],
    bar: tqdm,
    record: _SplitRecord,
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """(partial, gt) pairs of the split's (object, views, pose seed) entries, recorded in
    `record`; objects are built (through `built`, shared by the splits) when first needed."""
    for spec, n_views, pose_seed in entries:
        bar.set_postfix_str(f"{split} {spec.id}")
        if spec.id not in built:
            built[spec.id] = build_object(spec, build_cache, config.world.build)
        mesh = load_visual_mesh(built[spec.id])
        skipped: Counter[str] = Counter()
        stored = 0
        with World(built[spec.id], config.world) as world:
            for sample in object_views(world, mesh, n_views, pose_seed, config, skipped):
                stored += 1
                record.rows.append(_view_row(spec.id, sample))
                bar.update(1)
                yield sample.partial_world, sample.gt_world
        bar.update(sum(skipped.values()))
        record.objects[spec.id] = {
            "stored": stored,
            "attempted": n_views,
            "pose_seed": pose_seed,
            "skipped": dict(skipped),
        }


def _write_split(
    split_dir: Path,
    split: str,
    entries: list[tuple[ObjectSpec, int, int]],
    config: CompletionDataConfig,
    build_cache: Path | None,
    built: dict[str, BuiltObject],
    bar: tqdm,
) -> dict[str, Any]:
    """Write one split (shards, views.csv, its manifest); returns its summary (count, objects)."""
    record = _SplitRecord()
    pairs = _split_pairs(split, entries, config, build_cache, built, bar, record)
    meta = {"split": split, "generator_version": GENERATOR_VERSION}
    write_shards(split_dir, pairs, frame="world", meta=meta)
    _write_views(split_dir / VIEWS_FILE, record.rows)
    summary = {"count": len(record.rows), "objects": record.objects}
    # Per-split metadata completed after the fact: write_shards needs it before the loop ends.
    manifest_path = split_dir / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    manifest["meta"].update(summary)
    write_json(manifest_path, manifest)
    return summary


def _write_manifest(
    path: Path, manifest: dict[str, Any], splits: str, wall_s: float, summary: dict[str, Any]
) -> None:
    """out_dir/manifest.json: `manifest` plus the wall time and summary of the splits just made,
    merged with those of an earlier manifest there (splits generated separately)."""
    previous = json.loads(path.read_text()) if path.is_file() else {}
    manifest = {
        **manifest,
        "wall_time_s": {**previous.get("wall_time_s", {}), splits: wall_s},
        "splits": {**previous.get("splits", {}), **summary},
    }
    manifest["skipped_total"] = _skipped_total(manifest["splits"])
    write_json(path, manifest)


def _view_row(object_id: str, sample: ViewSample) -> dict[str, Any]:
    x, y, z = (float(v) for v in sample.camera_pos_world)
    return {
        "object_id": object_id,
        "pose_index": sample.pose_index,
        "view_index": sample.view_index,
        "cam_x": x,
        "cam_y": y,
        "cam_z": z,
        "n_segmented": sample.n_segmented,
        "median_gt_distance_mm": f"{1000.0 * sample.median_gt_distance_m:.3f}",
    }


def _skipped_total(summary: dict[str, Any]) -> dict[str, int]:
    total: Counter[str] = Counter()
    for split in summary.values():
        for obj in split["objects"].values():
            total.update(obj["skipped"])
    return dict(total)


def default_data_dir() -> Path:
    """<build cache>/../completion_data/v<GENERATOR_VERSION> (outside git)."""
    return cache_dir().parent / "completion_data" / f"v{GENERATOR_VERSION}"
