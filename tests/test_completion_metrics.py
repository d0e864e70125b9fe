"""Completion accuracy in metres (completion/metrics.py) on shapes with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from completion.metrics import ACCURACY_FIELDS, surface_accuracy


def _sphere(n: int, radius: float, seed: int) -> np.ndarray:
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return radius * v / np.linalg.norm(v, axis=1, keepdims=True)


def test_points_on_the_surface_score_the_sampling_floor_and_cover_everything() -> None:
    surface = _sphere(40_000, 0.05, 0)
    observed = surface[surface[:, 2] > 0.0]  # the camera saw the upper half
    predicted = _sphere(8_000, 0.05, 1)
    acc = surface_accuracy(predicted, observed, surface)
    assert acc.p90_mm < 0.9  # floor of 40k samples on a 5 cm sphere (0.9 mm spacing)
    assert acc.coverage == 1.0
    # Hidden = farther than 1 cm from every observed point: the lower half minus a 1 cm rim.
    assert 0.3 < acc.hidden_fraction < 0.5


def test_a_shell_too_large_by_4_mm_reads_4_mm_and_misses_nothing_within_5() -> None:
    surface = _sphere(40_000, 0.05, 0)
    acc = surface_accuracy(_sphere(8_000, 0.054, 1), surface[surface[:, 2] > 0], surface)
    assert acc.p50_mm == pytest.approx(4.0, abs=0.3) and acc.p90_mm == pytest.approx(4.0, abs=0.4)
    assert acc.coverage > 0.99
    far = surface_accuracy(_sphere(8_000, 0.056, 1), surface[surface[:, 2] > 0], surface)
    assert far.coverage == 0.0


def test_coverage_counts_only_the_hidden_part() -> None:
    surface = _sphere(40_000, 0.05, 0)
    observed = surface[surface[:, 2] > 0.0]
    # Predicting only what the camera saw covers none of the hidden surface.
    acc = surface_accuracy(observed[:5000], observed, surface)
    assert acc.coverage == 0.0 and acc.p90_mm < 0.9
    lower = _sphere(8_000, 0.05, 1)
    half = surface_accuracy(lower[(lower[:, 2] < 0) & (lower[:, 0] < 0)], observed, surface)
    assert half.coverage == pytest.approx(0.5, abs=0.05)


def test_nothing_predicted() -> None:
    surface = _sphere(1000, 0.05, 0)
    acc = surface_accuracy(np.zeros((0, 3)), surface[surface[:, 2] > 0], surface)
    assert np.isnan(acc.p50_mm) and acc.coverage == 0.0
    assert list(acc.columns()) == list(ACCURACY_FIELDS)
    with pytest.raises(ValueError, match="shape"):
        surface_accuracy(np.zeros((3,)), surface, surface)
