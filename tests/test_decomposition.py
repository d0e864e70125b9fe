"""coacd in a child process (assets.ycb.decomposition): the same hulls as an in-process call, and
a convex hull with a vertex cap when coacd runs past its time limit."""

from __future__ import annotations

import coacd
import numpy as np
import pytest
import trimesh

from assets.ycb.decomposition import capped_convex_hull, coacd_timeout_s, decompose_or_hull

KWARGS = {"threshold": 0.1, "max_convex_hull": 4, "resolution": 500, "seed": 0}


def _bar() -> trimesh.Trimesh:
    return trimesh.creation.box((0.04, 0.02, 0.1))


def test_the_child_gives_coacd_s_own_hulls() -> None:
    mesh = _bar()
    hulls, how = decompose_or_hull(mesh, KWARGS, 256, "bar")
    coacd.set_log_level("error")
    direct = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), **KWARGS)
    assert how == "coacd" and len(hulls) == len(direct)
    for hull, (v, f) in zip(hulls, direct, strict=True):
        np.testing.assert_array_equal(hull.vertices, trimesh.Trimesh(v, f).convex_hull.vertices)


def test_a_timed_out_decomposition_falls_back_to_a_capped_hull(monkeypatch) -> None:
    monkeypatch.setenv("SIM3DSGRASP_COACD_TIMEOUT_S", "0.001")  # the child cannot even start
    ball = trimesh.creation.icosphere(subdivisions=5, radius=0.03)  # 10242 vertices
    hulls, how = decompose_or_hull(ball, KWARGS, 256, "ball")
    assert len(hulls) == 1 and "did not finish in 0.001 s" in how
    assert len(hulls[0].vertices) <= 256 and hulls[0].is_watertight
    assert hulls[0].volume == pytest.approx(ball.volume, rel=0.05)


def test_capped_hull_and_timeout_setting(monkeypatch) -> None:
    box = _bar()
    assert len(capped_convex_hull(box, 256).vertices) == 8  # under the cap: the hull itself
    monkeypatch.setenv("SIM3DSGRASP_COACD_TIMEOUT_S", "soon")
    with pytest.raises(ValueError, match="positive number of seconds"):
        coacd_timeout_s()
