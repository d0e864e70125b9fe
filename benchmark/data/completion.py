"""Completion training data from this project's simulator: wrist-D430 partial clouds + complete GT.

One sample = one view of one settled object:
- partial (2048, 3): the object cloud that the benchmark's perception produces (D430 noise model,
  the same segmentation: `benchmark.perception.pipeline.perceive` with `SegmentationConfig`), FPS
  to 2048 points (fewer points: all of them plus duplicates, as
  `completion.completer.sample_input` does);
- gt (8192, 3): points sampled uniformly on the complete visual mesh, object frame, mapped to the
  world with the settled `Scene.T_world_object`.
Both are stored in the WORLD frame (metres), so `completion.dataset.NpzShardDataset` normalises
each pair at read time (paper: GT with the partial's T_p, S_p; "baseline" for Table III).

Viewpoints: benchmark.data.completion_views ("benchmark": what a trial sees; "free": a
re-posed wrist camera).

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
import time
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from assets.paths import DataPaths, cache_dir
from assets.ycb.build import BuiltObject, build_object, load_visual_mesh
from assets.ycb.catalog import ObjectSpec, load_catalog
from benchmark.data.completion_views import CompletionDataConfig, ViewSample, object_views
from benchmark.results.files import write_json
from benchmark.sim.seeding import check_data_seed
from benchmark.sim.world import World
from completion.dataset import write_shards
from completion.view_metrics import VIEW_FIELDS, VIEWS_FILE

# 2: viewpoints "benchmark", data pose seeds (>= 1000) enforced.
GENERATOR_VERSION = 2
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
