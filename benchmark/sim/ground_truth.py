"""The object's true surface in its current (settled) pose: what oracles see, and what completions
are scored against.

Two surfaces exist in the simulator. "visual" is the cleaned visual mesh, the shape the camera
renders and the completion network is trained to predict. "hulls" is the union of the collision
hulls, the shape the physics touches (refined onto the mesh: p99 within ~3 mm of it,
assets/ycb/BUILD_REPORT.md; faces buried inside other hulls are part of it): the hull oracle
method and the scripted grasps (execution.scripted_grasps) sample it; the grasp classifier's
labels use "visual"."""

from __future__ import annotations

from typing import Literal

import mujoco
import numpy as np
import trimesh

from assets.ycb.mesh import concatenate_meshes, sample_surface_faces
from benchmark.sim.scene import Scene

Surface = Literal["visual", "hulls"]
SURFACES: tuple[Surface, ...] = ("visual", "hulls")


def _geom_mesh(model: mujoco.MjModel, g: int) -> trimesh.Trimesh:
    """A geom's shape as a mesh in its own geom frame (m)."""
    kind, size = model.geom_type[g], model.geom_size[g]
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        m = model.geom_dataid[g]
        v0, nv = model.mesh_vertadr[m], model.mesh_vertnum[m]
        f0, nf = model.mesh_faceadr[m], model.mesh_facenum[m]
        return trimesh.Trimesh(model.mesh_vert[v0 : v0 + nv], model.mesh_face[f0 : f0 + nf])
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return trimesh.creation.box(extents=2.0 * size)
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2.0 * size[1], sections=48)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=3, radius=size[0])
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(height=2.0 * size[1], radius=size[0])
    raise ValueError(f"geom {g} has type {kind}: use a mesh, box, cylinder, sphere or capsule")


def surface_geoms(scene: Scene, surface: Surface) -> list[int]:
    """The object's geoms that make up `surface` (the colliding ones for "hulls", the others for
    "visual"; an object given as bare collision geoms has no visual ones)."""
    if surface not in SURFACES:
        raise ValueError(f"surface must be one of {SURFACES}, got {surface!r}")
    model = scene.model
    return [
        int(g)
        for g in scene.object_geom_ids
        if bool(model.geom_contype[g] or model.geom_conaffinity[g]) == (surface == "hulls")
    ]


def object_surface_mesh(scene: Scene, surface: Surface) -> trimesh.Trimesh:
    """The object's `surface` as one mesh in the world frame (m), in the current pose."""
    model, data = scene.model, scene.data
    meshes = []
    for g in surface_geoms(scene, surface):
        mesh = _geom_mesh(model, g)
        if surface == "hulls":
            mesh.fix_normals()  # consistent winding, normals pointing out of the closed hull
        T = np.eye(4)
        T[:3, :3] = data.geom_xmat[g].reshape(3, 3)
        T[:3, 3] = data.geom_xpos[g]
        meshes.append(mesh.apply_transform(T))
    if not meshes:
        raise ValueError(f"the object has no {surface} geoms")
    return concatenate_meshes(meshes)


def object_surface_points(
    scene: Scene, n: int, rng: np.random.Generator, surface: Surface
) -> tuple[np.ndarray, np.ndarray]:
    """n points (n, 3) uniformly by area on the object's `surface` and their unit face normals
    (n, 3; outward for "hulls", the scan's winding for "visual"), world frame (m), current pose."""
    mesh = object_surface_mesh(scene, surface)
    points, face = sample_surface_faces(mesh, n, rng)
    return points, mesh.face_normals[face]
