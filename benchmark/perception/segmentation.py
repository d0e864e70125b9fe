"""Object segmentation from one wrist depth cloud, as a real robot does it: no ground truth used.

Pipeline (3DSGrasp's released real-robot script: RANSAC table plane at 5 mm + statistical outlier
removal; the crop and clustering are what makes it robust to clutter in view):

1. crop to a workspace box above the table (world frame),
2. RANSAC plane on a seeded random subsample, hypotheses restricted to near-horizontal planes and
   scored all at once; least-squares refit on its inliers; every cropped point classified,
3. keep points more than ``plane_threshold_m`` above the plane,
4. Euclidean clustering: occupied voxels (``voxel_m``) labelled as 26-connected components, labels
   mapped back to the points through their voxel,
5. the object is the cluster with the most points (ties: centroid nearest the workspace centre),
6. statistical outlier removal on that cluster only (mean kNN distance > mean + std_ratio * std),
   on its voxel centroids for speed,
7. points between ``hole_min_height_m`` and the plane threshold that fall in a hole of the object's
   image silhouette join it (the floor inside a mug is only a few mm above the table).

Pure numpy/scipy (no mujoco import). Products go through ``np.einsum`` rather than BLAS: on a
busy 2-core machine with OMP_NUM_THREADS=2, OpenBLAS's spinning worker threads made even the
non-BLAS work around them up to 2x slower.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from benchmark.perception.sensor import PointCloud


@dataclass(frozen=True)
class SegmentationConfig:
    """Settings in meters, world frame (z up).

    The crop is ``workspace_center_xy +- workspace_half_extent_xy`` in x/y and
    ``[table_top_z - crop_below_table_m, table_top_z + crop_above_table_m]`` in z; the small margin
    below the table keeps the table's own noisy points for the plane fit. The default workspace is
    a 0.7 m square centred 0.55 m in front of the robot base: set it to the scene's table.

    Outlier removal runs on the centroids of ``outlier_voxel_m`` voxels of the object cluster (0 =
    on every point), with k = 8 and 3 std: it is there for isolated points (flying pixels), and the
    mean kNN distance is heavy-tailed on real surfaces (boundaries, grazing views). In
    scripts/timing/perception_numpy.py's scene, 2 std on every point dropped 6% of the true object
    points (and cost 20-30 ms for 12k points); 3 std on 3 mm voxel centroids drops 0.5% in ~4 ms.
    """

    table_top_z: float = 0.0
    workspace_center_xy: tuple[float, float] = (0.55, 0.0)
    workspace_half_extent_xy: tuple[float, float] = (0.35, 0.35)
    crop_below_table_m: float = 0.03
    crop_above_table_m: float = 0.40
    ransac_iterations: int = 200
    ransac_sample_size: int = 2000
    plane_threshold_m: float = 0.005
    max_plane_tilt_deg: float = 20.0
    min_plane_inliers: int = 500
    voxel_m: float = 0.006
    outlier_k: int = 8
    outlier_std_ratio: float = 3.0
    outlier_voxel_m: float = 0.003
    min_points: int = 50
    hole_min_height_m: float = 0.0025

    def __post_init__(self) -> None:
        if self.plane_threshold_m <= 0 or self.voxel_m <= 0:
            raise ValueError("plane_threshold_m and voxel_m must be positive meters")
        if self.ransac_iterations < 1 or self.ransac_sample_size < 3:
            raise ValueError("need ransac_iterations >= 1 and ransac_sample_size >= 3")
        if min(self.workspace_half_extent_xy) <= 0:
            raise ValueError("workspace_half_extent_xy must be positive meters")
        if self.outlier_k < 1 or self.outlier_voxel_m < 0:
            raise ValueError("need outlier_k >= 1 and outlier_voxel_m >= 0 (0 = every point)")


@dataclass(frozen=True)
class SegmentationResult:
    """The object's points (pixel indices kept) and what each step kept, for diagnostics.

    ``plane`` is ``(a, b, c, d)`` with unit normal ``(a, b, c)`` pointing up (c > 0) and
    ``a x + b y + c z + d = 0`` on the table, or None if no plane was found. ``reason`` is "" on
    success and says which step left nothing otherwise.
    """

    object_cloud: PointCloud
    plane: tuple[float, float, float, float] | None
    n_input: int
    n_cropped: int
    n_plane_inliers: int
    n_above_plane: int
    n_clusters: int
    n_chosen_cluster: int
    n_outliers_removed: int
    n_hole_points: int = 0
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.reason == ""


def _crop_mask(points: np.ndarray, cfg: SegmentationConfig) -> np.ndarray:
    cx, cy = cfg.workspace_center_xy
    hx, hy = cfg.workspace_half_extent_xy
    z0 = cfg.table_top_z
    return (
        (np.abs(points[:, 0] - cx) <= hx)
        & (np.abs(points[:, 1] - cy) <= hy)
        & (points[:, 2] >= z0 - cfg.crop_below_table_m)
        & (points[:, 2] <= z0 + cfg.crop_above_table_m)
    )


def _fit_plane_lstsq(points: np.ndarray) -> np.ndarray:
    """Least-squares plane (a, b, c, d) through ``points``, unit normal with c >= 0."""
    centroid = points.mean(axis=0)
    centred = points - centroid
    _, eigvecs = np.linalg.eigh(np.einsum("ni,nj->ij", centred, centred))
    normal = eigvecs[:, 0] if eigvecs[2, 0] >= 0 else -eigvecs[:, 0]
    return np.append(normal, -np.dot(normal, centroid))


def fit_table_plane(
    points: np.ndarray, cfg: SegmentationConfig, rng: np.random.Generator
) -> np.ndarray | None:
    """RANSAC for the dominant near-horizontal plane of (N, 3) world points.

    Hypotheses come from a seeded subsample of ``ransac_sample_size`` points and are scored
    together on it (one einsum); the winner is refit by least squares on its inliers there.
    Returns (a, b, c, d) with the unit normal pointing up, or None if there are fewer than 3
    points or no near-horizontal hypothesis.
    """
    if len(points) < 3:
        return None
    sample = points[rng.choice(len(points), min(cfg.ransac_sample_size, len(points)), False)]
    triples = sample[rng.integers(0, len(sample), size=(cfg.ransac_iterations, 3))]
    normals = np.cross(triples[:, 1] - triples[:, 0], triples[:, 2] - triples[:, 0])
    norms = np.linalg.norm(normals, axis=1)
    normals = normals / np.where(norms > 0, norms, np.inf)[:, None]
    # Near-horizontal only: the camera pose is known, so the table's normal is known to ~tilt.
    usable = np.abs(normals[:, 2]) >= np.cos(np.radians(cfg.max_plane_tilt_deg))
    if not usable.any():
        return None
    normals = normals[usable]
    offsets = -np.einsum("ij,ij->i", normals, triples[usable, 0])
    inliers = np.abs(np.einsum("nj,kj->nk", sample, normals) + offsets) <= cfg.plane_threshold_m
    best = int(np.argmax(inliers.sum(axis=0)))
    return _fit_plane_lstsq(sample[inliers[:, best]])


def _label_voxels(points: np.ndarray, voxel_m: float) -> tuple[np.ndarray, int]:
    """Connected-component label (1..n) per point over 26-connected occupied voxels."""
    ijk = np.floor((points - points.min(axis=0)) / voxel_m).astype(np.int64)
    dims = ijk.max(axis=0) + 1
    flat = np.ravel_multi_index(ijk.T, dims)
    occupied = np.zeros(int(np.prod(dims)), dtype=bool)
    occupied[flat] = True
    labels, n = ndimage.label(occupied.reshape(dims), structure=np.ones((3, 3, 3), dtype=bool))
    return labels.reshape(-1)[flat], int(n)


def _choose_cluster(
    points: np.ndarray, labels: np.ndarray, n_labels: int, cfg: SegmentationConfig
) -> int:
    """Label of the cluster with the most points; ties: the one nearest the workspace centre."""
    counts = np.bincount(labels, minlength=n_labels + 1)[1:]
    sums = np.stack(
        [np.bincount(labels, weights=points[:, i], minlength=n_labels + 1)[1:] for i in (0, 1)], 1
    )
    centroids = sums / np.maximum(counts, 1)[:, None]
    dist = np.linalg.norm(centroids - np.asarray(cfg.workspace_center_xy), axis=1)
    return int(np.lexsort((dist, -counts))[0]) + 1


def statistical_outlier_mask(
    points: np.ndarray, k: int, std_ratio: float, voxel_m: float = 0.0
) -> np.ndarray:
    """True for inliers: mean distance to the k nearest neighbours <= mean + std_ratio * std.

    With ``voxel_m > 0`` the test runs on the centroids of the occupied voxels (an isolated point
    is its own voxel) and each point inherits its voxel's verdict: the kd-tree then holds a few
    thousand centroids instead of every pixel of the object.
    """
    if voxel_m > 0.0:
        ijk = np.floor((points - points.min(axis=0)) / voxel_m).astype(np.int64)
        keys = np.ravel_multi_index(ijk.T, ijk.max(axis=0) + 1)
        _, voxel_of_point, n_in_voxel = np.unique(keys, return_inverse=True, return_counts=True)
        centroids = (
            np.stack([np.bincount(voxel_of_point, weights=points[:, i]) for i in range(3)], axis=1)
            / n_in_voxel[:, None]
        )
        return statistical_outlier_mask(centroids, k, std_ratio)[voxel_of_point]
    if len(points) <= k:
        return np.ones(len(points), dtype=bool)
    dist, _ = cKDTree(points).query(points, k=k + 1)
    mean_knn = dist[:, 1:].mean(axis=1)
    return mean_knn <= mean_knn.mean() + std_ratio * mean_knn.std()


def segment_object(
    cloud: PointCloud, cfg: SegmentationConfig, rng: np.random.Generator
) -> SegmentationResult:
    """Segment the object standing on the table from a world-frame cloud (see module docstring).

    Never raises on an empty or object-less scene: it returns an empty ``object_cloud`` and says
    why in ``reason``. Deterministic for a given ``rng`` state.
    """
    counts = dict(
        n_input=len(cloud),
        n_cropped=0,
        n_plane_inliers=0,
        n_above_plane=0,
        n_clusters=0,
        n_chosen_cluster=0,
        n_outliers_removed=0,
    )
    plane: tuple[float, float, float, float] | None = None

    def empty(reason: str) -> SegmentationResult:
        return SegmentationResult(
            cloud.subset(np.zeros(0, np.int64)), plane, **counts, reason=reason
        )

    crop_idx = np.flatnonzero(_crop_mask(cloud.points_world, cfg))
    counts["n_cropped"] = len(crop_idx)
    if len(crop_idx) < cfg.min_plane_inliers:
        return empty(f"only {len(crop_idx)} points in the workspace crop box")
    cropped = cloud.points_world[crop_idx]

    coeffs = fit_table_plane(cropped, cfg, rng)
    if coeffs is None:
        return empty("no near-horizontal plane hypothesis in the workspace")
    height = np.einsum("nj,j->n", cropped, coeffs[:3]) + coeffs[3]
    counts["n_plane_inliers"] = int(np.count_nonzero(np.abs(height) <= cfg.plane_threshold_m))
    if counts["n_plane_inliers"] < cfg.min_plane_inliers:
        return empty(f"table plane has only {counts['n_plane_inliers']} inliers")
    plane = (float(coeffs[0]), float(coeffs[1]), float(coeffs[2]), float(coeffs[3]))

    above = height > cfg.plane_threshold_m
    counts["n_above_plane"] = int(np.count_nonzero(above))
    if counts["n_above_plane"] < cfg.min_points:
        return empty(
            f"only {counts['n_above_plane']} points above the table plane in the workspace"
        )
    above_idx = crop_idx[above]
    above_pts = cropped[above]

    labels, n_labels = _label_voxels(above_pts, cfg.voxel_m)
    counts["n_clusters"] = n_labels
    chosen = labels == _choose_cluster(above_pts, labels, n_labels, cfg)
    counts["n_chosen_cluster"] = int(np.count_nonzero(chosen))
    if counts["n_chosen_cluster"] < cfg.min_points:
        return empty(f"largest cluster above the table has {counts['n_chosen_cluster']} points")

    keep = statistical_outlier_mask(
        above_pts[chosen], cfg.outlier_k, cfg.outlier_std_ratio, cfg.outlier_voxel_m
    )
    counts["n_outliers_removed"] = int(np.count_nonzero(~keep))
    object_idx = above_idx[chosen][keep]
    if len(object_idx) < cfg.min_points:
        return empty(f"only {len(object_idx)} object points left after outlier removal")
    low = (height > cfg.hole_min_height_m) & ~above
    hole_idx = _silhouette_hole_points(cloud, object_idx, crop_idx[low])
    counts["n_hole_points"] = len(hole_idx)
    object_idx = np.sort(np.concatenate([object_idx, hole_idx]))
    return SegmentationResult(cloud.subset(object_idx), plane, **counts, reason="")


def _silhouette_hole_points(
    cloud: PointCloud, object_idx: np.ndarray, candidate_idx: np.ndarray
) -> np.ndarray:
    """Candidates whose pixel lies in a hole of the object's image silhouette.

    A surface within `plane_threshold_m` of the table but enclosed by the object in the image,
    such as the floor inside a mug, belongs to the object; the candidates are already limited to
    points clearly above the table (`hole_min_height_m`, ~2.5x the sensor noise at 0.5 m), so the
    table seen through a handle stays out.
    """
    if cloud.pixel_index is None or cloud.image_shape is None or len(candidate_idx) == 0:
        return np.zeros(0, np.int64)
    width = cloud.image_shape[1]
    rows, cols = np.divmod(cloud.pixel_index[object_idx], width)
    r0, c0 = rows.min(), cols.min()
    silhouette = np.zeros((rows.max() - r0 + 1, cols.max() - c0 + 1), dtype=bool)
    silhouette[rows - r0, cols - c0] = True
    holes = ndimage.binary_fill_holes(silhouette) & ~silhouette
    cand_rows, cand_cols = np.divmod(cloud.pixel_index[candidate_idx], width)
    cand_rows, cand_cols = cand_rows - r0, cand_cols - c0
    inside = (
        (cand_rows >= 0)
        & (cand_rows < holes.shape[0])
        & (cand_cols >= 0)
        & (cand_cols < holes.shape[1])
    )
    in_hole = np.zeros(len(candidate_idx), dtype=bool)
    in_hole[inside] = holes[cand_rows[inside], cand_cols[inside]]
    return candidate_idx[in_hole]


def mask_from_indices(pixel_index: np.ndarray, image_shape: tuple[int, int]) -> np.ndarray:
    """Boolean (H, W) mask that is True at the row-major flat ``pixel_index`` entries."""
    mask = np.zeros(image_shape[0] * image_shape[1], dtype=bool)
    mask[np.asarray(pixel_index, dtype=np.int64)] = True
    return mask.reshape(image_shape)


def mask_iou(pred_mask: np.ndarray, gt_mask: np.ndarray) -> float:
    """Intersection over union of two boolean masks of the same shape; 1.0 when both are empty."""
    if pred_mask.shape != gt_mask.shape:
        raise ValueError(f"mask shapes differ: {pred_mask.shape} vs {gt_mask.shape}")
    union = np.count_nonzero(pred_mask | gt_mask)
    if union == 0:
        return 1.0
    return np.count_nonzero(pred_mask & gt_mask) / union
