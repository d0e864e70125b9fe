"""The two true surfaces of an object (benchmark/sim/ground_truth.py) on a real YCB object."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from assets.ycb.build import load_visual_mesh
from assets.ycb.mesh import sample_surface
from benchmark.sim.ground_truth import object_surface_points
from benchmark.sim.objects import resolve_and_build
from benchmark.sim.world import World


@pytest.fixture(scope="module")
def settled_clamp():
    # The clamp: 15 hulls that depart from its mesh by up to ~1 cm (assets/ycb/BUILD_REPORT.md).
    _, built = resolve_and_build("clamp")
    with World(built) as world:
        world.snapshot(0, 0)
        yield world, built


def test_visual_points_lie_on_the_visual_mesh_in_the_settled_pose(settled_clamp) -> None:
    world, built = settled_clamp
    T = world.scene.T_world_object
    mesh_world = sample_surface(load_visual_mesh(built), 200_000, np.random.default_rng(0))
    mesh_world = mesh_world @ T[:3, :3].T + T[:3, 3]
    tree = cKDTree(mesh_world)
    visual, normals = object_surface_points(world.scene, 3000, np.random.default_rng(1), "visual")
    hulls, _ = object_surface_points(world.scene, 3000, np.random.default_rng(1), "hulls")
    d_visual, _ = tree.query(visual)
    d_hulls, _ = tree.query(hulls)
    assert np.percentile(d_visual, 99) < 0.0015  # the 200k-sample floor
    assert np.percentile(d_hulls, 90) > 2 * np.percentile(d_visual, 90)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-9)


def test_same_generator_same_points(settled_clamp) -> None:
    world, _ = settled_clamp
    a = object_surface_points(world.scene, 500, np.random.default_rng(7), "visual")[0]
    b = object_surface_points(world.scene, 500, np.random.default_rng(7), "visual")[0]
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="surface must be"):
        object_surface_points(world.scene, 5, np.random.default_rng(0), "mesh")
