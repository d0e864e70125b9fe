"""World-frame completion API (network and mirror baseline)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from micro_configs import micro_config

from completion.completer import Completer, NetworkCompleter
from completion.mirror import MirrorCompleter, fit_mirror_plane
from completion.model import CompletionNet
from completion.pointops import chamfer_distance_np
from completion.training import TrainConfig, make_state, save_checkpoint

MICRO = micro_config(256)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _completer() -> NetworkCompleter:
    torch.manual_seed(0)
    return NetworkCompleter(CompletionNet(MICRO), min_points=64)


def _object_points(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 3)) * [0.03, 0.02, 0.05] + [0.5, 0.1, 0.06]


def test_network_completer_shapes_merge_and_determinism() -> None:
    c: Completer = _completer()
    pts = _object_points(1000)
    r = c(pts)
    assert r.predicted_world.shape == (MICRO.n_predicted, 3)
    assert r.observed_world.shape == (MICRO.n_input, 3)
    np.testing.assert_array_equal(
        r.merged_world, np.concatenate([r.predicted_world, r.observed_world])
    )
    np.testing.assert_array_equal(c(pts).merged_world, r.merged_world)
    # Observed points are a subset of the input.
    assert np.abs(r.observed_world[:, None] - pts[None]).sum(-1).min(1).max() == 0


def test_network_completer_is_similarity_equivariant() -> None:
    # Normalising by the partial's T_p, S_p makes the world output follow moves and scalings.
    c = _completer()
    pts = _object_points(800, seed=1)
    moved = c(pts * 2.0 + [1.0, -2.0, 0.5]).predicted_world
    np.testing.assert_allclose(moved, c(pts).predicted_world * 2.0 + [1.0, -2.0, 0.5], atol=1e-5)


def test_network_completer_resamples_small_clouds_and_rejects_tiny_ones() -> None:
    c = _completer()
    pts = _object_points(100)
    r1, r2 = c.complete(pts, seed=1), c.complete(pts, seed=1)
    assert r1.observed_world.shape == (MICRO.n_input, 3)
    np.testing.assert_array_equal(r1.merged_world, r2.merged_world)
    np.testing.assert_array_equal(r1.observed_world[:100], pts)
    with pytest.raises(ValueError, match="at least 64 observed points, got 63"):
        c(pts[:63])
    with pytest.raises(ValueError, match="NaN"):
        c(np.full((100, 3), np.nan))


def test_from_checkpoint_reproduces_the_model(tmp_path: Path) -> None:
    state = make_state(MICRO, TrainConfig(), seed=4)
    save_checkpoint(tmp_path / "ckpt.pt", state, TrainConfig(), seed=4)
    pts = _object_points(500)
    loaded = NetworkCompleter.from_checkpoint(tmp_path / "ckpt.pt")
    np.testing.assert_array_equal(
        loaded(pts).merged_world, NetworkCompleter(state.model)(pts).merged_world
    )


def _box_faces(center: np.ndarray, half: np.ndarray, faces: list[tuple[int, int]], n: int, rng):
    """Points on the given faces (axis, sign) of an axis-aligned box, n per face."""
    out = []
    for axis, sign in faces:
        p = rng.uniform(-1, 1, size=(n, 3)) * half
        p[:, axis] = sign * half[axis]
        out.append(p + center)
    return np.concatenate(out)


def test_mirror_completes_a_half_box_seen_off_its_diagonal() -> None:
    # Square-footprint box; the camera, 20 deg off the (-x, -y) diagonal and a little above mid
    # height, sees the -x and -y faces (half the lateral surface); the +x and +y faces are hidden.
    rng = np.random.default_rng(0)
    center, half = np.array([0.5, 0.3, 0.1]), np.array([0.04, 0.04, 0.1])
    visible = _box_faces(center, half, [(0, -1), (1, -1)], 800, rng)
    full = _box_faces(center, half, [(0, -1), (1, -1), (0, 1), (1, 1)], 800, rng)
    yaw = np.radians(225 + 20)
    camera = center + [0.5 * np.cos(yaw), 0.5 * np.sin(yaw), 0.05]
    result = MirrorCompleter(camera_position_world=camera)(visible)
    assert result.merged_world.shape == (2 * len(visible), 3)
    plane = fit_mirror_plane(visible, camera)
    diagonal = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    assert abs(plane.normal_world @ diagonal) > np.cos(np.radians(6))
    assert abs((center - plane.point_world) @ plane.normal_world) < 0.005
    before = chamfer_distance_np(visible, full, "l1")
    after = chamfer_distance_np(result.merged_world, full, "l1")
    assert after < 0.3 * before


def test_mirror_completes_a_cylinder_from_its_visible_half() -> None:
    rng = np.random.default_rng(1)
    t, z = rng.uniform(0, 2 * np.pi, 4000), rng.uniform(0.0, 0.12, 4000)
    full = np.c_[0.5 + 0.03 * np.cos(t), 0.3 + 0.03 * np.sin(t), z]
    visible = full[full[:, 0] < 0.5]  # the half facing a camera on the -x side
    camera = np.array([0.0, 0.3, 0.1])
    plane = fit_mirror_plane(visible, camera)
    assert abs(plane.normal_world[0]) > np.cos(np.radians(6))
    assert abs(plane.point_world[0] - 0.5) < 0.003
    merged = MirrorCompleter(camera_position_world=camera)(visible).merged_world
    assert chamfer_distance_np(merged, full, "l1") < 0.3 * chamfer_distance_np(visible, full, "l1")
