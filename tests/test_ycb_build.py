"""Building YCB objects and proxies: cache, hulls, MJCF, mass, and a drop test in MuJoCo."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest

from assets.ycb import build as build_module
from assets.ycb.build import BuildParams, BuiltObject, build_object, load_visual_mesh, object_points
from assets.ycb.catalog import Catalog, load_catalog
from assets.ycb.mesh import load_mesh_file
from assets.ycb.proxies import DRILL_BOX_EXTENTS_M, PITCHER_LID_MASS_KG, fit_rim

# A small coacd budget for objects whose default build takes tens of seconds (the pitcher); the
# defaults themselves are exercised on the gelatin box and measured in BUILD_REPORT.md.
QUICK = BuildParams(threshold=0.3, max_convex_hull=6, mcts_iterations=20, mcts_nodes=5)


@pytest.fixture(scope="module")
def catalog(ycb_root: Path) -> Catalog:
    return load_catalog(ycb_root)


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("ycb_cache")


@pytest.fixture(scope="module")
def jello(catalog: Catalog, cache: Path) -> BuiltObject:
    return build_object(catalog.resolve("jello"), cache)


def _drop_on_plane(built: BuiltObject, height_m: float, seconds: float) -> mujoco.MjData:
    """Attach the object's MJCF above a ground plane and simulate."""
    world = mujoco.MjSpec()
    world.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    world.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1])
    frame = world.worldbody.add_frame(pos=[0, 0, height_m])
    frame.attach_body(mujoco.MjSpec.from_file(str(built.mjcf_path)).body("object"), "obj/", "")
    model = world.compile()
    data = mujoco.MjData(model)
    while data.time < seconds:
        mujoco.mj_step(model, data)
    return data


def _hull_masses(built: BuiltObject) -> list[float]:
    """Masses of the hull geoms as written in the MJCF (MjModel keeps only body masses)."""
    spec = mujoco.MjSpec.from_file(str(built.mjcf_path))
    return [g.mass for g in spec.geoms if g.group == 3]


def test_build_writes_hulls_mjcf_and_meta(jello: BuiltObject, cache: Path) -> None:
    assert jello.directory.parent == cache
    assert jello.directory.name.startswith("009_gelatin_box-")
    assert jello.visual_mesh.is_file() and jello.mjcf_path.is_file()
    assert jello.hulls and all(h.is_file() for h in jello.hulls)
    meta = jello.meta
    assert meta["hull_count"] == len(jello.hulls)
    assert meta["coacd_version"] and len(meta["mesh_sha256"]) == 64
    assert meta["fidelity"]["chamfer_mm"] < 3.0  # a box: hulls follow the scan closely
    assert not list(cache.glob(".tmp-*"))


def test_mjcf_compiles_with_the_catalogue_mass(jello: BuiltObject) -> None:
    model = mujoco.MjModel.from_xml_path(str(jello.mjcf_path))
    body = model.body("object").id
    assert model.body_mass[body] == pytest.approx(jello.spec.mass_kg)
    hull_geoms = [g for g in range(model.ngeom) if model.geom_group[g] == 3]
    assert len(hull_geoms) == len(jello.hulls)
    assert sum(_hull_masses(jello)) == pytest.approx(jello.spec.mass_kg)
    visual = model.geom("visual").id
    assert model.geom_contype[visual] == 0 and model.geom_conaffinity[visual] == 0
    assert model.geom_condim[hull_geoms[0]] == jello.spec.condim
    assert model.geom_friction[hull_geoms[0]] == pytest.approx(jello.spec.friction)
    assert np.all(model.body_inertia[body] > 0)


def test_object_frame_is_centred_and_rests_on_z0(jello: BuiltObject) -> None:
    lo, hi = load_visual_mesh(jello).bounds
    assert lo[2] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-9)


def test_dropped_object_comes_to_rest_on_the_plane(jello: BuiltObject) -> None:
    data = _drop_on_plane(jello, height_m=0.05, seconds=2.0)
    assert np.abs(data.qvel).max() < 1e-2
    # Resting on its base: the frame origin (lowest scan point) is within a few mm of the plane.
    assert data.qpos[2] == pytest.approx(0.0, abs=5e-3)


def test_second_build_is_a_cache_hit(jello: BuiltObject, catalog: Catalog, cache: Path) -> None:
    again = build_object(catalog.resolve("009_gelatin_box"), cache)
    assert again.from_cache and not jello.from_cache
    assert again.directory == jello.directory and again.meta == jello.meta


