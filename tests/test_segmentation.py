"""Tests for benchmark.perception.segmentation on synthetic numpy scenes with known point labels."""

from __future__ import annotations

import numpy as np
import pytest

from benchmark.perception.segmentation import (
    SegmentationConfig,
    mask_from_indices,
    mask_iou,
    segment_object,
    statistical_outlier_mask,
)
from benchmark.perception.sensor import CameraIntrinsics, PointCloud, depth_to_cloud

CFG = SegmentationConfig(table_top_z=0.0, workspace_center_xy=(0.55, 0.0))
CAMERA = np.array([0.15, 0.0, 0.5])


def _grid(lo: tuple[float, float], hi: tuple[float, float], step: float) -> np.ndarray:
    a, b = np.meshgrid(np.arange(lo[0], hi[0], step), np.arange(lo[1], hi[1], step))
    return np.stack([a.ravel(), b.ravel()], axis=1)


def _box_surface(lo: np.ndarray, hi: np.ndarray, step: float) -> np.ndarray:
    """Top, -x and -y faces of a box: what a camera at low x, y sees."""
    top = _grid((lo[0], lo[1]), (hi[0], hi[1]), step)
    front = _grid((lo[1], lo[2]), (hi[1], hi[2]), step)
    side = _grid((lo[0], lo[2]), (hi[0], hi[2]), step)
    return np.concatenate(
        [
            np.column_stack([top, np.full(len(top), hi[2])]),
            np.column_stack([np.full(len(front), lo[0]), front]),
            np.column_stack([side[:, 0], np.full(len(side), lo[1]), side[:, 1]]),
        ]
    )


def _scene(seed: int, with_object: bool = True) -> tuple[PointCloud, np.ndarray]:
    """Noisy table (top z = 0) + box object + small distractor + background + outliers.

    Returns the cloud (pixel_index = point index, image_shape (1, N)) and the object labels.
    """
    rng = np.random.default_rng(seed)
    table_xy = _grid((0.2, -0.4), (0.9, 0.4), 0.004)
    # The object: the bounding box of YCB's 006_mustard_bottle (9.5 x 5.8 x 19 cm).
    obj_lo, obj_hi = np.array([0.52, -0.04, 0.0]), np.array([0.615, 0.018, 0.19])
    under_obj = np.all((table_xy >= obj_lo[:2]) & (table_xy <= obj_hi[:2]), axis=1)
    table = np.column_stack([table_xy[~under_obj], np.zeros(np.count_nonzero(~under_obj))])
    parts = [table]
    labels = [np.zeros(len(table), bool)]
    if with_object:
        obj = _box_surface(obj_lo, obj_hi, 0.002)
        parts.append(obj)
        labels.append(np.ones(len(obj), bool))
        distractor = _box_surface(np.array([0.35, 0.2, 0.0]), np.array([0.38, 0.23, 0.03]), 0.002)
        parts.append(distractor)
        labels.append(np.zeros(len(distractor), bool))
    floor = np.column_stack([_grid((1.0, -1.0), (2.0, 1.0), 0.02), np.full(5000, -0.75)])
    wall = np.column_stack([np.full(2000, 2.5), rng.uniform(-1, 1, (2000, 2))])
    # Isolated points in the workspace above the table (specks of noise or flying pixels).
    specks = rng.uniform([0.25, -0.3, 0.02], [0.85, 0.3, 0.35], (40, 3))
    specks = specks[np.linalg.norm(specks[:, :2] - [0.56, 0.0], axis=1) > 0.1]
    # Flying pixels 8 mm in front of the object's front face: they touch its cluster.
    flying = np.column_stack(
        [np.full(5, obj_lo[0] - 0.008), rng.uniform(-0.03, 0.01, 5), rng.uniform(0.03, 0.17, 5)]
    )
    for extra in (floor, wall, specks, flying):
        parts.append(extra)
        labels.append(np.zeros(len(extra), bool))
    points = np.concatenate(parts)
    points[:, 2] += rng.normal(0.0, 0.001, len(points))
    order = rng.permutation(len(points))  # no help from the construction order
    cloud = PointCloud(points[order], CAMERA, np.arange(len(points)), (1, len(points)))
    return cloud, np.concatenate(labels)[order]


def test_segments_the_object_with_high_iou() -> None:
    cloud, is_object = _scene(seed=0)
    result = segment_object(cloud, CFG, np.random.default_rng(0))
    assert result.ok, result.reason
    a, b, c, d = result.plane
    assert c > 0.999 and abs(d) < 1e-3  # the table top z = 0, normal up
    assert result.n_clusters >= 3  # object, distractor, specks
    pred = mask_from_indices(result.object_cloud.pixel_index, cloud.image_shape)
    gt = is_object.reshape(cloud.image_shape)
    assert mask_iou(pred, gt) >= 0.95
    assert not np.any(pred & ~gt)  # flying pixels and the distractor are not taken
    np.testing.assert_array_equal(result.object_cloud.camera_pos_world, CAMERA)
    assert result.n_input == len(cloud) > result.n_cropped > result.n_above_plane
    assert result.n_chosen_cluster - result.n_outliers_removed == len(result.object_cloud)


