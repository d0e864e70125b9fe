"""Mesh loading and cleaning shared by the catalogue and the build (trimesh only, no MuJoCo)."""

from __future__ import annotations

from pathlib import Path
from typing import cast

import numba
import numpy as np
import trimesh

from assets.errors import UserError

_REFETCH = "delete it and run `bench assets fetch` (or copy it again from the YCB download)"


class MeshFileError(UserError, ValueError):
    """A mesh file without triangles: empty, truncated or not a mesh."""


def concatenate_meshes(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """The meshes as one (trimesh.util.concatenate, typed: its stub says Geometry)."""
    return cast(trimesh.Trimesh, trimesh.util.concatenate(meshes))


def load_mesh_file(path: Path) -> trimesh.Trimesh:
    """A mesh file as one Trimesh with vertices merged by position (UV seams ignored), in meters.

    Materials are skipped: the YCB textures are not needed and often absent. Raises
    MeshFileError for a file without triangles.
    """
    try:
        loaded = trimesh.load(path, force="mesh", process=False, skip_materials=True)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise MeshFileError(f"{path}: not a readable mesh ({exc}): {_REFETCH}") from None
    if len(getattr(loaded, "faces", ())) == 0:
        raise MeshFileError(f"{path} has no triangles (empty or truncated): {_REFETCH}")
    source = cast(trimesh.Trimesh, loaded)  # force="mesh": a Trimesh once it has faces
    mesh = trimesh.Trimesh(source.vertices, source.faces, process=False)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    return mesh


def clean_mesh(mesh: trimesh.Trimesh, min_component_faces: int) -> trimesh.Trimesh:
    """Drop degenerate and duplicate faces and connected parts with fewer than
    `min_component_faces` faces (the 2-triangle slivers of the YCB scans); fix inside-out meshes."""
    out = mesh.copy()
    out.update_faces(out.nondegenerate_faces())
    out.update_faces(out.unique_faces())
    labels = trimesh.graph.connected_component_labels(out.face_adjacency, node_count=len(out.faces))
    sizes = np.bincount(labels)
    out.update_faces(sizes[labels] >= min_component_faces)
    out.remove_unreferenced_vertices()
    if out.is_watertight and out.volume < 0:
        out.invert()
    return out


def sample_surface_faces(
    mesh: trimesh.Trimesh, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """n points (n, 3) uniformly by area on the mesh surface (mesh frame, m) and the index of the
    face each lies on (n,)."""
    tris = mesh.triangles
    area = mesh.area_faces
    face = rng.choice(len(tris), size=n, p=area / area.sum())
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1.0
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    t = tris[face]
    return t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0]), face


def sample_surface(mesh: trimesh.Trimesh, n: int, rng: np.random.Generator) -> np.ndarray:
    """n points (n, 3) uniformly by area on the mesh surface, in the mesh's frame (meters)."""
    return sample_surface_faces(mesh, n, rng)[0]


@numba.njit(cache=True)
def _winding_kernel(points: np.ndarray, tris: np.ndarray) -> np.ndarray:  # pragma: no cover
    out = np.zeros(len(points))
    for i in range(len(points)):
        total = 0.0
        for t in range(len(tris)):
            ax = tris[t, 0, 0] - points[i, 0]
            ay = tris[t, 0, 1] - points[i, 1]
            az = tris[t, 0, 2] - points[i, 2]
            bx = tris[t, 1, 0] - points[i, 0]
            by = tris[t, 1, 1] - points[i, 1]
            bz = tris[t, 1, 2] - points[i, 2]
            cx = tris[t, 2, 0] - points[i, 0]
            cy = tris[t, 2, 1] - points[i, 1]
            cz = tris[t, 2, 2] - points[i, 2]
            la = np.sqrt(ax * ax + ay * ay + az * az)
            lb = np.sqrt(bx * bx + by * by + bz * bz)
            lc = np.sqrt(cx * cx + cy * cy + cz * cz)
            det = ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)
            div = (
                la * lb * lc
                + (ax * bx + ay * by + az * bz) * lc
                + (bx * cx + by * cy + bz * cz) * la
                + (cx * ax + cy * ay + cz * az) * lb
            )
            total += np.arctan2(det, div)
        out[i] = total / (2.0 * np.pi)
    return out


def winding_numbers(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """The generalised winding number (n,) of each point with respect to the mesh surface: the
    summed solid angle of its triangles over 4 pi (Van Oosterom and Strackee's formula). ~1 inside
    a closed, outward-facing surface, ~0 outside, and a robust inside test (> 0.5) for open scans
    such as 001_chips_can's, where a ray test has no answer."""
    tris = np.ascontiguousarray(mesh.triangles, dtype=np.float64)
    return _winding_kernel(np.ascontiguousarray(points, dtype=np.float64), tris)


def hull_offsets(points: np.ndarray, hull: trimesh.Trimesh, chunk: int = 8192) -> np.ndarray:
    """How far each point (n, 3) lies outside a convex hull: its largest face-plane offset (m;
    <= 0 on or inside the hull). In chunks of points, to bound the (chunk, faces) temporary."""
    normals = np.asarray(hull.face_normals)
    planes = np.einsum("ij,ij->i", hull.triangles[:, 0], normals)
    return (
        np.concatenate(
            [
                (points[k : k + chunk] @ normals.T - planes).max(axis=1)
                for k in range(0, len(points), chunk)
            ]
        )
        if len(points)
        else np.zeros(0)
    )
