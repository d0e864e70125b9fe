"""Free-space carving (completion.visibility) on a synthetic view and on a real rendered one."""

from __future__ import annotations

import numpy as np
import pytest

from completion.completer import CompletionResult
from completion.visibility import CarvedCompleter, CarveSettings, DepthView, carve, seen_free


def _wall_view(depth: float = 1.0) -> DepthView:
    """A 40 x 60 camera at the world origin looking along world -z at a wall `depth` m away,
    with a 10-pixel band of columns that had no return."""
    depth_m = np.full((40, 60), depth)
    depth_m[:, 50:] = 0.0
    return DepthView(depth_m, fx=50.0, fy=50.0, cx=30.0, cy=20.0, T_world_cam=np.eye(4))


def test_points_in_front_of_the_wall_are_free_behind_are_not() -> None:
    view = _wall_view()
    points = np.array(
        [
            [0.0, 0.0, -0.5],  # in front of the wall: the camera saw through it
            [0.0, 0.0, -0.995],  # on the wall, within tolerance
            [0.0, 0.0, -1.5],  # behind the wall: hidden, may be there
            [0.0, 0.0, 0.5],  # behind the camera
            [0.5, 0.0, -0.5],  # outside the image (u = 30 + 50 = 80 >= 60)
            [0.2, 0.0, -0.5],  # u = 30 + 50 * 0.4 = 50: the first no-return column
            [0.19, 0.0, -0.5],  # u = 49: still a measured column
        ]
    )
    np.testing.assert_array_equal(
        seen_free(points, view, 0.01), [True, False, False, False, False, False, True]
    )


def test_carve_keeps_observed_points_and_applies_the_plane() -> None:
    view = _wall_view()
    predicted = np.array([[0.0, 0.0, -0.5], [0.0, 0.05, -1.5], [0.0, -0.3, -1.5]])
    observed = np.array([[0.0, 0.0, -1.0]])
    result = CompletionResult(np.concatenate([predicted, observed]), predicted, observed)
    carved = carve(result, view, CarveSettings(tolerance_m=0.01, plane_z=None))
    np.testing.assert_array_equal(carved.predicted_world, predicted[1:])
    np.testing.assert_array_equal(carved.merged_world, np.concatenate([predicted[1:], observed]))
    # A support plane at world z = -1.2 also removes the two hidden points (z = -1.5).
    on_plane = carve(result, view, CarveSettings(tolerance_m=0.01, plane_z=-1.2))
    assert len(on_plane.predicted_world) == 0
    completer = CarvedCompleter(lambda pts: result, view, CarveSettings(plane_z=None))
    np.testing.assert_array_equal(completer(observed).predicted_world, predicted[1:])


def test_bad_views_are_refused() -> None:
    with pytest.raises(ValueError, match="T_world_cam"):
        DepthView(np.zeros((4, 4)), 1.0, 1.0, 2.0, 2.0, np.eye(3))
    with pytest.raises(ValueError, match="tolerance"):
        seen_free(np.zeros((1, 3)), _wall_view(), -1.0)


def test_a_real_view_does_not_carve_its_own_cloud(ycb_root) -> None:
    """The partial cloud of a rendered wrist view lies ON its depth image: nothing is carved; the
    same points moved 3 cm toward the camera are all in seen free space."""
    from assets.ycb.build import build_object
    from assets.ycb.catalog import load_catalog
    from benchmark.sim.world import World

    with World(build_object(load_catalog(ycb_root).resolve("mug"))) as world:
        snap = world.snapshot(0, seed=0)
    obs, cloud = snap.observation, snap.perception.object_cloud
    K = obs.intrinsics
    view = DepthView(obs.depth_m, K.fx, K.fy, K.cx, K.cy, obs.T_world_cam)
    points = cloud.points_world
    assert not seen_free(points, view, 0.002).any()
    toward = points + 0.03 * (cloud.camera_pos_world - points) / np.linalg.norm(
        cloud.camera_pos_world - points, axis=1, keepdims=True
    )
    assert seen_free(toward, view, 0.01).mean() > 0.99
