"""The detector set up for an arm on a table: GPD's approach-direction filter, the robot body
behind the palm above the table, and five distinct selected grasps."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from grasping.candidates import (
    CandidateSettings,
    _lowest_body_z,
    generate_candidates,
)
from grasping.detector import DetectorConfig, detect, select_distinct
from grasping.grasp import to_gpd_hand
from grasping.hand import ArmBody, HandGeometry
from grasping.preprocess import preprocess
from grasping.synthetic import partial_box_cloud

CAMERA = np.array([0.45, 0.25, 0.45])
HAND = HandGeometry.robotiq_2f85()
BODY = ArmBody.kinova_gen3_2f85()


@pytest.fixture(scope="module")
def cloud():
    return preprocess(partial_box_cloud((0.05, 0.12, 0.15), CAMERA), CAMERA)


def _angles_deg(approach: np.ndarray, direction: np.ndarray) -> np.ndarray:
    direction = direction / np.linalg.norm(direction)
    return np.degrees(np.arccos(np.clip(approach @ direction, -1.0, 1.0)))


def test_approach_direction_keeps_the_cone_and_counts_the_rest(cloud) -> None:
    rng = np.random.default_rng
    free, free_counts = generate_candidates(cloud, HAND, CandidateSettings(num_samples=200), rng(1))
    direction = np.array([1.0, 0.0, -1.0])
    settings = CandidateSettings(
        num_samples=200, approach_direction=(1.0, 0.0, -1.0), approach_thresh_rad=math.radians(60)
    )
    cone, counts = generate_candidates(cloud, HAND, settings, rng(1))
    assert np.all(_angles_deg(cone.frames_world[:, :, 0], direction) <= 60.0 + 1e-6)
    outside = _angles_deg(free.frames_world[:, :, 0], direction) > 60.0
    assert counts.rejected_approach == outside.sum() > 0
    assert counts.kept == free_counts.kept - outside.sum()
    # GPD's off setting (a cone wider than every direction) keeps everything.
    wide = dataclasses.replace(settings, approach_thresh_rad=math.pi)
    assert generate_candidates(cloud, HAND, wide, rng(1))[1].kept == free_counts.kept


def _frame(approach, closing) -> np.ndarray:
    approach, closing = np.asarray(approach, float), np.asarray(closing, float)
    return np.column_stack([approach, closing, np.cross(approach, closing)])[None]


def test_the_body_of_a_low_side_grasp_reaches_the_table_and_a_top_grasp_does_not() -> None:
    base = np.array([[0.5, 0.0, 0.03]])
    side = _lowest_body_z(base, _frame([1, 0, 0], [0, 1, 0]), BODY)[0]
    side_turned = _lowest_body_z(base, _frame([1, 0, 0], [0, 0, 1]), BODY)[0]
    # Hand axis vertical: the bracelet's 7.5 cm; closing axis vertical: the open linkage's 7.4 cm.
    assert side == pytest.approx(0.03 - 0.0747)
    assert side_turned == pytest.approx(0.03 - 0.0742)
    top = _lowest_body_z(base, _frame([0, 0, -1], [0, 1, 0]), BODY)[0]
    assert top == pytest.approx(0.03 + 0.0001)  # the body is above the palm (u < 0)
    tilted = _lowest_body_z(base, _frame(np.array([1, 0, -1]) / np.sqrt(2), [0, 1, 0]), BODY)[0]
    assert top > tilted > side


def test_no_grasp_of_a_low_box_puts_the_body_in_the_table() -> None:
    points = partial_box_cloud((0.07, 0.09, 0.06), CAMERA)
    cfg = DetectorConfig(scorer="antipodal", table_z=0.0, seed=0)
    fingers_only = detect(points, CAMERA, cfg)
    with_body = detect(points, CAMERA, dataclasses.replace(cfg, arm_body=BODY))
    assert with_body.diagnostics.rejected_table > fingers_only.diagnostics.rejected_table
    for g in with_body.grasps:
        base, frame = to_gpd_hand(g, HAND)
        assert _lowest_body_z(base[None], frame[None], BODY)[0] >= 0.005 - 1e-9
    assert any(
        _lowest_body_z(*(a[None] for a in to_gpd_hand(g, HAND)), BODY)[0] < 0.005
        for g in fingers_only.grasps
    )


def test_selected_grasps_are_distinct_and_plain_sort_without_separation(cloud) -> None:
    cfg = DetectorConfig(scorer="antipodal", seed=0, num_selected=5)
    points = partial_box_cloud((0.05, 0.12, 0.15), CAMERA)
    plain = detect(points, CAMERA, cfg).grasps
    spread_cfg = dataclasses.replace(cfg, min_separation_m=0.02, min_separation_rad=math.pi / 6)
    spread = detect(points, CAMERA, spread_cfg).grasps
    assert len(spread) == 5 and spread[0].score == plain[0].score
    for i, a in enumerate(spread):
        for b in spread[:i]:
            apart = np.linalg.norm(a.position_world - b.position_world) >= 0.02
            turned = a.rotation_world[:, 0] @ b.rotation_world[:, 0] <= math.cos(math.pi / 6)
            assert apart or turned
    scores = [g.score for g in spread]
    assert scores == sorted(scores, reverse=True)


def test_select_distinct_is_a_plain_sort_when_off(cloud) -> None:
    cands, _ = generate_candidates(
        cloud, HAND, CandidateSettings(num_samples=100), np.random.default_rng(0)
    )
    scores = np.random.default_rng(1).normal(size=len(cands))
    cfg = DetectorConfig(num_selected=7)
    np.testing.assert_array_equal(
        select_distinct(cands, scores, HAND, cfg), np.argsort(-scores, kind="stable")[:7]
    )


def test_arm_body_constants_match_menagerie_measurement() -> None:
    from assets.kinova_gen3.hand_measurement import measure_arm_body

    m = measure_arm_body()
    np.testing.assert_allclose(np.ravel(BODY.boxes[0]), m["linkage"], atol=1e-4)
    np.testing.assert_allclose(np.ravel(BODY.boxes[1]), m["body"], atol=1e-4)
    np.testing.assert_allclose(BODY.wrist_cylinder, m["wrist"], atol=1e-4)
