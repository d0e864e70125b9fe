"""coacd in a child process with a time limit, and the fallback when it does not finish.

coacd can run without end on some inputs (measured: 057_racquetball's closed, convex 16k-face
scan, with every setting tried, past 10 minutes), and a native call cannot be interrupted in the
calling process. So coacd runs in a spawned child; after `COACD_TIMEOUT_S` (environment variable
SIM3DSGRASP_COACD_TIMEOUT_S overrides it) the child is killed and the part gets one convex hull,
with at most `max_vertices` vertices, which is exact for a convex object and is recorded in the
build's meta.json (`decomposition`) for a concave one.
"""

from __future__ import annotations

import logging
import os
import pickle
import subprocess
import sys
from typing import Any

import numpy as np
import trimesh

# 3x the slowest benchmark object's cold coacd time on 2 busy cores (025_mug, ~100 s).
COACD_TIMEOUT_S = 300.0
_log = logging.getLogger(__name__)

Hull = tuple[np.ndarray, np.ndarray]  # vertices (V, 3) m, faces (F, 3)


def coacd_timeout_s() -> float:
    """The time limit in seconds: $SIM3DSGRASP_COACD_TIMEOUT_S, else COACD_TIMEOUT_S."""
    text = os.environ.get("SIM3DSGRASP_COACD_TIMEOUT_S")
    if text is None:
        return COACD_TIMEOUT_S
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if value <= 0:
        raise ValueError(f"SIM3DSGRASP_COACD_TIMEOUT_S={text!r}: give a positive number of seconds")
    return value


def run_coacd(
    vertices: np.ndarray, faces: np.ndarray, kwargs: dict[str, Any], timeout_s: float
) -> list[Hull] | None:
    """coacd.run_coacd(Mesh(vertices, faces), **kwargs) in a child process; None if it has not
    finished within timeout_s seconds (the child is killed). The child is `python -m` this
    module, fed by pickle on stdin: it needs no importable __main__ (scripts on stdin work)."""
    request = pickle.dumps((np.asarray(vertices), np.asarray(faces), kwargs))
    child = subprocess.Popen(
        [sys.executable, "-m", __name__], stdin=subprocess.PIPE, stdout=subprocess.PIPE
    )
    try:
        out, _ = child.communicate(request, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        child.kill()
        child.communicate()
        return None
    if child.returncode != 0:
        raise RuntimeError(f"coacd crashed (exit code {child.returncode})")
    return pickle.loads(out)


def _serve() -> None:
    """The child: a pickled (vertices, faces, kwargs) on stdin -> pickled hulls on stdout."""
    import coacd

    vertices, faces, kwargs = pickle.load(sys.stdin.buffer)
    result = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # whatever the native library prints goes to stderr, not into the pickle
    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(vertices, faces), **kwargs)
    result.write(pickle.dumps([(np.asarray(v), np.asarray(f)) for v, f in parts]))
    result.close()


def capped_convex_hull(mesh: trimesh.Trimesh, max_vertices: int) -> trimesh.Trimesh:
    """The convex hull of `mesh`, from at most `max_vertices` of its hull vertices picked by
    farthest-point order (deterministic: starts at the vertex of largest x)."""
    points = np.asarray(mesh.convex_hull.vertices)
    if len(points) > max_vertices:
        chosen = [int(np.argmax(points[:, 0]))]
        dist = np.linalg.norm(points - points[chosen[0]], axis=1)
        for _ in range(max_vertices - 1):
            chosen.append(int(np.argmax(dist)))
            dist = np.minimum(dist, np.linalg.norm(points - points[chosen[-1]], axis=1))
        points = points[chosen]
    return trimesh.Trimesh(points, process=True).convex_hull


def decompose_or_hull(
    mesh: trimesh.Trimesh, kwargs: dict[str, Any], max_vertices: int, name: str
) -> tuple[list[trimesh.Trimesh], str]:
    """coacd's hulls of `mesh` (same frame), or its capped convex hull when coacd times out;
    with the method used ("coacd" or a sentence saying why the fallback was taken)."""
    timeout = coacd_timeout_s()
    parts = run_coacd(np.asarray(mesh.vertices), np.asarray(mesh.faces), kwargs, timeout)
    if parts is not None:
        return [trimesh.Trimesh(v, f, process=True).convex_hull for v, f in parts], "coacd"
    hull = capped_convex_hull(mesh, max_vertices)
    fill = mesh.volume / hull.volume if mesh.is_watertight else float("nan")
    how = (
        f"one convex hull: coacd did not finish in {timeout:g} s "
        f"(mesh volume / hull volume {fill:.3f})"
    )
    _log.warning("%s: %s", name, how)
    return [hull], how


if __name__ == "__main__":
    _serve()
