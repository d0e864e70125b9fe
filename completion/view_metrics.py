"""Completion metrics per view and per object, as in 3DSGrasp's Table I (pure numpy/torch).

A method maps one world-frame partial cloud (and the camera centre it was seen from) to the cloud it
proposes for the whole object (world frame, m):
- "none": the partial itself (no completion),
- "mirror": `completion.mirror.MirrorCompleter` (merged = mirrored + observed),
- "network": `completion.completer.NetworkCompleter` (merged = 6144 predicted + 2048 observed,
  the paper's PC = PM u PP).

Chamfer metrics are computed in the partial's normalised frame, as in the paper: both the proposal
and the GT are mapped with the PARTIAL's T_p, S_p (`completion.normalize.fit_partial`), so
distances are in units of the partial's max radius. Per sample: L2 Chamfer x 1000 (the paper's
tables), L1 Chamfer x 1000 and the F-score at 0.01 normalised units (1% of the partial's radius).
Beside them, `cd_l2_x1000_trained_frame`: the L2 Chamfer x 1000 in the frame the completer was
trained to predict in (Table III): the partial's frame for the paper's normalisation (equal to
`cd_l2_x1000`), the GT's own centroid and radius for the baseline normalisation (the network's
output is its prediction taken back to the partial's frame, which the completer placed with the
partial's T_p, S_p). The yardstick for grasping is in metres, in the world frame
(completion.metrics, as in a `bench run` trial record): p50 / p90 mm from the predicted points
to the GT surface sample, and the coverage of the hidden GT surface within 5 mm.

Datasets: a `completion.dataset.write_shards` folder in the world frame with a views.csv (one row
per pair, in shard order: object_id, camera position, ...), as written by
benchmark/data/completion.py.
"""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from completion.completer import Completer, CompletionResult
from completion.eval_columns import METRICS, TRAINED_FRAME_CD
from completion.metrics import surface_accuracy
from completion.mirror import MirrorCompleter
from completion.normalize import GtNormMode, fit_partial, normalize_pair
from completion.pointops import chamfer_distance_np, fscore_np

VIEWS_FILE = "views.csv"
VIEW_FIELDS = (
    "object_id",
    "pose_index",
    "view_index",
    "cam_x",
    "cam_y",
    "cam_z",
    "n_segmented",
    "median_gt_distance_mm",
)
FSCORE_THRESHOLD = 0.01

# (partial_world (N, 3), camera_pos_world (3,)) -> the proposal (merged and predicted points).
Method = Callable[[np.ndarray, np.ndarray], CompletionResult]


@dataclass(frozen=True)
class View:
    """One evaluation pair; points in the world frame (m)."""

    object_id: str
    partial_world: np.ndarray
    gt_world: np.ndarray
    camera_pos_world: np.ndarray


def iter_views(root: str | Path) -> Iterator[View]:
    """The pairs of a world-frame shard folder with their views.csv rows, in order."""
    root = Path(root)
    manifest = json.loads((root / "manifest.json").read_text())
    if manifest.get("frame") != "world":
        raise ValueError(f"{root}: evaluation needs a world-frame dataset (camera positions)")
    views_path = root / VIEWS_FILE
    if not views_path.is_file():
        raise FileNotFoundError(f"{views_path} not found: generate the data with views.csv")
    with views_path.open() as f:
        rows = list(csv.DictReader(f))
    if len(rows) != manifest["count"]:
        raise ValueError(f"{views_path} has {len(rows)} rows for {manifest['count']} pairs")
    i = 0
    for shard in manifest["shards"]:
        with np.load(root / shard["file"]) as z:
            partial, gt = z["partial"], z["gt"]
        for p, g in zip(partial, gt, strict=True):
            row = rows[i]
            cam = np.array([float(row["cam_x"]), float(row["cam_y"]), float(row["cam_z"])])
            yield View(row["object_id"], p.astype(np.float64), g.astype(np.float64), cam)
            i += 1


def no_completion(partial_world: np.ndarray, camera_pos_world: np.ndarray) -> CompletionResult:
    return CompletionResult(partial_world, np.zeros((0, 3)), partial_world)


def mirror_method(partial_world: np.ndarray, camera_pos_world: np.ndarray) -> CompletionResult:
    return MirrorCompleter(camera_pos_world)(partial_world)


