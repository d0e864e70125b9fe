"""Build a simulator-ready object: cleaned visual mesh, coacd collision hulls and an MJCF fragment.

Object frame (all outputs): the YCB z-up orientation, translated so that x, y = 0 at the centre of
the object's xy bounding box and z = 0 at its lowest vertex; `meta["offset_m"]` is the translation
applied (p_object = p_ycb + offset_m).

Results go to `<cache>/<id>-<key>/` where the key hashes the source mesh bytes, the build
parameters, the object's physical properties and BUILD_VERSION, so a second build is a cache hit
that only reads meta.json. A build is written to a temporary folder and renamed into place, so an
interrupted build never leaves a half-written entry.

Inertia: the body gets an explicit <inertial> computed from the cleaned mesh as a uniform solid
(volume-based, exact for the scanned surface), scaled to the catalogue mass. Hulls overlap and bulge
over concavities, so hull-based inertia would be biased; hulls are used only where the mesh is not
closed (001_chips_can). The hull geoms also carry masses (proportional to volume, summing to the
same total) so a scene compiled with inertiafromgeom="true" still sees the right mass.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.metadata
import json
import logging
import os
import shutil
import tempfile
import time
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import trimesh
from scipy.spatial import cKDTree
from tqdm import tqdm

from assets.paths import cache_dir
from assets.ycb import proxies
from assets.ycb.catalog import ObjectSpec
from assets.ycb.decomposition import decompose_or_hull
from assets.ycb.mesh import (
    clean_mesh,
    concatenate_meshes,
    hull_offsets,
    load_mesh_file,
    sample_surface,
    sample_surface_faces,
    winding_numbers,
)
from assets.ycb.refine import RefineParams, refine_hulls

BUILD_VERSION = 2  # 2: coacd 0.05 / 64 hulls, refined onto the visual surface
_log = logging.getLogger(__name__)
# Surface distances: query points against a much denser sample of the other surface, which keeps
# the sampling floor ~0.3 mm on a 0.2 m object (no exact point-to-mesh query without rtree).
_FIDELITY_QUERY_POINTS = 5000
_FIDELITY_TARGET_POINTS = 200_000
_FIDELITY_SEED = 0
# Openings: free space this far from the surface is where a finger can be (2F-85 pads are 8 mm).
_OPENING_MARGIN_M = 0.005
_FREE_SPACE_POINTS = 3_000
_ON_SURFACE_M = 0.001  # a hull point this close to the mesh counts as on it, inside or not
_BURIED_M = 1e-4  # a hull-surface point within this of another hull (or inside it) is interior


@dataclass(frozen=True)
class BuildParams:
    """Mesh cleaning and coacd settings (measured in BUILD_REPORT.md by
    scripts/experiments/ycb_build_report.py).

    How the defaults were chosen: coacd's own search budget costs several times the time of the
    reduced one below for the same hull fidelity on the mug, the slowest benchmark object, and a
    cap of 16 hulls keeps the ten-object build within a few minutes on 2 cores. No mesh
    simplification runs before coacd: trimesh's quadric decimation needs the optional
    fast_simplification package, and vertex clustering (measured) breaks manifoldness, so coacd
    remeshes anyway and neither time nor fidelity improved.

    The hulls must be the surface the camera sees (the fingers touch them): coacd at threshold
    0.05 with up to 64 hulls, then `assets.ycb.refine` snaps each hull onto the mesh and splits the
    ones that still bridge an opening (BUILD_REPORT.md: hull counts and p99 distances both ways).

    threshold: coacd concavity threshold (smaller = more, tighter hulls, slower).
    max_convex_hull: cap on hulls per object (coacd merges down to it).
    preprocess_mode / preprocess_resolution: coacd's manifold remeshing ("auto" only for
        non-manifold input) and its voxel resolution.
    resolution, mcts_nodes, mcts_iterations, mcts_max_depth: coacd's sampling and cut-search
        budget; the defaults here are smaller than coacd's (2000, 20, 150, 3) for a ~3x speed-up.
    max_hull_vertices: coacd decimates each hull to at most this many vertices (cheaper contacts).
    refine_tolerance_m / refine_max_depth: assets.ycb.refine's tolerance (p99 distance of a
        hull's outer surface to the mesh) and split depth; refine_max_depth 0 keeps coacd's hulls.
        Depth 3 left the clamp's jaws and the pitcher's handle at p99 3.1-3.2 mm; depth 4 takes
        them to <= 2.7 mm (BUILD_REPORT.md compares both).
    sliver_min_faces: connected parts with fewer faces are dropped when cleaning.
    seed: coacd's random seed, for reproducible hulls.
    """

    threshold: float = 0.05
    max_convex_hull: int = 64
    preprocess_mode: str = "auto"
    preprocess_resolution: int = 50
    resolution: int = 1000
    mcts_nodes: int = 10
    mcts_iterations: int = 60
    mcts_max_depth: int = 2
    max_hull_vertices: int = 256
    refine_tolerance_m: float = 0.0025
    refine_max_depth: int = 4
    sliver_min_faces: int = 10
    seed: int = 0


@dataclass(frozen=True)
class BuiltObject:
    """A built object. Paths are absolute; geometry is in the object frame (meters)."""

    spec: ObjectSpec
    directory: Path
    visual_mesh: Path
    hulls: tuple[Path, ...]
    mass_kg: float
    friction: tuple[float, float, float]
    meta: dict[str, Any]
    mjcf_path: Path
    from_cache: bool


@dataclass(frozen=True)
class _Part:
    """A piece of the object with its own mass: the scan, or a proxy attachment (pitcher lid)."""

    mesh: trimesh.Trimesh
    mass_kg: float
    decompose: bool


def _source_parts(spec: ObjectSpec, params: BuildParams) -> list[_Part]:
    """The object's parts in the source (YCB) frame, cleaned."""
    if spec.id == proxies.DRILL_BOX_ID:
        return [_Part(proxies.drill_box_mesh(), spec.mass_kg, decompose=False)]
    if spec.mesh_path is None:
        raise ValueError(f"{spec.id} has no mesh file and is not a known proxy")
    body = clean_mesh(load_mesh_file(spec.mesh_path), params.sliver_min_faces)
    if spec.kind == "user" and not body.is_watertight:  # the YCB scans' open ones are known
        _log.warning(
            "%s is not watertight (holes or open edges): coacd remeshes it closed before cutting "
            "its hulls, and its centre of mass and inertia come from the hulls, not the mesh; "
            "close the mesh (e.g. trimesh.repair.fill_holes) for hulls that follow it exactly",
            spec.mesh_path,
        )
    if spec.id == proxies.PITCHER_WITH_LID_ID:
        lid = proxies.pitcher_lid_mesh(body)
        base_mass = spec.mass_kg - proxies.PITCHER_LID_MASS_KG
        return [
            _Part(body, base_mass, decompose=True),
            _Part(lid, proxies.PITCHER_LID_MASS_KG, decompose=False),
        ]
    return [_Part(body, spec.mass_kg, decompose=True)]


