"""Training data for the GPD-like classifier, generated in simulation (GPD's recipe, widened).

Per view: settle a non-benchmark YCB object at a seeded pose (data seeds >= 1000), take the
benchmark's own wrist depth image and segmentation (World.snapshot), and for each cloud the
classifier will score in the benchmark (`GraspDataConfig.clouds`: the partial view, the completion
network's merged cloud, the true visual surface with and without noise, made by those methods' own
completers, benchmark.run.trial.complete_and_detect's first stage) generate the benchmark detector's
hand candidates, label them with GPD's antipodal rule against the TRUE VISUAL SURFACE (the mesh
the camera sees and, since the hulls were refined onto it, the fingers touch; outward normals),
and make their grasp images from that cloud exactly as the detector does
(grasping.detector.candidate_images).

Shards: one compressed .npz per (split, object, seed) under default_data_dir() (outside git), with
15-channel images quantised to uint8 (value * 255; the 3-channel variant is channels 0-2), labels,
the cloud each image came from, hand poses and per-view counts; plus <split>/manifest.json with
counts, positives / negatives per object and cloud, and the seeds.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from assets import paths
from assets.ycb.catalog import required_ids
from benchmark.methods.hand_search import DEFAULT_HAND_SEARCH
from benchmark.methods.pipeline import completion_context, ground_truth_sampler, snapshot_cloud
from benchmark.methods.registry import detector_config, resolve_method
from benchmark.results.files import FolderBusy, folder_lock, write_json
from benchmark.sim.ground_truth import object_surface_points
from benchmark.sim.objects import resolve_and_build
from benchmark.sim.seeding import Stage, check_data_seed, trial_rng
from benchmark.sim.world import World, WorldConfig
from grasping.antipodal import AntipodalSettings, antipodal_labels
from grasping.candidates import HandCandidates
from grasping.detector import DetectorConfig, candidate_images, propose, subset
from grasping.hand import HandGeometry
from grasping.images import OcclusionMap

# The YCB scans behind the ten benchmark objects (pitcher_with_lid is built on 019_pitcher_base;
# drill_box is a generated box): never used for training or held-out evaluation.
BENCHMARK_SOURCE_IDS: tuple[str, ...] = tuple(required_ids("all"))
# Non-benchmark objects whose collision hulls were already built (no coacd run needed).
TRAIN_OBJECTS: tuple[str, ...] = (
    "004_sugar_box",
    "007_tuna_fish_can",
    "008_pudding_box",
    "011_banana",
    "013_apple",
    "014_lemon",
    "016_pear",
    "017_orange",
    "022_windex_bottle",
    "026_sponge",
    "036_wood_block",
    "038_padlock",
    "040_large_marker",
    "042_adjustable_wrench",
    "044_flat_screwdriver",
    "050_medium_clamp",
    "051_large_clamp",
)
HELDOUT_OBJECTS: tuple[str, ...] = (
    "003_cracker_box",
    "005_tomato_soup_can",
    "012_strawberry",
    "015_peach",
    "018_plum",
    "031_spoon",
    "033_spatula",
    "053_mini_soccer_ball",
)
# Seeds per split (data seeds: >= 1000, never a benchmark scene); the held-out-views split is other
# poses of the training objects.
SPLIT_SEEDS: dict[str, int] = {"train": 1100, "heldout_views": 1101, "heldout_objects": 1102}
# The clouds the benchmark's detector scores: the partial view, the network's completion, the
# true surface and the noise curve's oracles (benchmark method names; their completers make them).
CLOUDS: tuple[str, ...] = (
    "gpd",
    "gpd+completion",
    "gpd+oracle",
    "gpd+oracle@2mm",
    "gpd+oracle@4mm",
)


def candidate_config(hand_search: str = DEFAULT_HAND_SEARCH) -> DetectorConfig:
    """The benchmark detector's candidates (its arm rules, table and the named hand search,
    benchmark.methods.registry.HAND_SEARCHES), scored by geometry."""
    return replace(detector_config(hand_search), scorer="antipodal")


def default_data_dir() -> Path:
    """~/.cache/sim3dsgrasp/grasp_data (next to the build cache, outside git)."""
    return paths.cache_dir().parent / "grasp_data"


@dataclass(frozen=True)
class GraspDataConfig:
    """What a view produces.

    detector: candidate and image parameters (the benchmark detector's, so images match
        inference).
    clouds: benchmark methods whose clouds are imaged per view (CLOUDS).
    max_per_view: candidates kept per view and cloud: up to half positives, negatives fill the
        rest (GPD keeps 100-500 per view; the training script balances the classes exactly).
    complete_points: samples on the true visual surface used for the labels.
    """

    detector: DetectorConfig = field(default_factory=candidate_config)
    clouds: tuple[str, ...] = CLOUDS
    antipodal: AntipodalSettings = field(default_factory=AntipodalSettings)
    max_per_view: int = 200
    complete_points: int = 20_000

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class LabelledView:
    """The kept candidates of one view: images (K, 15, 60, 60) uint8, labels (K,) bool, hand
    bases (K, 3) and frames (K, 3, 3) in the world frame, widths (K,) m; plus the counts over all
    candidates of the view before subsampling."""

    images: np.ndarray
    labels: np.ndarray
    base_world: np.ndarray
    frames_world: np.ndarray
    width_m: np.ndarray
    num_candidates: int
    num_positive: int
    num_cloud_points: int


def _balanced_pick(labels: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """Up to k//2 positives and negatives filling up to k, sorted indices."""
    pos, neg = np.flatnonzero(labels), np.flatnonzero(~labels)
    n_pos = min(len(pos), k // 2)
    n_neg = min(len(neg), k - n_pos)
    pick = np.concatenate(
        [rng.choice(pos, n_pos, replace=False), rng.choice(neg, n_neg, replace=False)]
    )
    return np.sort(pick)


def label_view(
    partial_world: np.ndarray,
    camera_pos_world: np.ndarray,
    complete_points_world: np.ndarray,
    complete_normals_world: np.ndarray,
    config: GraspDataConfig,
    rng: np.random.Generator,
    hand: HandGeometry | None = None,
) -> LabelledView:
    """Candidates on the partial cloud (N, 3), labelled against the complete surface (M, 3) with
    outward normals (M, 3), all world frame (m); images from the partial cloud."""
    hand = hand or HandGeometry.robotiq_2f85()
    cfg = config.detector
    cloud, cands, _ = propose(partial_world, camera_pos_world, cfg, hand)
    labels = antipodal_labels(
        complete_points_world, complete_normals_world, cands, hand, config.antipodal
    )
    pick = _balanced_pick(labels, config.max_per_view, rng)
    kept: HandCandidates = subset(cands, pick)
    if len(kept):
        occlusion = OcclusionMap(cloud.points_world, camera_pos_world, cfg.voxel_m)
        images = candidate_images(cloud, kept, occlusion, replace(cfg, channels=15))
    else:
        images = np.zeros((0, 15, 60, 60), np.float32)
    return LabelledView(
        images=np.round(images * 255).astype(np.uint8),
        labels=labels[pick],
        base_world=kept.base_world,
        frames_world=kept.frames_world,
        width_m=kept.width_m,
        num_candidates=len(cands),
        num_positive=int(labels.sum()),
        num_cloud_points=len(partial_world),
    )


def _object_views(
    world: World, object_id: str, poses: range, seed: int, config: GraspDataConfig
) -> tuple[list[tuple[int, int, LabelledView]], list[dict[str, Any]]]:
    """(pose index, cloud index, view) for the views with an object cloud, and a record for every
    pose."""
    methods = [resolve_method(name) for name in config.clouds]
    views, records = [], []
    for pose_index in poses:
        t0 = time.perf_counter()
        snap = world.snapshot(pose_index, seed)
        record: dict[str, Any] = {"pose_index": pose_index, "message": snap.message}
        partial, camera = snapshot_cloud(snap)
        if snap.message or len(partial) < config.detector.min_points:
            record["kept"] = 0
            records.append(record)
            continue
        truth = ground_truth_sampler(world, snap, seed)
        rng = trial_rng(seed, object_id, pose_index, Stage.DETECTION)
        points, normals = object_surface_points(world.scene, config.complete_points, rng, "visual")
        record["clouds"] = {}
        for k, method in enumerate(methods):
            cloud = partial
            if method.completer_factory is not None:
                context = completion_context(world, snap, seed, camera, truth)
                cloud = method.completer_factory(context)(partial).merged_world
            view = label_view(cloud, camera, points, normals, config, rng)
            views.append((pose_index, k, view))
            record["clouds"][method.name] = {
                "kept": len(view.labels),
                "kept_positive": int(view.labels.sum()),
                "candidates": view.num_candidates,
                "candidates_positive": view.num_positive,
                "cloud_points": view.num_cloud_points,
            }
        record["seconds"] = round(time.perf_counter() - t0, 2)
        records.append(record)
    return views, records


def _write_shard(path: Path, views: list[tuple[int, int, LabelledView]]) -> None:
    names = ("images", "labels", "base_world", "frames_world", "width_m")
    arrays = {n: np.concatenate([getattr(v, n) for _, _, v in views]) for n in names}
    pose = np.concatenate([np.full(len(v.labels), p) for p, _, v in views])
    cloud = np.concatenate([np.full(len(v.labels), c) for _, c, v in views])
    arrays = {"pose_index": pose, "cloud_index": cloud, **arrays}
    np.savez_compressed(path, **arrays)  # type: ignore[arg-type]  # the stub's allow_pickle: bool


def generate(
    out_dir: Path,
    objects: list[str] | tuple[str, ...],
    views_per_object: int,
    seed: int,
    split: str,
    config: GraspDataConfig | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Write out_dir/<split>/<object_id>_s<seed>.npz for views (pose indices 0..views-1, seed) of
    each object, and out_dir/<split>/manifest.json; returns the manifest.

    Refuses benchmark objects (BENCHMARK_SOURCE_IDS and the benchmark names themselves).
    """
    config = config or GraspDataConfig()
    check_data_seed(seed)
    if views_per_object < 1:
        raise ValueError(f"views_per_object must be at least 1, got {views_per_object}")
    split_dir = Path(out_dir) / split
    split_dir.mkdir(parents=True, exist_ok=True)
    manifest: dict[str, Any] = {
        "split": split,
        "seed": seed,
        "views_per_object": views_per_object,
        "clouds": list(config.clouds),
        "config": config.to_dict(),
        "objects": {},
    }
    try:
        with folder_lock(split_dir, "generate.lock"):
            return _fill_split(
                split_dir, manifest, objects, views_per_object, seed, config, progress
            )
    except FolderBusy:
        raise ValueError(
            f"another `bench classifier generate` is writing {split_dir}: wait for it (two "
            "writers of one split overwrite each other's manifest)"
        ) from None


def _fill_split(
    split_dir: Path,
    manifest: dict[str, Any],
    objects: Sequence[str],
    views_per_object: int,
    seed: int,
    config: GraspDataConfig,
    progress: bool,
) -> dict[str, Any]:
    """generate()'s work: each object's shard, the manifest rewritten after every one."""
    world_config = WorldConfig()
    for name in objects:
        spec, built = resolve_and_build(name, params=world_config.build)
        if spec.in_benchmark or spec.id in BENCHMARK_SOURCE_IDS:
            raise ValueError(
                f"{spec.id} is (the source of) a benchmark object: training data must not use it"
            )
        t0 = time.perf_counter()
        with World(built, world_config) as world:
            views, records = _object_views(world, spec.id, range(views_per_object), seed, config)
        shard = split_dir / f"{spec.id}_s{seed}.npz"
        if views:
            _write_shard(shard, views)
        labels = np.concatenate([v.labels for _, _, v in views]) if views else np.zeros(0, bool)
        per_cloud = [r["clouds"] for r in records if "clouds" in r]
        manifest["objects"][spec.id] = {
            "shard": shard.name if views else None,
            "views_ok": len(per_cloud),
            "kept": int(len(labels)),
            "positives": int(labels.sum()),
            "negatives": int((~labels).sum()),
            "candidates": sum(c["candidates"] for r in per_cloud for c in r.values()),
            "candidates_positive": sum(
                c["candidates_positive"] for r in per_cloud for c in r.values()
            ),
            "seconds": round(time.perf_counter() - t0, 1),
            "views": records,
        }
        if progress:
            m = manifest["objects"][spec.id]
            print(
                f"{manifest['split']} {spec.id}: {m['views_ok']}/{views_per_object} views, "
                f"{m['positives']} pos / {m['negatives']} neg kept, {m['seconds']} s",
                flush=True,
            )
        # After every object, so an interrupted run leaves a readable split.
        write_json(split_dir / "manifest.json", manifest)
    return manifest


@dataclass(frozen=True)
class GraspDataset:
    """A split loaded into memory: images (N, 15, 60, 60) uint8, labels (N,) bool, and which
    object (index into object_ids), pose and cloud (index into clouds) each image came from."""

    images: np.ndarray
    labels: np.ndarray
    object_index: np.ndarray
    pose_index: np.ndarray
    cloud_index: np.ndarray
    object_ids: tuple[str, ...]
    clouds: tuple[str, ...]


def load_split(data_dir: Path, split: str) -> GraspDataset:
    """Read every shard listed in data_dir/<split>/manifest.json."""
    split_dir = Path(data_dir) / split
    manifest_path = split_dir / "manifest.json"
    if not manifest_path.is_file():
        raise FileNotFoundError(
            f"{manifest_path} not found: generate the split first (bench classifier generate)"
        )
    manifest = json.loads(manifest_path.read_text())
    ids: list[str] = []
    images, labels, obj, pose, cloud = [], [], [], [], []
    for object_id, entry in manifest["objects"].items():
        if entry["shard"] is None:
            continue
        with np.load(split_dir / entry["shard"]) as shard:
            images.append(shard["images"])
            labels.append(shard["labels"])
            pose.append(shard["pose_index"])
            cloud.append(shard["cloud_index"])
        obj.append(np.full(len(labels[-1]), len(ids)))
        ids.append(object_id)
    if not images:
        raise ValueError(f"split {split!r} in {data_dir} has no labelled views")
    return GraspDataset(
        np.concatenate(images),
        np.concatenate(labels),
        np.concatenate(obj),
        np.concatenate(pose),
        np.concatenate(cloud),
        tuple(ids),
        tuple(manifest["clouds"]),
    )
