"""Completion data from the simulator (benchmark/data/completion.py) and its evaluation
(completion/view_metrics.py), on the real assets."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from assets.paths import DataPaths
from benchmark.data.completion import generate
from benchmark.data.completion_views import CompletionDataConfig, ViewSampling, sample_viewpoint
from benchmark.perception.sensor import look_at
from completion.completer import CompletionResult
from completion.dataset import NpzShardDataset
from completion.eval_columns import TRAINED_FRAME_CD
from completion.normalize import fit_partial
from completion.pointops import chamfer_distance_np
from completion.view_metrics import (
    evaluate,
    iter_views,
    mean_over_objects,
    mirror_method,
    no_completion,
    per_object,
    view_metrics,
)

OBJECT = "009_gelatin_box"


def _generate(out, ycb_root, viewpoints="free"):
    return generate(
        out,
        2,
        1,
        seed=1003,
        objects=[OBJECT],
        holdout_model_views=0,
        progress=False,
        paths=DataPaths(ycb_root=ycb_root),
        config=CompletionDataConfig(viewpoints=viewpoints),
    )


@pytest.fixture(scope="module")
def dataset(tmp_path_factory, ycb_root):
    out = tmp_path_factory.mktemp("completion_data")
    return out, _generate(out, ycb_root)


def _arrays(split_dir):
    with np.load(split_dir / "shard_00000.npz") as z:
        return z["partial"].copy(), z["gt"].copy()


def test_partial_points_lie_on_the_gt_surface(dataset) -> None:
    out, _ = dataset
    partial, gt = _arrays(out / "train")
    assert partial.shape == (2, 2048, 3) and gt.shape == (2, 8192, 3)
    for p, g in zip(partial, gt, strict=True):
        d, _ = cKDTree(g).query(p)
        assert np.median(d) < 0.005
    # Two views of one pose: same GT, different partials (different viewpoints).
    np.testing.assert_array_equal(gt[0], gt[1])
    assert not np.allclose(partial[0].mean(0), partial[1].mean(0), atol=1e-4)


def test_manifest_counts_and_views_file(dataset) -> None:
    out, path = dataset
    manifest = json.loads(path.read_text())
    assert manifest["seed"] == 1003
    assert manifest["config"]["n_partial"] == 2048
    for split, n in (("train", 2), ("holdout_views", 1)):
        info = manifest["splits"][split]["objects"][OBJECT]
        assert info["attempted"] == n
        assert info["stored"] + sum(info["skipped"].values()) == n
        assert manifest["splits"][split]["count"] == info["stored"] == n
        assert len(NpzShardDataset(out / split)) == n
        with (out / split / "views.csv").open() as f:
            rows = list(csv.DictReader(f))
        assert [r["object_id"] for r in rows] == [OBJECT] * n
    assert "holdout_models" not in manifest["splits"]
    assert manifest["splits"]["holdout_views"]["objects"][OBJECT]["pose_seed"] == 1004


def test_camera_positions_lie_on_the_cap(dataset) -> None:
    out, _ = dataset
    s = ViewSampling()
    for view in iter_views(out / "train"):
        centre = 0.5 * (view.gt_world.min(0) + view.gt_world.max(0))
        offset = view.camera_pos_world - centre
        slack = math.sqrt(3) * s.target_jitter_m
        assert s.distance_m[0] - slack < np.linalg.norm(offset) < s.distance_m[1] + slack
        assert offset[2] > 0.0


def test_same_seed_gives_identical_arrays(dataset, tmp_path, ycb_root) -> None:
    out, _ = dataset
    _generate(tmp_path, ycb_root)
    for split in ("train", "holdout_views"):
        for a, b in zip(_arrays(out / split), _arrays(tmp_path / split), strict=True):
            np.testing.assert_array_equal(a, b)


def test_look_at_points_the_optical_axis_at_the_target() -> None:
    rng = np.random.default_rng(0)
    target = np.array([0.5, 0.1, 0.05])
    T = sample_viewpoint(target, ViewSampling(target_jitter_m=0.0), rng)
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
    axis = -T[:3, 2]  # MuJoCo cameras look along -z
    to_target = (target - T[:3, 3]) / np.linalg.norm(target - T[:3, 3])
    np.testing.assert_allclose(axis, to_target, atol=1e-12)
    # No roll: the image x axis is horizontal.
    assert abs(look_at(np.array([0.0, 0.0, 0.5]), target)[2, 0]) < 1e-12


def test_evaluate_is_finite_and_matches_a_direct_chamfer(dataset) -> None:
    out, _ = dataset
    rows = evaluate(out / "train", {"none": no_completion, "mirror": mirror_method})
    assert len(rows) == 4
    for row in rows:
        assert all(np.isfinite(row[m]) for m in ("cd_l2_x1000", "cd_l1_x1000", "fscore_0.01"))
    view = next(iter_views(out / "train"))
    norm = fit_partial(view.partial_world)
    direct = chamfer_distance_np(norm.apply(view.partial_world), norm.apply(view.gt_world), "l2")
    assert rows[0]["method"] == "none"
    assert rows[0]["cd_l2_x1000"] == pytest.approx(1000.0 * direct, rel=1e-9)
    means = mean_over_objects(per_object(rows))
    assert means["none"]["n_objects"] == 1
    expected = np.mean([r["cd_l2_x1000"] for r in rows if r["method"] == "none"])
    assert means["none"]["cd_l2_x1000"] == pytest.approx(expected)


def test_the_trained_frame_chamfer_measures_a_baseline_network_where_it_predicts(dataset) -> None:
    out, _ = dataset
    view = next(iter_views(out / "train"))
    norm_p, norm_gt = fit_partial(view.partial_world), fit_partial(view.gt_world)
    # A perfect baseline-normalised network outputs the GT in the GT's own frame; the completer
    # places it with the partial's frame (it knows no other at inference).
    predicted = norm_p.invert(norm_gt.apply(view.gt_world))
    proposal = CompletionResult(
        merged_world=predicted, predicted_world=predicted, observed_world=view.partial_world
    )
    placed = view_metrics(proposal, view.gt_world, view.partial_world, "baseline")
    assert placed[TRAINED_FRAME_CD] == pytest.approx(0.0, abs=1e-9)  # the right shape
    assert placed["cd_l2_x1000"] > 1.0  # in the wrong place for a grasp
    paper = view_metrics(proposal, view.gt_world, view.partial_world)
    assert paper[TRAINED_FRAME_CD] == paper["cd_l2_x1000"] == placed["cd_l2_x1000"]


def test_benchmark_viewpoints_are_the_trials_own_observation(tmp_path, ycb_root) -> None:
    from assets.ycb.build import build_object
    from assets.ycb.catalog import load_catalog
    from benchmark.sim.seeding import Stage, trial_rng
    from benchmark.sim.world import World
    from completion.completer import sample_input

    _generate(tmp_path, ycb_root, viewpoints="benchmark")
    partial, gt = _arrays(tmp_path / "train")
    views = list(iter_views(tmp_path / "train"))
    assert len(views) == 2 and gt.shape == (2, 8192, 3)
    # One camera for every view: the wrist camera at the observation pose.
    np.testing.assert_allclose(views[0].camera_pos_world, views[1].camera_pos_world)
    # Pose 1 of seed 1003 is exactly what a benchmark trial at that seed and pose would see.
    built = build_object(load_catalog(ycb_root).resolve(OBJECT))
    with World(built) as world:
        snap = world.snapshot(1, 1003)
    expected = sample_input(
        snap.perception.object_cloud.points_world,
        2048,
        256,
        trial_rng(1003, OBJECT, 1, Stage.COMPLETION),
    )
    np.testing.assert_allclose(partial[1], expected.astype(np.float32))


def test_data_seeds_are_never_benchmark_seeds(tmp_path) -> None:
    with pytest.raises(ValueError, match="is a benchmark seed"):
        generate(tmp_path, 1, 0, seed=0, objects=[OBJECT], progress=False)
