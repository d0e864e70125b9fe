"""Geometric completion baseline: mirror the partial cloud about a vertical symmetry plane.

Assumptions (as in Bohg et al. 2011, "Mind the gap"): the world z axis is up, the object stands on a
horizontal table, so its symmetry plane is vertical (normal horizontal); the hidden half lies behind
the visible surface as seen from the camera.

Plane search. Candidate normals n(yaw) are horizontal, yaw spread over +-90 deg around the
horizontal direction from the camera to the partial's centroid (the full circle when the camera
looks straight down). For each normal the plane goes through the centroid shifted along n to the
far extent of the visible points (the `far_quantile` of their offsets along n): a plane through the
centroid itself would mirror the visible shell onto itself, because the centroid of what a camera
sees lies in front of the object's centre; the far extent is where the visible shell ends (the
silhouette rim), which is where the symmetry plane of a cylinder, a sphere or a box seen across a
diagonal lies.

Score, in two stages. (1) Visibility consistency: a mirrored point is a violation if the camera
would have seen it, i.e. its viewing ray passes outside the observed silhouette (angular distance
to the nearest observed ray > `angle_factor` x the cloud's median ray spacing) or it lies in front
of the observed surface along its ray by more than `depth_margin_m`. (2) Many planes hide their
mirror image behind the visible surface, so among the planes within `violation_slack` of the fewest
violations the most compact completion wins: the smallest area of the convex hull of the merged
cloud's footprint on the table (xy). Remaining ties go to the yaw closest to the viewing direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

from completion.completer import CompletionResult, validate_points
from completion.pointops import farthest_point_sample_np


@dataclass(frozen=True)
class MirrorPlane:
    """Plane {x : (x - point_world) . normal_world = 0} and its two scores (see the module)."""

    point_world: np.ndarray
    normal_world: np.ndarray
    violation_fraction: float
    footprint_area_m2: float


def reflect(points: np.ndarray, plane_point: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Mirror images of points (N, 3) about the plane through plane_point with unit `normal`."""
    return points - 2.0 * ((points - plane_point) @ normal)[:, None] * normal


def _candidate_normals(view_xy: np.ndarray, n_yaw: int) -> np.ndarray:
    """(n_yaw, 3) horizontal unit normals ordered by |yaw offset| from the viewing direction."""
    if np.linalg.norm(view_xy) < 1e-9:
        yaws = np.linspace(0.0, 2 * np.pi, n_yaw, endpoint=False)
    else:
        offsets = np.linspace(-np.pi / 2, np.pi / 2, n_yaw + 2)[1:-1]
        yaws = (
            np.arctan2(view_xy[1], view_xy[0]) + offsets[np.argsort(np.abs(offsets), kind="stable")]
        )
    return np.stack([np.cos(yaws), np.sin(yaws), np.zeros_like(yaws)], axis=1)


def fit_mirror_plane(
    points_world: np.ndarray,
    camera_position_world: np.ndarray,
    n_yaw: int = 36,
    far_quantile: float = 0.98,
    angle_factor: float = 3.0,
    depth_margin_m: float = 0.005,
    violation_slack: float = 0.02,
) -> MirrorPlane:
    """Best vertical mirror plane for points (N, 3) seen from camera_position_world (3,); see
    module."""
    pts = validate_points(points_world, 16)
    cam = np.asarray(camera_position_world, dtype=np.float64).reshape(3)
    rays = pts - cam
    ranges = np.linalg.norm(rays, axis=1)
    if ranges.min() <= 0:
        raise ValueError("the camera position coincides with an observed point")
    dirs = rays / ranges[:, None]
    tree = cKDTree(dirs)
    spacing = float(np.median(tree.query(dirs, k=2)[0][:, 1]))
    tolerance = angle_factor * max(spacing, 1e-9)

    centroid = pts.mean(axis=0)
    candidates = []
    for normal in _candidate_normals((centroid - cam)[:2], n_yaw):
        offset = np.quantile((pts - centroid) @ normal, far_quantile)
        plane_point = centroid + offset * normal
        mirrored = reflect(pts, plane_point, normal)
        m_rays = mirrored - cam
        m_ranges = np.linalg.norm(m_rays, axis=1)
        gap, nearest = tree.query(m_rays / np.maximum(m_ranges, 1e-12)[:, None])
        violation = (gap > tolerance) | (m_ranges < ranges[nearest] - depth_margin_m)
        area = _footprint_area(np.concatenate([pts, mirrored]))
        candidates.append(MirrorPlane(plane_point, normal, float(violation.mean()), area))
    best_violation = min(c.violation_fraction for c in candidates)
    admissible = [c for c in candidates if c.violation_fraction <= best_violation + violation_slack]
    # min() keeps the first minimum: candidates are ordered by |yaw offset| from the view direction.
    return min(admissible, key=lambda c: c.footprint_area_m2)


def _footprint_area(points: np.ndarray) -> float:
    """Area of the convex hull of the points' xy projection (0 for degenerate footprints)."""
    try:
        return float(ConvexHull(points[:, :2]).volume)
    except QhullError:
        return 0.0


@dataclass(frozen=True)
class MirrorCompleter:
    """`Completer` that adds the mirror image of the (FPS-subsampled) partial cloud.

    camera_position_world: the camera centre (3,) in the world frame (z up) the partial was seen
    from.
    """

    camera_position_world: np.ndarray
    n_points: int = 2048
    n_yaw: int = 36
    far_quantile: float = 0.98
    angle_factor: float = 3.0
    depth_margin_m: float = 0.005
    violation_slack: float = 0.02

    def fit(self, points_world: np.ndarray) -> tuple[np.ndarray, MirrorPlane]:
        """(observed points used (O, 3), the chosen plane)."""
        pts = validate_points(points_world, 16)
        if len(pts) > self.n_points:
            pts = pts[farthest_point_sample_np(pts, self.n_points)]
        plane = fit_mirror_plane(
            pts,
            self.camera_position_world,
            self.n_yaw,
            self.far_quantile,
            self.angle_factor,
            self.depth_margin_m,
            self.violation_slack,
        )
        return pts, plane

    def __call__(self, points_world: np.ndarray) -> CompletionResult:
        observed, plane = self.fit(points_world)
        predicted = reflect(observed, plane.point_world, plane.normal_world)
        return CompletionResult(
            merged_world=np.concatenate([predicted, observed]),
            predicted_world=predicted,
            observed_world=observed,
        )
