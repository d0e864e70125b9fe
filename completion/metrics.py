"""Completion accuracy in metres, on the true surface: what a grasp detector needs.

For one completion (the predicted points PM, the observed points, and a dense sample of the true
surface, all in one frame):
- p50 / p90 (mm): distance from each predicted point to the nearest true-surface sample. The tail
  (p90) is what GPD's collision and closing checks suffer from: one stray point in a finger's box
  rejects a hand, or a grasp closes on phantom surface.
- coverage: the fraction of the HIDDEN true surface (samples farther than `hidden_radius_m` from
  every observed point: what the completion must add) that has a predicted point within
  `coverage_radius_m` (5 mm).

The distances are to a point sample of the surface, so they carry its sampling floor (for n
uniform samples on an area A, about 0.5 * sqrt(A / n): ~0.7 mm for 20,000 samples on a mustard
bottle). numpy/scipy only, so it runs on real sensor data too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

COVERAGE_RADIUS_M = 0.005
HIDDEN_RADIUS_M = 0.01
ACCURACY_FIELDS = ("completion_p50_mm", "completion_p90_mm", "completion_coverage_5mm")


@dataclass(frozen=True)
class SurfaceAccuracy:
    """p50_mm, p90_mm: predicted -> true surface; coverage: of the hidden true surface (NaN when
    nothing is hidden or nothing predicted); hidden_fraction: of the true surface samples."""

    p50_mm: float
    p90_mm: float
    coverage: float
    hidden_fraction: float

    def columns(self) -> dict[str, float]:
        """The trial-record columns (ACCURACY_FIELDS)."""
        return dict(zip(ACCURACY_FIELDS, (self.p50_mm, self.p90_mm, self.coverage), strict=True))


def _points(name: str, a: np.ndarray) -> np.ndarray:
    p = np.asarray(a, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {p.shape}")
    return p


def surface_accuracy(
    predicted: np.ndarray,
    observed: np.ndarray,
    surface: np.ndarray,
    coverage_radius_m: float = COVERAGE_RADIUS_M,
    hidden_radius_m: float = HIDDEN_RADIUS_M,
) -> SurfaceAccuracy:
    """Accuracy of `predicted` (P, 3) against the true `surface` sample (S, 3), with `observed`
    (O, 3) deciding which part of the surface was hidden; any frame, metres."""
    predicted, observed = _points("predicted", predicted), _points("observed", observed)
    surface = _points("surface", surface)
    if len(surface) == 0:
        raise ValueError("the true surface sample is empty")
    if len(observed):
        to_observed, _ = cKDTree(observed).query(surface, distance_upper_bound=hidden_radius_m)
        hidden = surface[~np.isfinite(to_observed)]
    else:
        hidden = surface
    hidden_fraction = len(hidden) / len(surface)
    if len(predicted) == 0:  # nothing predicted: no distances, nothing of the hidden covered
        coverage = 0.0 if len(hidden) else float("nan")
        return SurfaceAccuracy(float("nan"), float("nan"), coverage, hidden_fraction)
    error, _ = cKDTree(surface).query(predicted)
    p50, p90 = 1000.0 * np.percentile(error, [50, 90])
    coverage = float("nan")
    if len(hidden):
        to_predicted, _ = cKDTree(predicted).query(hidden, distance_upper_bound=coverage_radius_m)
        coverage = float(np.isfinite(to_predicted).mean())
    return SurfaceAccuracy(float(p50), float(p90), coverage, hidden_fraction)
