"""benchmark_views: the scripts' loop over objects x poses gives what World.snapshot gives."""

from __future__ import annotations

import numpy as np

from assets.ycb.build import build_object
from assets.ycb.catalog import load_catalog
from benchmark.sim.views import benchmark_views
from benchmark.sim.world import World


def test_views_match_direct_snapshots(ycb_root) -> None:
    views = []
    for view in benchmark_views("jello", (3, 1), seed=7):
        # The view's world is open while the iterator is on its object.
        assert view.world.scene.object_position.shape == (3,)
        views.append(view)
    assert [(v.spec.name, v.pose_index, v.seed) for v in views] == [
        ("gelatin_box", 3, 7),
        ("gelatin_box", 1, 7),
    ]
    with World(build_object(load_catalog().resolve("jello"))) as world:
        for view in views:
            snap = world.snapshot(view.pose_index, view.seed)
            cloud = snap.perception.object_cloud
            assert view.snapshot.pose == snap.pose
            assert view.snapshot.message == snap.message == ""
            assert len(view.points_world) > 500
            assert view.points_world.dtype == view.camera_pos_world.dtype == np.float64
            np.testing.assert_array_equal(view.points_world, cloud.points_world)
            np.testing.assert_array_equal(view.camera_pos_world, cloud.camera_pos_world)
