"""GPD cloud preprocessing: drop invalid points, crop, voxelise, camera-facing normals."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from grasping.neighbours import ball_pairs

# Normals sum exact point moments over cells of radius / _CELLS_PER_RADIUS, so the 3 cm ball is
# resolved to within one cell while each point visits ~30 cells instead of ~300 points.
_CELLS_PER_RADIUS = 3


@dataclass(frozen=True)
class Cloud:
    """Preprocessed cloud: points_world (N, 3) and unit normals_world (N, 3) facing the camera.

    seen (N,) bool, or None when unknown (every point counts as seen): which voxels hold a point
    the camera observed; the others were added by a completion, and their normals face away
    from the cloud's centroid instead of towards the camera.
    """

    points_world: np.ndarray
    normals_world: np.ndarray
    seen: np.ndarray | None = None

    def seen_points(self) -> np.ndarray:
        """The points the camera observed (all of them when `seen` is None)."""
        return self.points_world if self.seen is None else self.points_world[self.seen]

    def __len__(self) -> int:
        return len(self.points_world)


def _as_points(points_world: np.ndarray) -> np.ndarray:
    p = np.asarray(points_world, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points_world must have shape (N, 3), got {p.shape}")
    return p


def _inside(p: np.ndarray, workspace: np.ndarray) -> np.ndarray:
    ws = np.asarray(workspace, dtype=float)
    if ws.shape != (2, 3) or np.any(ws[0] > ws[1]):
        raise ValueError(f"workspace must be [[xmin, ymin, zmin], [xmax, ymax, zmax]], got {ws}")
    return np.all((p >= ws[0]) & (p <= ws[1]), axis=1)


def crop_workspace(points_world: np.ndarray, workspace: np.ndarray | None) -> np.ndarray:
    """Keep points inside the world box workspace = [[xmin, ymin, zmin], [xmax, ymax, zmax]] (m)."""
    p = _as_points(points_world)
    return p if workspace is None else p[_inside(p, workspace)]


def _lexicographic_key(cells: np.ndarray) -> np.ndarray:
    """One int64 per row of integer cell coordinates (N, 3), ordered like the rows
    lexicographically: np.unique on it gives np.unique(cells, axis=0)'s cell ids ~3x faster."""
    lo = cells.min(axis=0)
    span = cells.max(axis=0) - lo + 1
    if np.prod(span) >= 2.0**62:
        raise ValueError(
            f"points span {span.astype(np.int64)} cells: crop the cloud (workspace) first"
        )
    c = (cells - lo).astype(np.int64)
    ny, nz = int(span[1]), int(span[2])
    return (c[:, 0] * ny + c[:, 1]) * nz + c[:, 2]