def cache_key(spec: ObjectSpec, params: BuildParams) -> str:
    """Hex sha256 of everything a build depends on (not the mesh's location on disk)."""
    h = hashlib.sha256()
    identity = {
        "build_version": BUILD_VERSION,
        "id": spec.id,
        "mass_kg": spec.mass_kg,
        "friction": spec.friction,
        "condim": spec.condim,
        "params": dataclasses.asdict(params),
        "drill_box_extents_m": proxies.DRILL_BOX_EXTENTS_M,
        "lid_mass_kg": proxies.PITCHER_LID_MASS_KG,
    }
    h.update(json.dumps(identity, sort_keys=True).encode())
    if spec.mesh_path is not None:
        h.update(_file_sha256(spec.mesh_path).encode())
    return h.hexdigest()


def _file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def decompose(
    mesh: trimesh.Trimesh, params: BuildParams, name: str = "mesh"
) -> tuple[list[trimesh.Trimesh], str]:
    """coacd convex decomposition of a mesh refined onto it (same frame in and out), with the
    method used: "coacd", or the sentence of `decomposition.decompose_or_hull` when coacd timed
    out (its single hull is not refined: that object is convex)."""
    kwargs = {
        "threshold": params.threshold,
        "max_convex_hull": params.max_convex_hull,
        "preprocess_mode": params.preprocess_mode,
        "preprocess_resolution": params.preprocess_resolution,
        "resolution": params.resolution,
        "mcts_nodes": params.mcts_nodes,
        "mcts_iterations": params.mcts_iterations,
        "mcts_max_depth": params.mcts_max_depth,
        "decimate": True,
        "max_ch_vertex": params.max_hull_vertices,
        "seed": params.seed,
    }
    hulls, how = decompose_or_hull(mesh, kwargs, params.max_hull_vertices, name)
    if params.refine_max_depth > 0 and how == "coacd":
        refine = RefineParams(
            tolerance_m=params.refine_tolerance_m,
            max_depth=params.refine_max_depth,
            max_vertices=params.max_hull_vertices,
        )
        hulls = refine_hulls(mesh, hulls, refine)
    return hulls, how


