"""GPD candidates on a synthetic partial box: collision-free, sensible, deterministic, explained."""

import dataclasses

import numpy as np
import pytest

from grasping.candidates import (
    CandidateCounts,
    CandidateSettings,
    HandCandidates,
    _lateral_bins,
    _lowest_hand_z,
    _SearchGeometry,
    candidates_at,
    draw_samples,
    generate_candidates,
)
from grasping.detector import DetectorConfig, detect
from grasping.grasp import to_gpd_hand
from grasping.hand import HandGeometry
from grasping.hand_search import (
    _BIN_CELLS,
    _bin_in_window,
    _bin_windows,
    _reach_points,
    normal_moments,
)
from grasping.neighbours import box_pairs
from grasping.preprocess import preprocess
from grasping.synthetic import partial_box_cloud

CAMERA = np.array([0.45, 0.25, 0.45])
BOX = (0.05, 0.12, 0.15)
HAND = HandGeometry.robotiq_2f85()


@pytest.fixture(scope="module")
def cloud():
    return preprocess(partial_box_cloud(BOX, CAMERA), CAMERA)


@pytest.fixture(scope="module")
def candidates(cloud):
    return generate_candidates(
        cloud, HAND, CandidateSettings(num_samples=200), np.random.default_rng(1)
    )


def _brute_force_collisions(points: np.ndarray, base: np.ndarray, frame: np.ndarray) -> dict:
    """Count cloud points inside each hand volume with a plain point-in-box test."""
    uvw = (points - base) @ frame  # coordinates along approach, binormal, axis
    u, v, w = uvw.T
    half_a, half_o, half_h = HAND.aperture / 2, HAND.outer_diameter / 2, HAND.hand_height / 2
    slab = np.abs(w) <= half_h
    along_fingers = (u >= 0) & (u <= HAND.hand_depth)
    left = slab & along_fingers & (v >= -half_o) & (v <= -half_a)
    right = slab & along_fingers & (v >= half_a) & (v <= half_o)
    palm = slab & (u >= -HAND.palm_depth) & (u < 0) & (np.abs(v) <= half_o)
    closing = slab & along_fingers & (np.abs(v) < half_a)
    return {
        "left": left.sum(),
        "right": right.sum(),
        "palm": palm.sum(),
        "closing": closing.sum(),
        "v": v[closing],
    }


def test_no_candidate_has_a_point_in_a_finger_or_the_palm(cloud, candidates):
    cands, counts = candidates
    assert len(cands) > 100
    assert counts.kept == len(cands)
    assert counts.hands_tested == 200 * 8 * 10
    for base, frame, width in zip(cands.base_world, cands.frames_world, cands.width_m, strict=True):
        hits = _brute_force_collisions(cloud.points_world, base, frame)
        assert hits["left"] == hits["right"] == hits["palm"] == 0
        assert hits["closing"] >= 1
        assert width == pytest.approx(np.ptp(hits["v"]), abs=1e-9)
        assert 0 <= width <= HAND.max_aperture


def test_candidates_are_deepened_toward_the_object(cloud, candidates):
    # Hands deepen until the palm meets the object, or one 5 mm step short of it.
    cands, _ = candidates
    gaps = []
    for base, frame in zip(cands.base_world, cands.frames_world, strict=True):
        uvw = (cloud.points_world - base) @ frame
        inside = (np.abs(uvw[:, 2]) <= HAND.hand_height / 2) & (
            np.abs(uvw[:, 1]) < HAND.aperture / 2
        )
        gaps.append(uvw[inside, 0][uvw[inside, 0] >= 0].min())
    assert np.median(gaps) < 0.005


def test_frames_are_right_handed_rotations(candidates):
    cands, _ = candidates
    f = cands.frames_world
    np.testing.assert_allclose(
        np.einsum("cji,cjk->cik", f, f), np.broadcast_to(np.eye(3), f.shape), atol=1e-9
    )
    np.testing.assert_allclose(np.linalg.det(f), 1.0, atol=1e-9)


def test_approach_filter(cloud):
    cands, counts = generate_candidates(
        cloud,
        HAND,
        CandidateSettings(num_samples=200, approach_z_max=0.0),
        np.random.default_rng(1),
    )
    assert np.all(cands.frames_world[:, 2, 0] <= 0.0)
    assert counts.rejected_approach > 0
    assert (
        counts.kept == counts.hands_feasible - counts.rejected_approach - counts.rejected_aperture
    )


