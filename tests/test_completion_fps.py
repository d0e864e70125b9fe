"""completion/farthest_point.py selects exactly the indices of the torch FPS loop (the training
shards were made with it), on clouds with ties and duplicates, in float32 and float64."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from completion import farthest_point
from completion.pointops import farthest_point_loop, farthest_point_sample

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _loop(points: np.ndarray, n_samples: int, first: int) -> np.ndarray:
    """The reference: the torch loop that made the data, on one cloud."""
    t = torch.as_tensor(points)[None]
    return farthest_point_loop(t, n_samples, torch.tensor([first]))[0].numpy()


def _box_surface(n: int, rng: np.random.Generator) -> np.ndarray:
    """Points on three faces of a 6 x 4 x 10 cm box at (0.5, 0, 0.1) m, like a depth view."""
    u = rng.uniform(-1, 1, size=(n, 3)) * [0.03, 0.02, 0.05]
    face = rng.integers(0, 3, size=n)
    u[np.arange(n), face] = np.array([0.03, 0.02, 0.05])[face]
    return u + [0.5, 0.0, 0.1] + rng.normal(scale=3e-4, size=(n, 3))


def _clouds() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    distinct = rng.normal(size=(700, 3))
    grid = np.stack(np.meshgrid(*(np.arange(s) for s in (16, 16, 8)), indexing="ij"), -1)
    return {
        "box_f64": _box_surface(6000, rng),
        "gauss_f32": (rng.normal(size=(3000, 3)) / 3).astype(np.float32),
        # 700 distinct points, each three times: after 700 picks every value is 0.
        "duplicates": distinct[rng.permutation(np.repeat(np.arange(700), 3))],
        # Integer grid: exact distance ties at every step.
        "grid_f32": grid.reshape(-1, 3).astype(np.float32),
        # Far from the origin, sub-mm apart: the skip test's margins at their smallest.
        "far_tiny": 1000.0 + rng.uniform(size=(2500, 3)) * 1e-4,
    }


@pytest.mark.parametrize("name", list(_clouds()))
def test_plain_and_tiled_match_the_torch_loop(name: str) -> None:
    points = _clouds()[name]
    n_samples = 1000 if name == "duplicates" else 900
    for first in (0, len(points) // 3):
        ref = _loop(points, n_samples, first)
        np.testing.assert_array_equal(farthest_point.plain_indices(points, n_samples, first), ref)
        np.testing.assert_array_equal(farthest_point.tiled_indices(points, n_samples, first), ref)
    if name == "duplicates":
        assert len(set(ref[:700].tolist())) == 700 and set(ref[700:].tolist()) == {0}


def test_dispatch_and_batched_torch_entry_point_match_the_loop() -> None:
    rng = np.random.default_rng(1)
    points = _box_surface(4500, rng)
    assert 1100 * len(points) > farthest_point.PLAIN_MAX_WORK  # the tiled path
    np.testing.assert_array_equal(
        farthest_point.farthest_point_indices(points, 1100, 7), _loop(points, 1100, 7)
    )
    batch = torch.as_tensor(rng.normal(size=(2, 2048, 3)), dtype=torch.float32)
    centroid = batch.mean(dim=1, keepdim=True)
    first = ((batch - centroid) ** 2).sum(-1).argmax(dim=1)
    torch.testing.assert_close(
        farthest_point_sample(batch, 512), farthest_point_loop(batch, 512, first), rtol=0, atol=0
    )


def test_bad_input_is_rejected() -> None:
    points = np.zeros((10, 3))
    with pytest.raises(ValueError, match="cannot sample"):
        farthest_point.farthest_point_indices(points, 11, 0)
    with pytest.raises(ValueError, match="start index"):
        farthest_point.farthest_point_indices(points, 5, 10)
    with pytest.raises(ValueError, match="float32/float64"):
        farthest_point.farthest_point_indices(points.astype(np.int64), 5, 0)
    with pytest.raises(ValueError, match="more than"):
        farthest_point.tiled_indices(points, 5, 0)
