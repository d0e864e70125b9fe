"""Free-space carving: drop predicted points that the depth camera has seen to be empty.

A completion network predicts where the hidden surface is, but nothing keeps its points out of
space the camera looked through: a predicted point that projects onto a pixel whose measured depth
lies clearly BEHIND the point cannot be there (the ray to that pixel passed through it), and a
point below the support plane cannot be there either. Removing such points is the classical
visibility (space-carving) consistency check; it is not part of the 3DSGrasp paper, and the
benchmark runs it as its own method (`gpd+completion+carve`) next to the paper's.

Pure numpy, no simulator: the same code runs on a real depth image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from completion.completer import Completer, CompletionResult


@dataclass(frozen=True)
class DepthView:
    """One depth image and its pinhole camera.

    depth_m: (H, W) z-depth in metres, 0 (or non-finite) = no return; row 0 = top.
    fx, fy, cx, cy: intrinsics in pixels, pixel (u, v) has its centre at (u + 0.5, v + 0.5).
    T_world_cam: 4x4 pose of the camera frame in the world, camera frame x right, y up, looking
        along -z (MuJoCo / OpenGL convention; for an OpenCV-convention pose, flip its y and z axes).
    """

    depth_m: np.ndarray
    fx: float
    fy: float
    cx: float
    cy: float
    T_world_cam: np.ndarray

    def __post_init__(self) -> None:
        if np.ndim(self.depth_m) != 2:
            raise ValueError(f"depth_m must be an (H, W) image, got shape {np.shape(self.depth_m)}")
        if np.shape(self.T_world_cam) != (4, 4):
            raise ValueError(f"T_world_cam must be 4x4, got {np.shape(self.T_world_cam)}")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"focal lengths must be positive pixels, got {self.fx}, {self.fy}")

    def pixel_depth(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For world points (N, 3): their z-depth in this camera (m) and the measured depth at the
        pixel they project to (m; 0 where outside the image, behind the camera or no return)."""
        T = np.asarray(self.T_world_cam, dtype=np.float64)
        p_cam = (np.asarray(points_world, dtype=np.float64) - T[:3, 3]) @ T[:3, :3]
        z = -p_cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.floor(self.fx * p_cam[:, 0] / z + self.cx)
            v = np.floor(self.cy - self.fy * p_cam[:, 1] / z)
        height, width = np.shape(self.depth_m)
        inside = (z > 0) & (u >= 0) & (u < width) & (v >= 0) & (v < height)
        measured = np.zeros(len(z))
        seen = np.asarray(self.depth_m)[v[inside].astype(np.int64), u[inside].astype(np.int64)]
        measured[inside] = np.nan_to_num(seen.astype(np.float64), nan=0.0, posinf=0.0)
        return z, measured


def seen_free(points_world: np.ndarray, view: DepthView, tolerance_m: float = 0.01) -> np.ndarray:
    """(N,) bool: True where the camera measured a surface more than tolerance_m behind the point
    along its pixel's ray, i.e. the point lies in observed free space. Points outside the image or
    on pixels without a return are never marked (nothing was seen there)."""
    if tolerance_m < 0:
        raise ValueError(f"tolerance_m must be >= 0, got {tolerance_m}")
    z, measured = view.pixel_depth(points_world)
    return (measured > 0) & (z < measured - tolerance_m)


@dataclass(frozen=True)
class CarveSettings:
    """tolerance_m: how far in front of the measured surface a point may lie (sensor noise and the
    network's own spread at the visible surface; the D430 model's error is ~1-3 mm at 0.5 m).
    plane_z: world z of the support plane (m), or None; points below plane_z - tolerance_m go."""

    tolerance_m: float = 0.01
    plane_z: float | None = None


def carve_masks(
    points_world: np.ndarray, view: DepthView, settings: CarveSettings
) -> tuple[np.ndarray, np.ndarray]:
    """(in seen free space, below the support plane): two (N,) bool masks of what carve()
    removes from points_world (N, 3); the second is all False without settings.plane_z."""
    free = seen_free(points_world, view, settings.tolerance_m)
    if settings.plane_z is None:
        return free, np.zeros_like(free)
    return free, points_world[:, 2] < settings.plane_z - settings.tolerance_m


def carve(result: CompletionResult, view: DepthView, settings: CarveSettings) -> CompletionResult:
    """The completion with its predicted points in seen free space (and below the support plane)
    removed; the observed points are kept as they are."""
    predicted = result.predicted_world
    free, below = carve_masks(predicted, view, settings)
    kept = predicted[~(free | below)]
    return CompletionResult(
        merged_world=np.concatenate([kept, result.observed_world]),
        predicted_world=kept,
        observed_world=result.observed_world,
    )


@dataclass(frozen=True)
class CarvedCompleter:
    """A Completer followed by free-space carving against the view it was observed from."""

    inner: Completer
    view: DepthView
    settings: CarveSettings = CarveSettings()

    def __call__(self, points_world: np.ndarray) -> CompletionResult:
        return carve(self.inner(points_world), self.view, self.settings)