def _cell_moments(points: np.ndarray, cell_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Group points into cubic cells: (cell index per point (N,), moments per cell (M, 10)).

    Moments per cell: count, sum of x, y, z, sum of xx, xy, xz, yy, yz, zz.
    """
    cell = np.unique(_lexicographic_key(np.floor(points / cell_m)), return_inverse=True)[1]
    x, y, z = points.T
    columns = [np.ones(len(points)), x, y, z, x * x, x * y, x * z, y * y, y * z, z * z]
    n_cells = int(cell.max()) + 1
    moments = np.stack([np.bincount(cell, weights=c, minlength=n_cells) for c in columns], axis=1)
    return cell, moments


def voxel_downsample(points_world: np.ndarray, voxel_m: float) -> np.ndarray:
    """Replace the points in each cubic voxel of side voxel_m by their centroid."""
    p = _as_points(points_world)
    if voxel_m <= 0:
        raise ValueError(f"voxel_m must be positive, got {voxel_m}")
    if len(p) == 0:
        return p
    _, moments = _cell_moments(p, voxel_m)
    return moments[:, 1:4] / moments[:, :1]


def _covariances(moments: np.ndarray) -> np.ndarray:
    """(K, 3, 3) covariance matrices from (K, 10) moment sums."""
    n = np.maximum(moments[:, 0], 1.0)
    mean = moments[:, 1:4] / n[:, None]
    xx, xy, xz, yy, yz, zz = (moments[:, 4:10] / n[:, None]).T
    second = np.stack([xx, xy, xz, xy, yy, yz, xz, yz, zz], axis=1).reshape(-1, 3, 3)
    return second - mean[:, :, None] * mean[:, None, :]


def estimate_normals(
    points_world: np.ndarray, camera_pos_world: np.ndarray, radius_m: float = 0.03
) -> np.ndarray:
    """Unit normals (N, 3) by PCA of the points within radius_m, flipped to face the camera."""
    p = _as_points(points_world)
    if len(p) == 0:
        return np.zeros((0, 3))
    origin = p.mean(axis=0)  # centre the moments for numerical stability
    local = p - origin
    cell_of_point, moments = _cell_moments(local, radius_m / _CELLS_PER_RADIUS)
    centroids = moments[:, 1:4] / moments[:, :1]
    query, cell = ball_pairs(cKDTree(centroids), local, radius_m)
    membership = sparse.csr_matrix(
        (np.ones(len(query)), (query, cell)), shape=(len(p), len(centroids))
    )
    summed = membership @ moments
    # A point always belongs to its own cell, even when that cell's centroid lies outside the ball.
    own = np.linalg.norm(centroids[cell_of_point] - local, axis=1) > radius_m
    summed[own] += moments[cell_of_point[own]]
    _, vecs = np.linalg.eigh(_covariances(summed))
    normals = vecs[:, :, 0]
    to_camera = np.asarray(camera_pos_world, dtype=float).reshape(3) - p
    flip = np.einsum("ij,ij->i", normals, to_camera) < 0
    normals[flip] *= -1
    return normals


def _seen_voxels(
    points_world: np.ndarray, seen: np.ndarray, workspace: np.ndarray | None, voxel_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Drop NaN/inf rows (depth holes), crop_workspace and voxel_downsample in one pass, carrying
    the per-point `seen` flags: a voxel is seen when any of its points is. Returns (voxel
    centroids (M, 3), seen (M,))."""
    p = _as_points(points_world)
    flags = np.asarray(seen, dtype=bool).reshape(-1)
    if flags.shape != (len(p),):
        raise ValueError(f"seen must have one flag per point ({len(p)}), got {flags.shape}")
    keep = np.all(np.isfinite(p), axis=1)
    if workspace is not None:
        keep &= _inside(p, workspace)
    p, flags = p[keep], flags[keep]
    if len(p) == 0:
        return p, flags
    cell, moments = _cell_moments(p, voxel_m)
    seen_voxel = np.bincount(cell, weights=flags, minlength=len(moments)) > 0
    return moments[:, 1:4] / moments[:, :1], seen_voxel


def preprocess(
    points_world: np.ndarray,
    camera_pos_world: np.ndarray,
    workspace: np.ndarray | None = None,
    voxel_m: float = 0.003,
    normal_radius_m: float = 0.03,
    seen: np.ndarray | None = None,
) -> Cloud:
    """GPD preprocessing: drop NaN/inf, crop to the workspace, voxelise, camera-facing normals.

    seen: (N,) bool per input point, True where the camera observed it (None: all observed, as
    GPD assumes). Unseen points (added by a completion) get normals facing away from the cloud's
    centroid: the camera never saw their side, so facing it would point them into the object.
    """
    cam = np.asarray(camera_pos_world, dtype=float).reshape(-1)
    if cam.shape != (3,) or not np.all(np.isfinite(cam)):
        raise ValueError(f"camera_pos_world must be 3 finite numbers, got {camera_pos_world!r}")
    flags = np.ones(len(_as_points(points_world)), dtype=bool) if seen is None else seen
    p, seen_voxel = _seen_voxels(points_world, flags, workspace, voxel_m)
    normals = estimate_normals(p, cam, normal_radius_m)
    if seen is None:
        return Cloud(points_world=p, normals_world=normals)
    if len(p):
        outward = p - p.mean(axis=0)
        flip = ~seen_voxel & (np.einsum("ij,ij->i", normals, outward) < 0)
        normals[flip] *= -1
    return Cloud(points_world=p, normals_world=normals, seen=seen_voxel)
