"""GPD grasp images, batched over candidates.

The points in a box of the hand frame (approach in [0, depth], binormal in [-width/2, width/2],
axis in [-height/2, height/2], origin at the hand base centre) are projected onto the three
hand-frame planes, each a size x size image:
  projection 0: viewed along the hand axis,  rows = approach, cols = binormal, depth = axis
  projection 1: viewed along the approach,   rows = axis,     cols = binormal, depth = approach
  projection 2: viewed along the binormal,   rows = approach, cols = axis,     depth = binormal
Per projection the 15-channel image has: the mean hand-frame normal (3 channels, mapped from [-1, 1]
to [0, 1]), a depth map (1 - normalised depth of the nearest point, 0 where empty) and the fraction
of the box's probe points that are occluded from the camera. The 3-channel image is the normals of
projection 0.
sparse_grasp_images gives the values of the occupied pixels only (what the detector's CNN path
densifies straight into its own layout and dtype); grasp_images the dense float32 array.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from grasping.candidates import HandCandidates, points_in_hand_box
from grasping.neighbours import in_frames
from grasping.preprocess import Cloud

# (row axis, col axis, depth axis) in hand coordinates (0 approach, 1 binormal, 2 axis).
_PROJECTIONS = ((0, 1, 2), (2, 1, 0), (0, 2, 1))
_CHANNELS_PER_PROJECTION = 5


@dataclass(frozen=True)
class ImageGeometry:
    """Grasp image box (m) and resolution (GPD defaults); occlusion probe count per candidate."""

    depth_m: float = 0.06
    width_m: float = 0.10
    height_m: float = 0.02
    size: int = 60
    occlusion_probes: int = 500

    @property
    def lo(self) -> np.ndarray:
        return np.array([0.0, -self.width_m / 2, -self.height_m / 2])

    @property
    def extent(self) -> np.ndarray:
        return np.array([self.depth_m, self.width_m, self.height_m])


class OcclusionMap:
    """Which world points are hidden behind the observed surface, as seen from the camera.

    The cloud is binned in a virtual pinhole image looking from the camera at the cloud centroid
    (angular bins of about 1.5 voxels at the median range); a point is occluded when it lies more
    than one voxel beyond the farthest observed point of its bin (the farthest, not the nearest, so
    that surfaces seen at grazing angles, whose ranges spread within a bin, do not hide themselves).
    """

    def __init__(self, points_world: np.ndarray, camera_pos_world: np.ndarray, voxel_m: float):
        self.camera = np.asarray(camera_pos_world, dtype=float).reshape(3)
        self.tolerance = voxel_m
        forward = points_world.mean(axis=0) - self.camera
        forward /= np.linalg.norm(forward)
        helper = np.eye(3)[np.argmin(np.abs(forward))]
        right = np.cross(forward, helper)
        right /= np.linalg.norm(right)
        self.rotation = np.stack([right, np.cross(forward, right), forward])  # rows: x, y, z
        xy, rng = self._project(points_world)
        self.bin_size = 1.5 * voxel_m / np.median(rng)
        self.origin = xy.min(axis=0)
        cells = np.floor((xy - self.origin) / self.bin_size).astype(np.int64)
        self.shape = tuple(cells.max(axis=0) + 1)
        self.farthest = np.full(self.shape, np.inf)
        observed = np.zeros(self.shape, dtype=bool)
        observed[cells[:, 0], cells[:, 1]] = True
        self.farthest[observed] = 0.0
        np.maximum.at(self.farthest, (cells[:, 0], cells[:, 1]), rng)

    def _project(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, y, z = np.einsum("ij,nj->in", self.rotation, points_world - self.camera)
        z_safe = np.maximum(z, 1e-9)
        return np.stack([x / z_safe, y / z_safe], axis=1), np.sqrt(x * x + y * y + z * z)

    def _occluded_camera_frame(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        z_safe = np.maximum(z, 1e-9)
        col = np.floor((x / z_safe - self.origin[0]) / self.bin_size)
        row = np.floor((y / z_safe - self.origin[1]) / self.bin_size)
        in_map = (z > 0) & (col >= 0) & (col < self.shape[0]) & (row >= 0) & (row < self.shape[1])
        flat = np.where(in_map, col * self.shape[1] + row, 0).astype(np.int64)
        farthest = np.where(in_map, self.farthest.reshape(-1)[flat], np.inf)
        return farthest < np.sqrt(x * x + y * y + z * z) - self.tolerance

    def occluded(self, points_world: np.ndarray) -> np.ndarray:
        """(N,) bool: True where the camera's line of sight is blocked by the observed cloud."""
        x, y, z = np.einsum("ij,nj->in", self.rotation, points_world - self.camera)
        return self._occluded_camera_frame(x, y, z)

    def occluded_in_hands(
        self, base_world: np.ndarray, frames_world: np.ndarray, points_hand: np.ndarray
    ) -> np.ndarray:
        """(C, P) bool: occlusion of hand-frame points (P, 3) placed in each of C hand frames."""
        rot = np.einsum("ij,cjk->cik", self.rotation, frames_world).astype(np.float32)
        shift = np.einsum("ij,cj->ci", self.rotation, base_world - self.camera).astype(np.float32)
        local = np.einsum("cik,pk->icp", rot, points_hand.astype(np.float32)) + shift.T[:, :, None]
        return self._occluded_camera_frame(local[0], local[1], local[2])