def test_best_antipodal_grasp_closes_across_the_narrow_side():
    res = detect(partial_box_cloud(BOX, CAMERA), CAMERA, DetectorConfig(scorer="antipodal"))
    assert len(res.grasps) == 5
    assert [g.rank for g in res.grasps] == list(range(5))
    assert all(a.score >= b.score for a, b in zip(res.grasps, res.grasps[1:], strict=False))
    best = res.grasps[0]
    # The box's 5 cm side is along world x; the 12 cm and 15 cm sides do not fit in 85 mm.
    assert abs(best.closing[0]) > np.cos(np.deg2rad(20))
    assert 0.045 < best.width_m < 0.06
    # Every returned grasp is collision-free in the cloud the detector saw.
    seen = preprocess(partial_box_cloud(BOX, CAMERA), CAMERA).points_world
    for g in res.grasps:
        base, frame = to_gpd_hand(g, HAND)
        hits = _brute_force_collisions(seen, base, frame)
        assert hits["left"] == hits["right"] == hits["palm"] == 0


@pytest.mark.parametrize("n_points", [0, 5])
def test_tiny_cloud_gives_no_grasp_and_a_reason(n_points):
    res = detect(
        partial_box_cloud(BOX, CAMERA)[:n_points], CAMERA, DetectorConfig(scorer="antipodal")
    )
    assert res.grasps == []
    assert "need at least" in res.diagnostics.reason
    assert res.diagnostics.points_in == n_points


def test_colliding_everywhere_is_explained():
    # A 1 mm opening on a noisy (thick) surface: every placement hits the cloud.
    tiny = dataclasses.replace(HAND, outer_diameter=2 * HAND.finger_width + 0.001)
    pts = partial_box_cloud(BOX, CAMERA, noise_m=0.002, rng=np.random.default_rng(0))
    res = detect(pts, CAMERA, DetectorConfig(scorer="antipodal", num_samples=50), hand=tiny)
    assert res.grasps == []
    d = res.diagnostics
    assert d.hands_tested == 4000
    assert d.rejected_finger_collision + d.rejected_palm_collision == 4000
    assert "all 4000 hand placements collided" in d.reason


def test_same_seed_same_output_and_seed_matters():
    cfg = DetectorConfig(scorer="antipodal", num_samples=150, seed=7)
    pts = partial_box_cloud(BOX, CAMERA)
    a, b = detect(pts, CAMERA, cfg), detect(pts, CAMERA, cfg)
    assert [g.to_dict() for g in a.grasps] == [g.to_dict() for g in b.grasps]
    assert a.diagnostics == b.diagnostics
    c = detect(pts, CAMERA, DetectorConfig(scorer="antipodal", num_samples=150, seed=8))
    assert [g.to_dict() for g in a.grasps] != [g.to_dict() for g in c.grasps]


def test_cnn_scorer_without_shipped_weights_says_how_to_get_one():
    # Only 15-channel weights are shipped: the 3-channel variant needs a classifier.
    with pytest.raises(ValueError, match="train_lenet"):
        detect(partial_box_cloud(BOX, CAMERA), CAMERA, DetectorConfig(scorer="cnn", channels=3))


def test_empty_candidates_type():
    assert len(HandCandidates.empty()) == 0


def test_table_filter_removes_hands_reaching_below_the_table() -> None:
    """A flat 3 cm box: without the table GPD proposes side grasps through it; with it, none."""
    points = partial_box_cloud((0.07, 0.09, 0.03), CAMERA)
    cfg = DetectorConfig(scorer="antipodal", seed=0)
    free = detect(points, CAMERA, cfg)
    lowest = min(g.position_world[2] for g in free.grasps)
    assert lowest < 0.02  # side grasps near the table top (z = 0)
    tabled = detect(points, CAMERA, dataclasses.replace(cfg, table_z=0.0))
    assert tabled.diagnostics.rejected_table > 0
    for g in tabled.grasps:
        base, frame = to_gpd_hand(g, HAND)
        assert _lowest_hand_z(base[None], frame[None], HAND)[0] >= 0.005 - 1e-9


def test_bin_lookup_is_searchsorted_right() -> None:
    """The kernel's table + window lookup counts the edges <= v exactly, also for values on, next
    to and far from the edges, and with edges closer together than its cells (windows > 1)."""
    geo = _SearchGeometry.build(HAND, CandidateSettings())
    regular, _, _ = _lateral_bins(geo.offsets, HAND.aperture / 2, HAND.outer_diameter / 2)
    crowded = np.sort(np.concatenate([regular, regular[:5] + 1e-7, [regular[-1] + 1e-12]]))
    rng = np.random.default_rng(0)
    for edges in (regular, crowded):
        first, width, per_m, padded = _bin_windows(edges)
        values = np.concatenate(
            [
                rng.uniform(edges[0] - 0.05, edges[-1] + 0.05, 20000),
                edges,
                np.nextafter(edges, -np.inf),
                np.nextafter(edges, np.inf),
                [-1e9, 1e9],
            ]
        )
        cells = np.clip((values - edges[0]) * per_m, 0.0, _BIN_CELLS - 1.0).astype(np.int64)
        got = [
            _bin_in_window(v, first[c], width, padded) for v, c in zip(values, cells, strict=True)
        ]
        np.testing.assert_array_equal(got, np.searchsorted(edges, values, side="right"))
    assert _bin_windows(crowded)[1] > 1