def completer_method(completer: Completer) -> Method:
    """A camera-independent `Completer` (e.g. NetworkCompleter) as a Method."""

    def run(partial_world: np.ndarray, camera_pos_world: np.ndarray) -> CompletionResult:
        return completer(partial_world)

    return run


def view_metrics(
    proposal: CompletionResult,
    gt_world: np.ndarray,
    partial_world: np.ndarray,
    trained_norm: GtNormMode = "paper",
) -> dict[str, float]:
    """The METRICS of one proposal against the GT: Chamfer and F-score of the merged cloud in the
    partial's normalised frame, surface accuracy of the predicted points in mm; and
    TRAINED_FRAME_CD for a completer trained with the GT normalised by `trained_norm`."""
    norm = fit_partial(partial_world)
    pred, gt = norm.apply(proposal.merged_world), norm.apply(gt_world)
    accuracy = surface_accuracy(proposal.predicted_world, partial_world, gt_world)
    cd_l2 = 1000.0 * chamfer_distance_np(pred, gt, "l2")
    if trained_norm == "paper":
        trained_frame = cd_l2
    else:
        _, gt_trained, _ = normalize_pair(partial_world, gt_world, trained_norm)
        trained_frame = 1000.0 * chamfer_distance_np(pred, gt_trained, "l2")
    return {
        "cd_l2_x1000": cd_l2,
        "cd_l1_x1000": 1000.0 * chamfer_distance_np(pred, gt, "l1"),
        "fscore_0.01": fscore_np(pred, gt, FSCORE_THRESHOLD),
        **accuracy.columns(),
        TRAINED_FRAME_CD: trained_frame,
    }


def evaluate(
    root: str | Path,
    methods: dict[str, Method],
    max_views_per_object: int | None = None,
    progress: bool = False,
    trained_norms: Mapping[str, GtNormMode] | None = None,
) -> list[dict[str, float | str]]:
    """Per-view rows {object_id, method, view, *METRICS, TRAINED_FRAME_CD} for every method on
    the dataset at `root` (the first `max_views_per_object` views of each object, or all);
    `trained_norms`: the GT normalisation a method was trained with (default "paper")."""
    norms = trained_norms or {}
    rows: list[dict[str, float | str]] = []
    seen: dict[str, int] = defaultdict(int)
    for view in tqdm(iter_views(root), desc=Path(root).name, unit="view", disable=not progress):
        if max_views_per_object is not None and seen[view.object_id] >= max_views_per_object:
            continue
        index = seen[view.object_id]
        seen[view.object_id] += 1
        for name, method in methods.items():
            proposal = method(view.partial_world, view.camera_pos_world)
            metrics = view_metrics(
                proposal, view.gt_world, view.partial_world, norms.get(name, "paper")
            )
            rows.append({"object_id": view.object_id, "method": name, "view": index, **metrics})
    return rows


def _nanmean(values: list[float]) -> float:
    """Mean over the finite values (NaN when there are none: e.g. p90 of no predicted points)."""
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else float("nan")


def per_object(rows: list[dict[str, float | str]]) -> dict[tuple[str, str], dict[str, float]]:
    """(method, object_id) -> mean of each metric over that object's views, plus n_views."""
    groups: dict[tuple[str, str], list[dict[str, float | str]]] = defaultdict(list)
    for row in rows:
        groups[(str(row["method"]), str(row["object_id"]))].append(row)
    return {
        key: {
            **{m: _nanmean([float(r[m]) for r in group]) for m in METRICS},
            "n_views": float(len(group)),
        }
        for key, group in groups.items()
    }


def mean_over_objects(
    objects: dict[tuple[str, str], dict[str, float]],
) -> dict[str, dict[str, float]]:
    """method -> mean over objects of the per-object means (every object weighs the same), plus
    the median over objects of the L2 Chamfer (`cd_l2_x1000_median`, robust to a few failures)."""
    by_method: dict[str, list[dict[str, float]]] = defaultdict(list)
    for (method, _), values in objects.items():
        by_method[method].append(values)
    return {
        method: {
            **{m: _nanmean([v[m] for v in values]) for m in METRICS},
            "cd_l2_x1000_median": float(np.median([v["cd_l2_x1000"] for v in values])),
            "n_objects": float(len(values)),
        }
        for method, values in by_method.items()
    }
