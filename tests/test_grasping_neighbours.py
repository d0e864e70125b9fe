"""box_pairs (compiled): the order, boxes that hold nothing, points exactly on the faces, far
clouds, and both screens (per query and per group of a shared thin axis) against brute force."""

import numpy as np
import pytest

from grasping.neighbours import box_pairs
from grasping.preprocess import preprocess
from grasping.synthetic import DEFAULT_CAMERA_POS, partial_box_cloud

LO, HI = np.array([0.0, -0.05, -0.01]), np.array([0.06, 0.05, 0.01])


def _brute_force(points, origins, frames, lo, hi):
    coords = np.einsum("qnj,qjk->qnk", points[None] - origins[:, None], frames)
    q, i = np.nonzero(np.all((coords >= lo) & (coords <= hi), axis=2))
    return q, i, coords[q, i]


def _assert_same_pairs(got, want):
    """The same (query, point) pairs in the same order; coordinates up to the einsum's rounding."""
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    np.testing.assert_allclose(got[2], want[2], atol=1e-12)


def _random_frames(rng, n):
    return np.linalg.qr(rng.standard_normal((n, 3, 3)))[0]


def test_empty_inputs_and_empty_boxes():
    for points, origins in (
        (np.zeros((0, 3)), np.zeros((2, 3))),
        (np.ones((4, 3)), np.zeros((0, 3))),
    ):
        q, i, c = box_pairs(points, origins, np.tile(np.eye(3), (len(origins), 1, 1)), LO, HI)
        assert q.dtype == i.dtype == np.int64 and len(q) == len(i) == 0 and c.shape == (0, 3)
    q, i, c = box_pairs(np.ones((4, 3)), np.zeros((3, 3)), np.tile(np.eye(3), (3, 1, 1)), LO, HI)
    assert len(q) == 0 and c.shape == (0, 3)


@pytest.mark.parametrize("shared", [False, True])
def test_points_exactly_on_the_faces_are_inside(shared):
    # Axis-aligned boxes with dyadic bounds and origins: the face coordinates are exact.
    rng = np.random.default_rng(1)
    lo, hi = np.array([0.0, -1 / 16, -1 / 64]), np.array([1 / 16, 1 / 16, 1 / 64])
    origins = rng.integers(-4, 4, (6, 3)) / 32
    frames = np.tile(np.eye(3), (6, 1, 1))
    if not shared:  # distinct thin axes: every query is screened on its own
        frames[:, :, 2] *= np.array([1, -1, 1, -1, 1, -1])[:, None]
        frames[:, :, 1] *= np.array([1, -1, 1, -1, 1, -1])[:, None]
    faces = np.array([lo, hi, [hi[0], lo[1], 0.0], [0.0, 0.0, hi[2]]])
    points = (origins[:, None, :] + faces @ frames.transpose(0, 2, 1)).reshape(-1, 3)
    points = np.concatenate([points, points + 2e-9, rng.normal(0, 0.1, (500, 3))])
    got = box_pairs(points, origins, frames, lo, hi)
    want = _brute_force(points, origins, frames, lo, hi)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)
    on_face = np.arange(4 * 6).reshape(6, 4)
    for q in range(6):  # each query's own face points are in; its hi corner + 2e-9 is out
        assert set(on_face[q]) <= set(got[1][got[0] == q])
        assert on_face[q, 1] + 24 not in set(got[1][got[0] == q])


@pytest.mark.parametrize("shared", [False, True])
def test_far_clouds_and_the_order(shared):
    rng = np.random.default_rng(2)
    points = rng.normal(0, 0.05, (3000, 3)) + [40.0, -25.0, 3.0]  # float32 steps ~4e-6 m here
    origins = points[rng.choice(3000, 30)]
    frames = _random_frames(rng, 30)
    if shared:
        frames[:, :, 2] = frames[::3, :, 2].repeat(3, axis=0)
    got = box_pairs(points, origins, frames, LO, HI)
    want = _brute_force(points, origins, frames, LO, HI)
    assert len(want[0]) > 500
    _assert_same_pairs(got, want)
    assert np.all(np.diff(got[0]) >= 0)
    same_query = np.diff(got[0]) == 0
    assert np.all(np.diff(got[1])[same_query] > 0)  # by point index within a query


@pytest.mark.parametrize("shared_thin_axis", [False, True])
def test_box_pairs_equals_a_brute_force_test_on_a_detector_cloud(shared_thin_axis):
    rng = np.random.default_rng(0)
    points = preprocess(
        partial_box_cloud(camera_pos_world=DEFAULT_CAMERA_POS), DEFAULT_CAMERA_POS
    ).points_world
    origins = points[rng.choice(len(points), 40)] + rng.normal(0, 0.01, (40, 3))
    frames = _random_frames(rng, 40)
    if shared_thin_axis:  # like GPD's hands: 8 rotations about each sample's axis
        axes = _random_frames(rng, 5)
        for q in range(40):
            axis = axes[q % 5][:, 2]
            a = np.cross(axis, rng.standard_normal(3))
            a /= np.linalg.norm(a)
            frames[q] = np.stack([a, np.cross(axis, a), axis], axis=1)
    got = box_pairs(points, origins, frames, LO, HI)
    want = _brute_force(points, origins, frames, LO, HI)
    assert len(want[0]) > 1000
    _assert_same_pairs(got, want)