def test_normal_moments_add_in_pair_order_like_bincount(cloud) -> None:
    rng = np.random.default_rng(1)
    query = np.sort(rng.integers(0, 7, 500))
    index = rng.integers(0, len(cloud), 500)
    n = cloud.normals_world[index]
    outer = (n[:, :, None] * n[:, None, :]).reshape(-1, 9)
    want = np.stack([np.bincount(query, outer[:, k], minlength=9) for k in range(9)], axis=1)
    np.testing.assert_array_equal(normal_moments(query, index, cloud.normals_world, 9), want)


def test_reach_points_are_the_box_pairs_in_the_disc(cloud) -> None:
    """The kernel's hand-reach test gives the float64 coordinates box_pairs gives."""
    rng = np.random.default_rng(2)
    centres = cloud.points_world[rng.choice(len(cloud), 6, replace=False)]
    axes = np.linalg.qr(rng.standard_normal((6, 3, 3)))[0].transpose(0, 2, 1).copy()
    half, reach = np.array([0.08, 0.08, 0.011]), 0.08
    q, _, coords = box_pairs(cloud.points_world, centres, axes.transpose(0, 2, 1), -half, half)
    near = coords[:, 0] ** 2 + coords[:, 1] ** 2 <= reach**2
    scratch = [np.empty(len(cloud)) for _ in range(4)]
    w, slab, rn, rb = scratch[0], np.empty(len(cloud), np.int64), scratch[2], scratch[3]
    points_t = np.ascontiguousarray(cloud.points_world.T)
    for k in range(6):
        count = _reach_points(points_t, centres[k], axes[k], half, reach**2, w, slab, rn, rb)
        mine = near & (q == k)
        assert count == mine.sum() > 50
        np.testing.assert_array_equal(rn[:count], coords[mine, 0])
        np.testing.assert_array_equal(rb[:count], coords[mine, 1])


def test_one_sample_repeated_and_unsorted_samples(cloud) -> None:
    """Hands come by sample index then orientation whatever the order of the samples; a repeated
    sample repeats its hands (orientation by orientation)."""
    settings = CandidateSettings()
    samples = draw_samples(cloud, CandidateSettings(num_samples=40), np.random.default_rng(4))
    one, one_counts = candidates_at(cloud, samples[3:4], HAND, settings)
    assert len(one) > 0 and np.all(one.sample_index == samples[3])
    assert one_counts.hands_tested == settings.num_orientations * settings.num_placements
    both, _ = candidates_at(cloud, samples[[3, 3]], HAND, settings)
    for field in dataclasses.fields(one):
        np.testing.assert_array_equal(
            getattr(both, field.name), np.repeat(getattr(one, field.name), 2, axis=0)
        )
    ordered, counts = candidates_at(cloud, samples, HAND, settings)
    shuffled, shuffled_counts = candidates_at(cloud, samples[::-1], HAND, settings)
    assert counts == shuffled_counts
    for field in dataclasses.fields(ordered):
        np.testing.assert_array_equal(getattr(shuffled, field.name), getattr(ordered, field.name))


def test_no_feasible_hand_gives_empty_candidates_and_counts_that_add_up() -> None:
    # A 1 mm opening on a noisy (thick) surface: every placement hits the cloud.
    tiny = dataclasses.replace(HAND, outer_diameter=2 * HAND.finger_width + 0.001)
    pts = partial_box_cloud(BOX, CAMERA, noise_m=0.002, rng=np.random.default_rng(0))
    cloud = preprocess(pts, CAMERA)
    samples = draw_samples(cloud, CandidateSettings(num_samples=30), np.random.default_rng(5))
    cands, counts = candidates_at(cloud, samples, tiny, CandidateSettings())
    assert len(cands) == 0 and cands.base_world.shape == (0, 3)
    assert counts.hands_feasible == counts.kept == 0
    assert (
        counts.rejected_palm_collision
        + counts.rejected_finger_collision
        + counts.rejected_empty_closing
        == counts.hands_tested
        == 30 * 8 * 10
    )
    none, none_counts = candidates_at(cloud, np.zeros(0, np.int64), HAND, CandidateSettings())
    assert len(none) == 0 and none_counts == CandidateCounts()