def test_table_only_scene_gives_empty_cloud_with_reason() -> None:
    cloud, _ = _scene(seed=1, with_object=False)
    result = segment_object(cloud, CFG, np.random.default_rng(0))
    assert not result.ok
    assert len(result.object_cloud) == 0
    assert result.object_cloud.points_world.shape == (0, 3)
    assert len(result.object_cloud.pixel_index) == 0
    assert result.plane is not None  # the table was found; only specks stood on it
    assert "cluster" in result.reason or "above the table" in result.reason


@pytest.mark.parametrize("n_points", [0, 10])
def test_nearly_empty_cloud_does_not_crash(n_points: int) -> None:
    pts = np.random.default_rng(0).uniform(0.3, 0.7, (n_points, 3))
    result = segment_object(PointCloud(pts, CAMERA), CFG, np.random.default_rng(0))
    assert not result.ok and "crop" in result.reason
    assert len(result.object_cloud) == 0 and result.plane is None


def test_workspace_elsewhere_finds_nothing() -> None:
    cloud, _ = _scene(seed=0)
    far_cfg = SegmentationConfig(table_top_z=0.5)  # the crop box floats above the table
    result = segment_object(cloud, far_cfg, np.random.default_rng(0))
    assert not result.ok and len(result.object_cloud) == 0


def test_same_seed_same_result() -> None:
    cloud, _ = _scene(seed=2)
    a = segment_object(cloud, CFG, np.random.default_rng(5))
    b = segment_object(cloud, CFG, np.random.default_rng(5))
    np.testing.assert_array_equal(a.object_cloud.pixel_index, b.object_cloud.pixel_index)
    assert a.plane == b.plane


@pytest.mark.parametrize("voxel_m", [0.0, 0.003])
def test_outlier_removal_drops_isolated_points(voxel_m: float) -> None:
    rng = np.random.default_rng(0)
    surface = np.column_stack([_grid((0, 0), (0.1, 0.1), 0.001), rng.normal(0, 1e-3, 10000)])
    flying = np.array([[0.05, 0.05, 0.03], [0.02, 0.08, -0.02], [0.03, 0.03, 0.015]])
    keep = statistical_outlier_mask(np.concatenate([surface, flying]), 16, 2.0, voxel_m)
    assert not keep[-3:].any()
    assert keep[:-3].mean() > 0.97
    assert statistical_outlier_mask(rng.normal(size=(5, 3)), k=8, std_ratio=2.0).all()


def test_mask_helpers() -> None:
    mask = mask_from_indices(np.array([0, 5, 11]), (3, 4))
    assert mask.shape == (3, 4) and mask[0, 0] and mask[1, 1] and mask[2, 3] and mask.sum() == 3
    other = mask_from_indices(np.array([0, 5, 6]), (3, 4))
    assert mask_iou(mask, other) == pytest.approx(2 / 4)
    assert mask_iou(np.zeros((2, 2), bool), np.zeros((2, 2), bool)) == 1.0
    with pytest.raises(ValueError, match="shapes differ"):
        mask_iou(mask, np.zeros((4, 3), bool))


def test_low_surface_enclosed_by_the_object_is_kept() -> None:
    """A cup's inner floor 4 mm above the table, seen from above through the rim, is object."""
    width, height = 120, 100
    K = CameraIntrinsics.from_fovy(width, height, 40.0)
    T_world_cam = np.eye(4)
    T_world_cam[:3, 3] = (0.55, 0.0, 0.6)  # looking straight down (camera -z = world -z)
    v, u = np.mgrid[0:height, 0:width]
    depth = np.full((height, width), 0.6)
    ray_x = (u + 0.5 - K.cx) / K.fx
    ray_y = -(v + 0.5 - K.cy) / K.fy
    r = np.hypot(ray_x * 0.5, ray_y * 0.5)  # radius on a plane 0.1 m above the table
    wall = (r > 0.03) & (r < 0.035)
    floor = r <= 0.03
    depth[wall] = 0.5  # rim top at 0.1 m
    depth[floor] = 0.596  # inner floor 4 mm above the table
    cloud = depth_to_cloud(depth, K, T_world_cam)
    cfg = SegmentationConfig(min_plane_inliers=100, min_points=20)
    result = segment_object(cloud, cfg, np.random.default_rng(0))
    mask = mask_from_indices(result.object_cloud.pixel_index, (height, width))
    assert result.n_hole_points == np.count_nonzero(floor)
    assert mask_iou(mask, wall | floor) == 1.0