def _pixels(uvw: np.ndarray, geo: ImageGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Integer cell (M, 3) of each box coordinate on a size^3 grid, and normalised coords (M, 3)."""
    unit = np.clip((uvw - geo.lo) / geo.extent, 0.0, 1.0)
    return np.minimum((unit * geo.size).astype(np.int64), geo.size - 1), unit


@dataclass(frozen=True)
class PixelValues:
    """Channels [channel, channel + k) of some pixels: values (P, k) float32 at pixels (P,) int64,
    each pixel = (candidate * size + row) * size + col. Pixels are unique within one PixelValues."""

    pixel: np.ndarray
    channel: int
    values: np.ndarray


@dataclass(frozen=True)
class SparseGraspImages:
    """Grasp images (count, channels, size, size) as the values of their occupied pixels (the
    images are ~90% empty): a pixel / channel not listed in parts is 0 (a listed one may be 0 too,
    e.g. an unoccluded probe pixel). dense() gives the float32 array."""

    count: int
    channels: int
    size: int
    parts: tuple[PixelValues, ...]

    def dense(self) -> np.ndarray:
        """(count, channels, size, size) float32: a view of pixel-major (count, size, size,
        channels) memory, so torch.from_numpy(...) is a channels_last tensor without a copy."""
        pixels = np.zeros((self.count * self.size * self.size, self.channels), dtype=np.float32)
        for part in self.parts:
            pixels[part.pixel, part.channel : part.channel + part.values.shape[1]] = part.values
        return pixels.reshape(self.count, self.size, self.size, self.channels).transpose(0, 3, 1, 2)


def grasp_images(
    cloud: Cloud,
    cands: HandCandidates,
    occlusion: OcclusionMap | None,
    channels: int = 15,
    geometry: ImageGeometry = ImageGeometry(),
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Grasp images (C, channels, size, size) float32 for the hands in cands (sparse_grasp_images
    made dense: pixel-major memory, see SparseGraspImages.dense)."""
    return sparse_grasp_images(cloud, cands, occlusion, channels, geometry, rng).dense()


def sparse_grasp_images(
    cloud: Cloud,
    cands: HandCandidates,
    occlusion: OcclusionMap | None,
    channels: int = 15,
    geometry: ImageGeometry = ImageGeometry(),
    rng: np.random.Generator | None = None,
) -> SparseGraspImages:
    """The occupied pixels of the grasp images of the hands in cands (see grasp_images).

    occlusion and rng (which draws the occlusion probe points, the same hand-frame probes for every
    candidate) are needed for channels == 15 only.
    """
    if channels not in (3, 15):
        raise ValueError(f"channels must be 15 or 3 (GPD's two image types), got {channels}")
    if channels == 15 and (rng is None or occlusion is None):
        raise ValueError(
            "grasp_images: 15-channel images need an OcclusionMap and an rng (random probes)"
        )
    cand, index, uvw = points_in_hand_box(
        cloud.points_world, cands, geometry.lo, geometry.lo + geometry.extent
    )
    cell, unit = _pixels(uvw, geometry)
    counts = np.bincount(cand, minlength=len(cands))
    normals = in_frames(np.take(cloud.normals_world.T, index, axis=1), cands.frames_world, counts).T
    if channels == 3:
        part = _surface_pixels(cand, cell, unit, normals, _PROJECTIONS[0], geometry.size)
        values = part.values[:, :3]
        return SparseGraspImages(
            len(cands), 3, geometry.size, (PixelValues(part.pixel, 0, values),)
        )
    parts = []
    for p, projection in enumerate(_PROJECTIONS):
        part = _surface_pixels(cand, cell, unit, normals, projection, geometry.size)
        parts.append(PixelValues(part.pixel, p * _CHANNELS_PER_PROJECTION, part.values))
    assert rng is not None and occlusion is not None
    parts += _occlusion_pixels(cands, occlusion, geometry, rng)
    return SparseGraspImages(len(cands), 15, geometry.size, tuple(parts))


def _surface_pixels(
    cand: np.ndarray,
    cell: np.ndarray,
    unit: np.ndarray,
    normals: np.ndarray,
    projection: tuple[int, int, int],
    size: int,
) -> PixelValues:
    """Mean hand-frame normal (mapped to [0, 1]) and depth channel of one projection, per
    occupied pixel: values (P, 4) at channel 0."""
    r_ax, c_ax, d_ax = projection
    key = (cand * size + cell[:, r_ax]) * size + cell[:, c_ax]
    order = np.argsort(key)
    sorted_key = key[order]
    new_pixel = np.empty(len(key), dtype=bool)
    new_pixel[:1] = True
    np.not_equal(sorted_key[1:], sorted_key[:-1], out=new_pixel[1:])
    first = np.flatnonzero(new_pixel)
    inv = np.empty(len(key), dtype=np.int64)
    inv[order] = np.cumsum(new_pixel) - 1
    count = np.diff(first, append=len(key))
    values = np.empty((len(first), 4), dtype=np.float32)
    for k in range(3):
        # bincount adds in point order, so a pixel's mean does not depend on the other candidates.
        mean = np.bincount(inv, weights=normals[:, k], minlength=len(first)) / count
        values[:, k] = (mean + 1) / 2
    # Depth: 1 - normalised depth of the nearest point (max is exact in any order).
    values[:, 3] = np.maximum.reduceat(1.0 - unit[order, d_ax], first)
    return PixelValues(sorted_key[first], 0, values)


def _occlusion_pixels(
    cands: HandCandidates,
    occlusion: OcclusionMap,
    geo: ImageGeometry,
    rng: np.random.Generator,
) -> list[PixelValues]:
    """Channel 4 of each projection: the occluded fraction of the probe points per pixel.

    The probes are the same hand-frame points for every candidate, so each projection has the same
    few hundred probe pixels in every image: values (C * U, 1) over those U pixels per candidate.
    """
    probes = geo.lo + rng.random((geo.occlusion_probes, 3)) * geo.extent  # hand frame
    hidden = occlusion.occluded_in_hands(cands.base_world, cands.frames_world, probes)
    first_pixel = (np.arange(len(cands)) * (geo.size * geo.size))[:, None]
    parts = []
    for p, (pixels, order, starts, probe_count) in enumerate(_probe_pixels(probes.tobytes(), geo)):
        # Occluded probes per pixel and candidate: the probes sorted by pixel, summed per run.
        count = np.add.reduceat(hidden[:, order], starts, axis=1, dtype=np.int64)
        frac = (count / probe_count).astype(np.float32)
        parts.append(
            PixelValues(
                (first_pixel + pixels).reshape(-1),
                p * _CHANNELS_PER_PROJECTION + 4,
                frac.reshape(-1, 1),
            )
        )
    return parts


@functools.lru_cache(maxsize=8)
def _probe_pixels(probes_bytes: bytes, geo: ImageGeometry) -> list[tuple[np.ndarray, ...]]:
    """Per projection: the U pixels the probes fall in (sorted), the probes sorted by pixel (P,),
    where each pixel's run of probes starts (U,) and its probe count (U,). The same for every
    batch of a detection (the probes come from the seed), so it is computed once."""
    probes = np.frombuffer(probes_bytes).reshape(-1, 3)
    cell, _ = _pixels(probes, geo)
    out = []
    for r_ax, c_ax, _ in _PROJECTIONS:
        key = cell[:, r_ax] * geo.size + cell[:, c_ax]
        order = np.argsort(key, kind="stable")
        pixels, starts, probe_count = np.unique(key[order], return_index=True, return_counts=True)
        out.append((pixels, order, starts, probe_count))
    return out