def _solid_inertia(
    meshes: Sequence[trimesh.Trimesh], mass_kg: float
) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass (3,) and inertia about it (3, 3) of closed meshes of total `mass_kg`,
    uniform density. Overlaps count twice (only used for hulls, where that is a small error)."""
    volumes = np.array([m.volume for m in meshes])
    density = mass_kg / volumes.sum()
    masses = volumes * density
    coms = np.array([m.center_mass for m in meshes])
    com = (masses[:, None] * coms).sum(axis=0) / mass_kg
    inertia = np.zeros((3, 3))
    for mesh, m, c in zip(meshes, masses, coms, strict=True):
        inertia += mesh.moment_inertia * density + _parallel_axis(m, c - com)
    return com, inertia


def _parallel_axis(mass: float, d: np.ndarray) -> np.ndarray:
    return mass * (float(d @ d) * np.eye(3) - np.outer(d, d))


def _combine(
    parts: Sequence[tuple[float, np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, np.ndarray]:
    """(mass, com, inertia about com) parts -> combined com and inertia about it."""
    total = sum(m for m, _, _ in parts)
    com = sum(m * c for m, c, _ in parts) / total
    inertia = sum(i + _parallel_axis(m, c - com) for m, c, i in parts)
    return np.asarray(com), np.asarray(inertia)


def _distances(a: trimesh.Trimesh, b: trimesh.Trimesh, rng: np.random.Generator) -> np.ndarray:
    """Distances (m) from points sampled on surface a to the nearest point of surface b."""
    target = cKDTree(sample_surface(b, _FIDELITY_TARGET_POINTS, rng))
    return target.query(sample_surface(a, _FIDELITY_QUERY_POINTS, rng))[0]


def _outer_distances(
    hulls: Sequence[trimesh.Trimesh], mesh: trimesh.Trimesh, rng: np.random.Generator
) -> np.ndarray:
    """Distances (m) from the touchable surface of the hull union to the mesh. Dropped: points of a
    hull's face that lie inside or on another hull (the cuts of a solid object, which coacd makes
    coplanar), and points inside the mesh's material (winding number > 0.5: faces in a gap between
    hulls, under the visual surface, which no finger can reach)."""
    points, face = sample_surface_faces(
        concatenate_meshes(list(hulls)), 2 * _FIDELITY_QUERY_POINTS, rng
    )
    owner = np.repeat(np.arange(len(hulls)), [len(h.faces) for h in hulls])[face]
    buried = np.zeros(len(points), dtype=bool)
    for k, hull in enumerate(hulls):
        buried |= (owner != k) & (hull_offsets(points, hull) < _BURIED_M)
    target = cKDTree(sample_surface(mesh, _FIDELITY_TARGET_POINTS, rng))
    points = points[~buried][: 2 * _FIDELITY_QUERY_POINTS]
    dist = target.query(points)[0]
    # Only points off the surface can be inside the material; the winding test is the costly part.
    off = np.flatnonzero(dist > _ON_SURFACE_M)
    inside = np.zeros(len(points), dtype=bool)
    inside[off] = winding_numbers(mesh, points[off]) > 0.5
    return dist[~inside][:_FIDELITY_QUERY_POINTS]


def _free_space_filled(
    mesh: trimesh.Trimesh, hulls: Sequence[trimesh.Trimesh], rng: np.random.Generator
) -> tuple[float, int]:
    """The fraction of the free space inside the mesh's convex hull and more than
    _OPENING_MARGIN_M from its surface (the inside of a mug, a handle's hole, a clamp's jaws:
    where a finger may go) that the hulls fill, and how many sample points measured it."""
    box = mesh.convex_hull
    lo, hi = box.bounds
    points = rng.uniform(lo, hi, (_FREE_SPACE_POINTS, 3))
    points = points[hull_offsets(points, box) <= 0.0]
    near = cKDTree(sample_surface(mesh, _FIDELITY_TARGET_POINTS, rng)).query(points)[0]
    points = points[near > _OPENING_MARGIN_M]
    points = points[winding_numbers(mesh, points) <= 0.5]
    if len(points) == 0:
        return 0.0, 0
    filled = np.zeros(len(points), dtype=bool)
    for hull in hulls:
        filled |= hull_offsets(points, hull) <= 0.0
    return float(filled.mean()), len(points)


def _fidelity(mesh: trimesh.Trimesh, hulls: Sequence[trimesh.Trimesh]) -> dict[str, float | None]:
    """How well the hulls match the mesh: volume ratio, surface distances (mm) and how much of
    the free space between the object's parts they fill."""
    rng = np.random.default_rng(_FIDELITY_SEED)
    union = concatenate_meshes(list(hulls))
    mesh_to_hull = _distances(mesh, union, rng)
    hull_to_mesh = _outer_distances(hulls, mesh, rng)
    hull_volume = float(sum(h.volume for h in hulls))
    filled, n_free = _free_space_filled(mesh, hulls, rng)
    return {
        "hull_volume_m3": hull_volume,
        "mesh_volume_m3": float(mesh.volume) if mesh.is_watertight else None,
        "hull_to_mesh_volume": hull_volume / mesh.volume if mesh.is_watertight else None,
        "chamfer_mm": 500.0 * float(mesh_to_hull.mean() + hull_to_mesh.mean()),
        "mesh_to_hull_mean_mm": 1000.0 * float(mesh_to_hull.mean()),
        "hull_to_mesh_mean_mm": 1000.0 * float(hull_to_mesh.mean()),
        "mesh_to_hull_p99_mm": 1000.0 * float(np.quantile(mesh_to_hull, 0.99)),
        "hull_to_mesh_p99_mm": 1000.0 * float(np.quantile(hull_to_mesh, 0.99)),
        "hausdorff_mm": 1000.0 * float(max(mesh_to_hull.max(), hull_to_mesh.max())),
        "free_space_filled": filled,
        "free_space_points": n_free,
    }


