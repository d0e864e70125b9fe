"""Synthetic box and cylinder clouds (world frame, metres) for tests, benchmarks and detector
sanity checks."""

from __future__ import annotations

import numpy as np

# A camera position that sees the +x, +y and top faces of a box at the origin.
DEFAULT_CAMERA_POS = np.array([0.45, 0.25, 0.45])
DEFAULT_CAMERA_POS.flags.writeable = False
# Outward face normals of an axis-aligned box, one row per face.
_FACE_NORMALS = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float
)


def _face_grid(center: np.ndarray, half: np.ndarray, face: int, spacing_m: float) -> np.ndarray:
    axis = face // 2
    u_axis, v_axis = [a for a in range(3) if a != axis]
    nu = max(int(np.ceil(2 * half[u_axis] / spacing_m)), 1) + 1
    nv = max(int(np.ceil(2 * half[v_axis] / spacing_m)), 1) + 1
    uu, vv = np.meshgrid(
        np.linspace(-half[u_axis], half[u_axis], nu), np.linspace(-half[v_axis], half[v_axis], nv)
    )
    pts = np.zeros((uu.size, 3))
    pts[:, u_axis] = uu.ravel()
    pts[:, v_axis] = vv.ravel()
    pts[:, axis] = _FACE_NORMALS[face, axis] * half[axis]
    return pts + center


def box_surface(
    size_m: tuple[float, float, float],
    center_world: np.ndarray,
    spacing_m: float = 0.002,
    camera_pos_world: np.ndarray | None = None,
    drop_bottom: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Grid samples of an axis-aligned box surface: (points_world (N, 3), outward normals (N, 3)).

    With camera_pos_world, only the faces that camera sees are kept (a single partial view of a
    convex box). drop_bottom removes the -z face (it rests on the table).
    """
    center = np.asarray(center_world, dtype=float)
    half = np.asarray(size_m, dtype=float) / 2
    points, normals = [], []
    for face in range(6):
        if drop_bottom and face == 5:
            continue
        face_center = center + _FACE_NORMALS[face] * half
        if camera_pos_world is not None and (
            np.dot(np.asarray(camera_pos_world) - face_center, _FACE_NORMALS[face]) <= 0
        ):
            continue
        pts = _face_grid(center, half, face, spacing_m)
        points.append(pts)
        normals.append(np.broadcast_to(_FACE_NORMALS[face], pts.shape))
    return np.concatenate(points), np.concatenate(normals).copy()


def partial_box_cloud(
    size_m: tuple[float, float, float] = (0.05, 0.12, 0.15),
    camera_pos_world: np.ndarray = DEFAULT_CAMERA_POS,
    spacing_m: float = 0.002,
    noise_m: float = 0.0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Points (N, 3) of a box standing on a table at z = 0, as seen from camera_pos_world."""
    center = np.array([0.0, 0.0, size_m[2] / 2])
    points, _ = box_surface(size_m, center, spacing_m, camera_pos_world)
    if noise_m > 0:
        if rng is None:
            raise ValueError("partial_box_cloud: pass rng when noise_m > 0")
        points = points + rng.normal(scale=noise_m, size=points.shape)
    return points


def cylinder_surface(
    radius_m: float, height_m: float, spacing_m: float = 0.002
) -> tuple[np.ndarray, np.ndarray]:
    """Samples of the side and the top of an upright cylinder standing on the table z = 0 at the
    origin, about spacing_m apart: (points_world (N, 3), outward normals (N, 3)). The whole
    surface (a complete cloud), without the bottom that rests on the table."""
    n_around = max(int(np.ceil(2 * np.pi * radius_m / spacing_m)), 3)
    phi = np.arange(n_around) * 2 * np.pi / n_around
    z = np.linspace(0.0, height_m, max(int(np.ceil(height_m / spacing_m)), 1) + 1)
    ring = np.column_stack([np.cos(phi), np.sin(phi), np.zeros(n_around)])
    side = np.concatenate([ring * radius_m + [0.0, 0.0, h] for h in z])
    radii = np.arange(spacing_m, radius_m, spacing_m)
    top = [np.array([[0.0, 0.0, height_m]])]
    for r in radii:
        k = max(int(np.ceil(2 * np.pi * r / spacing_m)), 3)
        a = np.arange(k) * 2 * np.pi / k
        top.append(np.column_stack([r * np.cos(a), r * np.sin(a), np.full(k, height_m)]))
    top_points = np.concatenate(top)
    points = np.concatenate([side, top_points])
    normals = np.concatenate(
        [np.tile(ring, (len(z), 1)), np.broadcast_to([0.0, 0.0, 1.0], top_points.shape)]
    )
    return points, normals
