"""Hulls that stay on the visual surface: split every convex hull that bulges away from the mesh.

coacd's hulls bridge what its concavity measure forgives: the opening of a vessel, the space
between a clamp's jaws, the side of a handle. The fingers touch the hulls while the camera sees the
mesh, so a bridge is a surface the grasp meets and nobody can see. `refine_hulls` checks each hull
against the mesh and replaces one that departs from it by more than a tolerance with the convex
hulls of the two halves of what it covers, recursively:

- A hull's *outer* points are samples of its surface that lie outside the material: the nearest
  dense mesh sample's outward normal points toward them (a face cut through the solid is inside
  and can never be touched, so it does not count). The hull passes when the `quantile` of their
  distances to the mesh is at most `tolerance_m`.
- A failing hull is replaced by what it covers: the mesh samples and interior points (a grid,
  kept where they are inside the material) within it, split at the middle of their longest
  extent; each half, grown by `overlap_m` into the other so that the cut faces of neighbours are
  buried in each other, becomes a convex hull and is checked in turn.
- Splitting stops at `max_depth` or where a part has too few points to make a solid; such a part
  keeps its hull, so the object never loses a piece of its surface.

Everything is deterministic (a seeded sample, fixed split rules).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError, cKDTree

from assets.ycb.decomposition import capped_convex_hull
from assets.ycb.mesh import hull_offsets, sample_surface, sample_surface_faces


@dataclass(frozen=True)
class RefineParams:
    """tolerance_m: the largest allowed distance from a hull's outer surface to the mesh (at the
        given quantile of its surface samples).
    surface_points: mesh samples that stand for the surface (spacing ~1 mm on a 0.2 m object).
    grid_m: spacing of the interior points that keep split parts solid.
    overlap_m: how far each half reaches into the other.
    max_depth: splits at most this many times below a coacd hull.
    hull_samples: surface samples per checked hull.
    max_vertices: vertex cap of a new hull (BuildParams.max_hull_vertices).
    """

    tolerance_m: float = 0.002
    quantile: float = 0.99
    surface_points: int = 60_000
    grid_m: float = 0.003
    overlap_m: float = 0.002
    max_depth: int = 7
    hull_samples: int = 1500
    max_vertices: int = 256
    seed: int = 0


@dataclass
class _Surface:
    points: np.ndarray  # (S, 3) mesh samples
    normals: np.ndarray  # (S, 3) outward face normals at them
    tree: cKDTree

    @classmethod
    def sample(cls, mesh: trimesh.Trimesh, n: int, rng: np.random.Generator) -> _Surface:
        points, face = sample_surface_faces(mesh, n, rng)
        return cls(points, np.asarray(mesh.face_normals)[face], cKDTree(points))

    def signed(self, query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(distance to the nearest sample, signed offset along its normal: < 0 inside)."""
        dist, idx = self.tree.query(query)
        offset = np.einsum("ij,ij->i", query - self.points[idx], self.normals[idx])
        return dist, offset


def _outer_excess(
    hull: trimesh.Trimesh, surface: _Surface, params: RefineParams, rng: np.random.Generator
) -> float:
    """The quantile distance (m) from the hull's outer samples to the mesh (0 if none)."""
    query = sample_surface(hull, params.hull_samples, rng)
    dist, offset = surface.signed(query)
    outer = dist[offset > -0.5 * params.tolerance_m]
    return float(np.quantile(outer, params.quantile)) if len(outer) else 0.0


def _inside(points: np.ndarray, hull: trimesh.Trimesh, margin_m: float) -> np.ndarray:
    """Points within margin_m outside the hull's faces (or inside it)."""
    return hull_offsets(points, hull) <= margin_m


def _solid_points(hull: trimesh.Trimesh, surface: _Surface, grid_m: float) -> np.ndarray:
    """Grid points inside the hull that are inside the material."""
    lo, hi = hull.bounds
    axes = [np.arange(lo[k] + grid_m / 2, hi[k], grid_m) for k in range(3)]
    if any(len(a) == 0 for a in axes):
        return np.zeros((0, 3))
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    grid = grid[_inside(grid, hull, 0.0)]
    if len(grid) == 0:
        return grid
    _, offset = surface.signed(grid)
    return grid[offset < 0.0]


def _hull_of(points: np.ndarray, max_vertices: int) -> trimesh.Trimesh | None:
    """The convex hull of points with at most max_vertices vertices (farthest-point choice, as
    for coacd's hulls: contacts cost per vertex), or None where they span no volume."""
    if len(points) < 4:
        return None
    try:
        corners = points[ConvexHull(points).vertices]
    except QhullError:
        return None
    hull = capped_convex_hull(trimesh.Trimesh(corners, process=False), max_vertices)
    return hull if hull.volume > 1e-10 else None


def _refine_one(
    hull: trimesh.Trimesh,
    surface: _Surface,
    params: RefineParams,
    rng: np.random.Generator,
    depth: int,
    out: list[trimesh.Trimesh],
) -> None:
    if depth >= params.max_depth or _outer_excess(hull, surface, params, rng) <= params.tolerance_m:
        out.append(hull)
        return
    covered = np.vstack(
        [
            surface.points[_inside(surface.points, hull, 1e-6)],
            _solid_points(hull, surface, params.grid_m),
        ]
    )
    if len(covered) < 8:
        out.append(hull)
        return
    lo, hi = covered.min(axis=0), covered.max(axis=0)
    axis = int(np.argmax(hi - lo))
    middle = 0.5 * (lo[axis] + hi[axis])
    halves = [
        covered[covered[:, axis] <= middle + params.overlap_m],
        covered[covered[:, axis] >= middle - params.overlap_m],
    ]
    hulls = [_hull_of(h, params.max_vertices) for h in halves]
    parts = [p for p in hulls if p is not None]
    if len(parts) < len(hulls):
        out.append(hull)
        return
    for part in parts:
        _refine_one(part, surface, params, rng, depth + 1, out)


def _snapped(
    hulls: Sequence[trimesh.Trimesh], surface: _Surface, max_vertices: int
) -> list[trimesh.Trimesh]:
    """Each hull rebuilt from the mesh samples nearest to it and its own vertices inside the
    material: coacd decomposes a voxel remesh of the scan, which sits up to a voxel inside or
    outside the surface; these hulls have their vertices on the surface the camera sees."""
    offsets = np.stack([hull_offsets(surface.points, h) for h in hulls], axis=1)
    owner = np.argmin(offsets, axis=1)
    out = []
    for k, hull in enumerate(hulls):
        vertices = np.asarray(hull.vertices)
        _, depth = surface.signed(vertices)
        points = np.vstack([surface.points[owner == k], vertices[depth < 0.0]])
        snapped = _hull_of(points, max_vertices)
        out.append(hull if snapped is None else snapped)
    return out


def refine_hulls(
    mesh: trimesh.Trimesh, hulls: Sequence[trimesh.Trimesh], params: RefineParams
) -> list[trimesh.Trimesh]:
    """The hulls snapped onto `mesh`, with every one that departs from it by more than
    params.tolerance_m split until its parts do (same frame in and out; deterministic)."""
    rng = np.random.default_rng(params.seed)
    surface = _Surface.sample(mesh, params.surface_points, rng)
    out: list[trimesh.Trimesh] = []
    for hull in _snapped(hulls, surface, params.max_vertices):
        _refine_one(hull, surface, params, rng, 0, out)
    return out