def _fmt(values: Iterable[float]) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)


def _write_mjcf(
    path: Path,
    spec: ObjectSpec,
    hull_files: Sequence[str],
    hull_masses: Sequence[float],
    com: np.ndarray,
    inertia: np.ndarray,
) -> None:
    """A standalone MJCF model: one free body "object" with a visual mesh and hull geoms."""
    root = ET.Element("mujoco", model=spec.id)
    asset = ET.SubElement(root, "asset")
    # shell inertia: the visual geom has no mass, and open scans have no well-defined volume.
    ET.SubElement(asset, "mesh", name=f"{spec.id}_visual", file="visual.obj", inertia="shell")
    for file in hull_files:
        ET.SubElement(asset, "mesh", name=f"{spec.id}_{Path(file).stem}", file=file)
    world = ET.SubElement(root, "worldbody")
    body = ET.SubElement(world, "body", name="object")
    ET.SubElement(body, "freejoint", name="object_free")
    ET.SubElement(
        body,
        "inertial",
        pos=_fmt(com),
        mass=f"{spec.mass_kg:.9g}",
        fullinertia=_fmt(inertia[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]),
    )
    ET.SubElement(
        body,
        "geom",
        name="visual",
        type="mesh",
        mesh=f"{spec.id}_visual",
        contype="0",
        conaffinity="0",
        group="2",
        mass="0",
        rgba="0.75 0.72 0.68 1",
    )
    for file, mass in zip(hull_files, hull_masses, strict=True):
        stem = Path(file).stem
        ET.SubElement(
            body,
            "geom",
            name=stem,
            type="mesh",
            mesh=f"{spec.id}_{stem}",
            group="3",
            mass=f"{mass:.9g}",
            friction=_fmt(spec.friction),
            condim=str(spec.condim),
            rgba="0.3 0.6 0.9 0.5",
        )
    ET.indent(root)
    path.write_text(ET.tostring(root, encoding="unicode") + "\n")


