"""GPD's antipodal labelling rule on a complete box."""

import numpy as np

from grasping.antipodal import antipodal_labels, antipodal_scores, contact_stats, is_antipodal
from grasping.candidates import HandCandidates, points_in_hand_box
from grasping.hand import HandGeometry
from grasping.synthetic import box_surface

HAND = HandGeometry.robotiq_2f85()
BOX = (0.05, 0.12, 0.15)


def _top_down_hand(center_xy, closing_xy) -> HandCandidates:
    """A hand above the box top (palm 1 cm above it) approaching straight down."""
    approach = np.array([0.0, 0.0, -1.0])
    closing = np.array([*closing_xy, 0.0]) / np.linalg.norm(closing_xy)
    frame = np.column_stack([approach, closing, np.cross(approach, closing)])
    base = np.array([*center_xy, BOX[2] + 0.01])
    return HandCandidates(base[None], frame[None], np.array([0.05]), np.array([0]))


def _complete_box():
    return box_surface(BOX, np.array([0, 0, BOX[2] / 2]), spacing_m=0.002, drop_bottom=False)


def test_centred_grasp_across_the_narrow_side_is_positive():
    pts, normals = _complete_box()
    hand = _top_down_hand((0.0, 0.0), (1.0, 0.0))
    stats = contact_stats(pts, normals, hand, HAND)
    assert stats.viable_left[0] >= 6 and stats.viable_right[0] >= 6
    assert antipodal_labels(pts, normals, hand, HAND)[0]


def test_grasp_closing_on_a_vertical_edge_is_negative():
    pts, normals = _complete_box()
    hand = _top_down_hand((BOX[0] / 2, BOX[1] / 2), (1.0, 1.0))  # diagonal across the corner edge
    assert not antipodal_labels(pts, normals, hand, HAND)[0]
    stats = contact_stats(pts, normals, hand, HAND)
    assert min(stats.viable_left[0], stats.viable_right[0]) < 6


def test_scores_prefer_the_antipodal_grasp_and_punish_facing_away_contacts():
    pts, normals = _complete_box()
    good = _top_down_hand((0.0, 0.0), (1.0, 0.0))
    edge = _top_down_hand((BOX[0] / 2, BOX[1] / 2), (1.0, 1.0))
    s_good = antipodal_scores(pts, normals, good, HAND)[0]
    s_edge = antipodal_scores(pts, normals, edge, HAND)[0]
    assert s_good > s_edge
    # Only the +x wall between the fingers: both fingers would touch the same outward face.
    wall = pts[:, 0] > BOX[0] / 2 - 1e-9
    wall_hand = _top_down_hand((BOX[0] / 2, 0.0), (1.0, 0.0))
    assert antipodal_scores(pts[wall], normals[wall], wall_hand, HAND)[0] == -1.0


def test_the_one_hand_form_labels_as_the_candidates_form():
    pts, normals = _complete_box()
    centred = _top_down_hand((0.0, 0.0), (1.0, 0.0))
    edge = _top_down_hand((BOX[0] / 2, BOX[1] / 2), (1.0, 1.0))
    for hand, expected in ((centred, True), (edge, False)):
        half_a, half_h = HAND.aperture / 2, HAND.hand_height / 2
        lo, hi = np.array([0, -half_a, -half_h]), np.array([HAND.hand_depth, half_a, half_h])
        _, index, uvw = points_in_hand_box(pts, hand, lo, hi)
        v, along = uvw[:, 1], normals[index] @ hand.frames_world[0, :, 1]
        label = antipodal_labels(pts, normals, hand, HAND)[0]
        assert is_antipodal(v, along, v.min(), v.max()) == label == expected
