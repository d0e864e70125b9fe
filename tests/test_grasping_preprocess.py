"""Cropping, voxelisation and camera-facing PCA normals."""

import numpy as np
import pytest

from grasping.preprocess import (
    _lexicographic_key,
    crop_workspace,
    estimate_normals,
    preprocess,
    voxel_downsample,
)


def _plane(n: int = 40, spacing: float = 0.002) -> np.ndarray:
    g = np.arange(n) * spacing
    xx, yy = np.meshgrid(g, g)
    return np.column_stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)])


def test_voxel_downsample_keeps_one_centroid_per_voxel():
    pts = np.array([[0.0005, 0.0005, 0.0005], [0.0025, 0.0025, 0.0025], [0.0105, 0, 0]])
    out = voxel_downsample(pts, 0.003)
    assert len(out) == 2
    np.testing.assert_allclose(sorted(out[:, 0]), [0.0015, 0.0105])


def test_crop_and_nan_removal():
    pts = np.array([[0, 0, 0], [np.nan, 0, 0], [2, 0, 0], [0.5, 0.5, 0.5]], dtype=float)
    cloud = preprocess(pts, np.array([0, 0, 1.0]), np.array([[-1, -1, -1], [1, 1, 1]]), 0.003)
    assert len(cloud) == 2
    assert len(crop_workspace(pts[[0, 2]], np.array([[-1, -1, -1], [1, 1, 1]]))) == 1


def test_plane_normals_face_the_camera():
    pts = _plane()
    for cam_z, sign in ((1.0, 1.0), (-1.0, -1.0)):
        n = estimate_normals(pts, np.array([0.04, 0.04, cam_z]), 0.03)
        np.testing.assert_allclose(n[:, 2], sign, atol=1e-9)


def test_normals_follow_a_tilted_plane():
    rng = np.random.default_rng(0)
    rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    pts = _plane() @ rot.T
    n = estimate_normals(pts, pts.mean(axis=0) + rot[:, 2], 0.03)
    np.testing.assert_allclose(n @ rot[:, 2], 1.0, atol=1e-9)


def _sphere(n: int, radius: float = 0.05) -> np.ndarray:
    v = np.random.default_rng(0).normal(size=(n, 3))
    return np.array([0.5, 0.0, 0.1]) + radius * v / np.linalg.norm(v, axis=1, keepdims=True)


def test_unseen_points_get_outward_normals_and_seen_ones_face_the_camera():
    points = _sphere(20_000)
    camera = np.array([0.5, 0.0, 0.6])  # above: it sees the upper half
    seen = points[:, 2] > 0.1
    cloud = preprocess(points, camera, voxel_m=0.003, seen=seen)
    outward = cloud.points_world - np.array([0.5, 0.0, 0.1])
    dots = np.einsum("ij,ij->i", cloud.normals_world, outward)
    assert cloud.seen is not None and 0.3 < cloud.seen.mean() < 0.7
    assert (dots[~cloud.seen] > 0).all()  # outward, although they face away from the camera
    plain = preprocess(points, camera, voxel_m=0.003)
    assert (np.einsum("ij,ij->i", plain.normals_world, outward)[~cloud.seen] < 0).mean() > 0.9
    np.testing.assert_array_equal(cloud.points_world, plain.points_world)
    np.testing.assert_array_equal(cloud.normals_world[cloud.seen], plain.normals_world[cloud.seen])
    assert len(cloud.seen_points()) == cloud.seen.sum()


def test_all_seen_is_plain_gpd_preprocessing():
    points = _sphere(5000)
    points[::50] = np.nan
    camera = np.array([0.5, 0.0, 0.6])
    box = np.array([[0.0, -1.0, 0.08], [1.0, 1.0, 1.0]])
    plain = preprocess(points, camera, box, 0.003)
    flagged = preprocess(points, camera, box, 0.003, seen=np.ones(len(points), bool))
    np.testing.assert_array_equal(plain.points_world, flagged.points_world)
    np.testing.assert_array_equal(plain.normals_world, flagged.normals_world)
    assert plain.seen is None and flagged.seen.all()


def test_cells_are_numbered_like_a_lexicographic_unique_of_the_rows():
    # The cell order decides the order of the voxel centroids, and so every later stage.
    rng = np.random.default_rng(3)
    cells = np.floor(rng.normal(scale=40.0, size=(5000, 3)) - 7.0)
    _, expected = np.unique(cells.astype(np.int64), axis=0, return_inverse=True)
    _, got = np.unique(_lexicographic_key(cells), return_inverse=True)
    np.testing.assert_array_equal(got, expected.reshape(-1))


def test_a_cloud_spanning_too_many_cells_says_to_crop_it():
    points = np.array([[0.0, 0.0, 0.0], [1e7, 1e7, 1e7]])
    with pytest.raises(ValueError, match="crop the cloud"):
        voxel_downsample(points, 0.003)