def _build_into(spec: ObjectSpec, params: BuildParams, out: Path) -> dict[str, Any]:
    """Run the whole build into folder `out`; return the metadata."""
    t0 = time.perf_counter()
    parts = _source_parts(spec, params)
    vertices = np.vstack([p.mesh.vertices for p in parts])
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    offset = np.array([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    for p in parts:
        p.mesh.apply_translation(offset)
    t_load = time.perf_counter() - t0

    t0 = time.perf_counter()
    decomposed = [decompose(p.mesh, params, spec.id) if p.decompose else None for p in parts]
    hull_groups = [d[0] if d else [p.mesh] for p, d in zip(parts, decomposed, strict=True)]
    t_coacd = time.perf_counter() - t0

    visual = concatenate_meshes([p.mesh for p in parts])
    visual.export(out / "visual.obj")
    hull_files: list[str] = []
    hull_masses: list[float] = []
    inertia_parts = []
    for part, hulls in zip(parts, hull_groups, strict=True):
        volumes = np.array([h.volume for h in hulls])
        hull_masses.extend(part.mass_kg * volumes / volumes.sum())
        for hull in hulls:
            hull_files.append(f"hull_{len(hull_files):03d}.obj")
            hull.export(out / hull_files[-1])
        # A closed scan gives the exact solid; an open one (001_chips_can) falls back to its hulls.
        solid = [part.mesh] if part.mesh.is_watertight else hulls
        com, inertia = _solid_inertia(solid, part.mass_kg)
        inertia_parts.append((part.mass_kg, com, inertia))
    com, inertia = _combine(inertia_parts)
    mjcf = out / "object.xml"
    _write_mjcf(mjcf, spec, hull_files, hull_masses, com, inertia)
    model = mujoco.MjModel.from_xml_path(str(mjcf))  # fail the build, not the first user

    all_hulls = [h for group in hull_groups for h in group]
    return {
        "id": spec.id,
        "build_version": BUILD_VERSION,
        "params": dataclasses.asdict(params),
        "coacd_version": importlib.metadata.version("coacd"),
        "mesh_sha256": _file_sha256(spec.mesh_path) if spec.mesh_path else None,
        "source_mesh": str(spec.mesh_path) if spec.mesh_path else None,
        "offset_m": offset.tolist(),
        "extents_m": (visual.bounds[1] - visual.bounds[0]).tolist(),
        "mass_kg": spec.mass_kg,
        "mujoco_body_mass_kg": float(model.body_mass[1]),
        "com_m": com.tolist(),
        "friction": list(spec.friction),
        "condim": spec.condim,
        "hull_count": len(all_hulls),
        "decomposition": next((d[1] for d in decomposed if d and d[1] != "coacd"), "coacd"),
        "hull_files": hull_files,
        "visual_faces": len(visual.faces),
        "fidelity": _fidelity(parts[0].mesh, hull_groups[0]),
        "seconds": {"load_clean": t_load, "coacd": t_coacd},
    }


def _built(
    spec: ObjectSpec, directory: Path, meta: dict[str, Any], from_cache: bool
) -> BuiltObject:
    return BuiltObject(
        spec=spec,
        directory=directory,
        visual_mesh=directory / "visual.obj",
        hulls=tuple(directory / f for f in meta["hull_files"]),
        mass_kg=spec.mass_kg,
        friction=spec.friction,
        meta=meta,
        mjcf_path=directory / "object.xml",
        from_cache=from_cache,
    )


def build_object(
    spec: ObjectSpec,
    cache: Path | None = None,
    params: BuildParams = BuildParams(),  # noqa: B008 (frozen dataclass: immutable default)
    progress: bool = False,
) -> BuiltObject:
    """Build (or fetch from the cache) the simulator assets of one object.

    cache: the cache root (default `assets.paths.cache_dir()`); the result is in
    `<cache>/<id>-<key[:12]>/`: visual.obj, hull_NNN.obj, object.xml, meta.json.
    progress: log the coacd step at INFO level (it can take tens of seconds).
    """
    root = cache_dir(cache)
    directory = root / f"{spec.id}-{cache_key(spec, params)[:12]}"
    meta_file = directory / "meta.json"
    if meta_file.is_file():
        return _built(spec, directory, json.loads(meta_file.read_text()), from_cache=True)
    if progress:
        _log.info("building %s (coacd threshold %g)", spec.id, params.threshold)
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{directory.name}-", dir=root))
    try:
        t0 = time.perf_counter()
        meta = _build_into(spec, params, tmp)
        meta["seconds"]["total"] = time.perf_counter() - t0
        (tmp / "meta.json").write_text(json.dumps(meta, indent=2) + "\n")
        try:
            os.rename(tmp, directory)
        except OSError:
            if not meta_file.is_file():  # not a concurrent build that finished first
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return _built(spec, directory, json.loads(meta_file.read_text()), from_cache=False)


def build_objects(
    specs: Sequence[ObjectSpec],
    cache: Path | None = None,
    params: BuildParams = BuildParams(),  # noqa: B008
    progress: bool = True,
) -> list[BuiltObject]:
    """Build several objects in order, with a tqdm bar (objects done / total)."""
    built: list[BuiltObject] = []
    with tqdm(specs, desc="building objects", unit="obj", disable=not progress) as bar:
        for spec in bar:
            bar.set_postfix_str(spec.id)
            built.append(build_object(spec, cache, params))
    return built


def load_visual_mesh(built: BuiltObject) -> trimesh.Trimesh:
    """The cleaned visual mesh in the object frame (meters)."""
    return load_mesh_file(built.visual_mesh)


def object_points(built: BuiltObject, n: int, rng: np.random.Generator) -> np.ndarray:
    """n points (n, 3) sampled uniformly by area on the visual surface, object frame (meters)."""
    return sample_surface(load_visual_mesh(built), n, rng)