def test_other_params_make_another_cache_entry(catalog: Catalog) -> None:
    spec = catalog.resolve("jello")
    assert build_module.cache_key(spec, BuildParams()) != build_module.cache_key(spec, QUICK)
    heavier = dataclasses.replace(spec, mass_kg=0.2)
    assert build_module.cache_key(spec, QUICK) != build_module.cache_key(heavier, QUICK)


def test_interrupted_build_leaves_no_cache_entry(
    catalog: Catalog, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def killed(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(build_module, "_write_mjcf", killed)
    with pytest.raises(KeyboardInterrupt):
        build_object(catalog.resolve("jello"), tmp_path, QUICK)
    assert list(tmp_path.iterdir()) == []


def test_object_points_are_seeded_and_on_the_object(jello: BuiltObject) -> None:
    a = object_points(jello, 500, np.random.default_rng(3))
    b = object_points(jello, 500, np.random.default_rng(3))
    assert a.shape == (500, 3)
    np.testing.assert_array_equal(a, b)
    lo, hi = load_visual_mesh(jello).bounds
    assert np.all(a >= lo - 1e-9) and np.all(a <= hi + 1e-9)


def test_drill_box_proxy(catalog: Catalog, cache: Path) -> None:
    built = build_object(catalog.resolve("drill_box"), cache)
    np.testing.assert_allclose(built.meta["extents_m"], DRILL_BOX_EXTENTS_M, atol=1e-9)
    assert min(DRILL_BOX_EXTENTS_M) < 0.085  # one side fits the 2F-85 opening
    model = mujoco.MjModel.from_xml_path(str(built.mjcf_path))
    assert model.body_mass[1] == pytest.approx(built.spec.mass_kg)
    # Solid box of uniform density: principal moments m (b^2 + c^2) / 12 etc. about its centre.
    a, b, c = DRILL_BOX_EXTENTS_M
    expected = built.spec.mass_kg / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    np.testing.assert_allclose(np.sort(model.body_inertia[1]), np.sort(expected), rtol=1e-6)
    data = _drop_on_plane(built, height_m=0.02, seconds=1.0)
    assert data.qpos[2] == pytest.approx(0.0, abs=2e-3)


def test_pitcher_rim_fit(catalog: Catalog) -> None:
    spec = catalog.resolve("pitcher")
    assert spec.mesh_path is not None
    vertices = load_mesh_file(spec.mesh_path).vertices
    centre, radius, rim_top = fit_rim(vertices)
    # The opening of the YCB pitcher is ~13 cm across, its rim ~1 cm below the top of the scan.
    assert 0.055 < radius < 0.075
    assert vertices[:, 2].max() - 0.015 < rim_top <= vertices[:, 2].max()
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    assert np.all(centre > lo[:2]) and np.all(centre < hi[:2])


def test_pitcher_with_lid_proxy(catalog: Catalog, cache: Path) -> None:
    spec = catalog.resolve("pitcher_with_lid")
    built = build_object(spec, cache, QUICK)
    model = mujoco.MjModel.from_xml_path(str(built.mjcf_path))
    assert model.body_mass[1] == pytest.approx(spec.mass_kg)
    masses = _hull_masses(built)
    # The lid is the last hull and carries the lid's mass.
    assert masses[-1] == pytest.approx(PITCHER_LID_MASS_KG)
    assert sum(masses) == pytest.approx(spec.mass_kg)
    lid = load_mesh_file(built.hulls[-1])
    top = load_visual_mesh(built).bounds[1][2]
    assert lid.bounds[1][2] == pytest.approx(top)
    inside = np.array([lid.centroid[0], lid.centroid[1], top - 0.005])
    assert np.all(lid.face_normals @ inside < (lid.triangles[:, 0] * lid.face_normals).sum(axis=1))


def test_hulls_are_reproducible(catalog: Catalog, tmp_path: Path) -> None:
    spec = catalog.resolve("drill")
    first = build_object(spec, tmp_path / "a", QUICK)
    second = build_object(spec, tmp_path / "b", QUICK)
    assert len(first.hulls) > 1
    assert [h.read_bytes() for h in first.hulls] == [h.read_bytes() for h in second.hulls]


def test_mug_hulls_follow_the_visual_mesh_and_leave_it_open(catalog: Catalog) -> None:
    """The fingers touch the surface the camera sees (#19): the default build's hulls are within
    3 mm of the mug's visual mesh both ways (p99), and its inside and handle hole stay free."""
    fidelity = build_object(catalog.resolve("mug")).meta["fidelity"]
    assert fidelity["mesh_to_hull_p99_mm"] <= 3.0
    assert fidelity["hull_to_mesh_p99_mm"] <= 3.0
    assert fidelity["free_space_points"] > 100 and fidelity["free_space_filled"] == 0.0
