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

The per-pair and per-probe work runs in compiled loops (numba, no fastmath, numpy's error model)
that repeat the numpy formulation's float operations in the same order and precision (float64
for the surface channels, float32 for the occlusion probes), so the images are bit-identical to it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numba
import numpy as np

from grasping.candidates import HandCandidates, points_in_hand_box
from grasping.preprocess import Cloud

# De Bruijn sequence for the index of a word's lowest set bit: the lowest bit times it puts a
# distinct 6-bit pattern in the top bits (portable, unlike numba's internal cttz).
_DE_BRUIJN = np.uint64(0x03F79D71B4CB0A89)
_DE_BRUIJN_INDEX = np.argsort([((1 << bit) * int(_DE_BRUIJN) % 2**64) >> 58 for bit in range(64)])


@numba.njit(cache=True, inline="always")
def _lowest_set_bit(word: np.uint64) -> int:
    """Index of the lowest set bit of a nonzero uint64."""
    lowest = word & (~word + np.uint64(1))
    return _DE_BRUIJN_INDEX[(lowest * _DE_BRUIJN) >> np.uint64(58)]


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

    def _grid(self, dtype: type) -> tuple:
        """The map as kernel arguments; the range test runs in dtype (that of the coordinates)."""
        return (
            float(self.origin[0]),
            float(self.origin[1]),
            float(self.bin_size),
            int(self.shape[0]),
            int(self.shape[1]),
            self.farthest.reshape(-1),
            dtype(self.tolerance),
            dtype(1e-9),
        )

    def occluded(self, points_world: np.ndarray) -> np.ndarray:
        """(N,) bool: True where the camera's line of sight is blocked by the observed cloud."""
        x, y, z = np.einsum("ij,nj->in", self.rotation, points_world - self.camera)
        return _occluded_points(x, y, z, *self._grid(np.float64))

    def occluded_in_hands(
        self, base_world: np.ndarray, frames_world: np.ndarray, points_hand: np.ndarray
    ) -> np.ndarray:
        """(C, P) bool: occlusion of hand-frame points (P, 3) placed in each of C hand frames
        (camera-frame coordinates in float32, the range test too)."""
        rot = np.einsum("ij,cjk->cik", self.rotation, frames_world).astype(np.float32)
        shift = np.einsum("ij,cj->ci", self.rotation, base_world - self.camera).astype(np.float32)
        probes = np.ascontiguousarray(points_hand, dtype=np.float32)
        return _occluded_in_hands(rot, shift, probes, *self._grid(np.float32))


@numba.njit(cache=True, error_model="numpy")
def _bin_and_limit(x, y, z, origin_x, origin_y, bin_size, cols, rows, tolerance, z_min):
    """The map bin of the camera-frame point (x, y, z) (-1 outside the map), computed in
    float64, and the range beyond which an observed point hides it (in the type of x, y, z,
    tolerance and z_min). Branch-free: the point is hidden when farthest[bin] < limit."""
    z_safe = z if not z < z_min else z_min  # np.maximum: NaN stays NaN
    col = np.floor((x / z_safe - origin_x) / bin_size)
    row = np.floor((y / z_safe - origin_y) / bin_size)
    in_map = (z > 0) & (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
    return int(col) * rows + int(row) if in_map else -1, np.sqrt(x * x + y * y + z * z) - tolerance


@numba.njit(cache=True, error_model="numpy")
def _occluded_points(x, y, z, origin_x, origin_y, bin_size, cols, rows, farthest, tol, z_min):
    """Occlusion (N,) of camera-frame coordinate arrays (N,) (see _bin_and_limit)."""
    out = np.empty(len(x), dtype=np.bool_)
    for n in range(len(x)):
        b, limit = _bin_and_limit(
            x[n], y[n], z[n], origin_x, origin_y, bin_size, cols, rows, tol, z_min
        )
        out[n] = b >= 0 and farthest[b] < limit
    return out


@numba.njit(cache=True, error_model="numpy")
def _occluded_in_hands(
    rot, shift, probes, origin_x, origin_y, bin_size, cols, rows, far, tol, z_min
):
    """(C, P) occlusion of the probes (P, 3) in the camera frame rot[c] @ probe + shift[c], all
    float32, summed over the probe coordinates in order (as np.einsum does)."""
    n_probes = len(probes)
    out = np.empty((len(rot), n_probes), dtype=np.bool_)
    q0, q1, q2 = probes[:, 0].copy(), probes[:, 1].copy(), probes[:, 2].copy()
    bins, limit = np.empty(n_probes, dtype=np.int64), np.empty(n_probes, dtype=np.float32)
    for c in range(len(rot)):
        r, s = rot[c], shift[c]
        # The bins first, in a loop without branches; then the look-ups.
        for p in range(n_probes):
            x = r[0, 0] * q0[p] + r[0, 1] * q1[p] + r[0, 2] * q2[p] + s[0]
            y = r[1, 0] * q0[p] + r[1, 1] * q1[p] + r[1, 2] * q2[p] + s[1]
            z = r[2, 0] * q0[p] + r[2, 1] * q1[p] + r[2, 2] * q2[p] + s[2]
            bins[p], limit[p] = _bin_and_limit(
                x, y, z, origin_x, origin_y, bin_size, cols, rows, tol, z_min
            )
        for p in range(n_probes):
            out[c, p] = bins[p] >= 0 and far[bins[p]] < limit[p]
    return out


def _pixels(uvw: np.ndarray, geo: ImageGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Integer cell (M, 3) of each box coordinate on a size^3 grid, and normalised coords (M, 3)."""
    return _cells(np.ascontiguousarray(uvw, dtype=float), geo.lo, geo.extent, geo.size)


@numba.njit(cache=True, error_model="numpy")
def _cells(uvw, lo, extent, size):
    """_pixels: unit = clip((uvw - lo) / extent, 0, 1), cell = min(int(unit * size), size - 1).

    Over the flat coordinates in blocks of 16 points, with lo / extent repeated to the block, so
    that the loop vectorises (3x faster than a loop over points and axes)."""
    lo_block, extent_block = np.empty(48), np.empty(48)
    for j in range(48):
        lo_block[j], extent_block[j] = lo[j % 3], extent[j % 3]
    flat = uvw.reshape(-1)
    unit, cell = np.empty(len(flat)), np.empty(len(flat), dtype=np.int64)
    start = 0
    while start + 48 <= len(flat):
        _cells_block(flat, lo_block, extent_block, size, start, 48, unit, cell)
        start += 48
    _cells_block(flat, lo_block, extent_block, size, start, len(flat) - start, unit, cell)
    return cell.reshape(uvw.shape), unit.reshape(uvw.shape)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _cells_block(flat, lo_block, extent_block, size, start, count, unit, cell):
    """_cells of flat[start:start + count] (count <= 48, start a multiple of 3)."""
    for j in range(count):
        u = (flat[start + j] - lo_block[j]) / extent_block[j]
        u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
        unit[start + j] = u
        cell[start + j] = min(int(u * size), size - 1)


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
    normals_world = np.ascontiguousarray(cloud.normals_world, dtype=float)
    frames = np.ascontiguousarray(cands.frames_world, dtype=float)
    projections = _PROJECTIONS[:1] if channels == 3 else _PROJECTIONS
    pixel, values, n_pixels = _surface_pixels(
        cand, index, cell, unit, normals_world, frames, np.array(projections), geometry.size
    )
    if channels == 3:
        part = PixelValues(pixel[0, : n_pixels[0]], 0, values[0, : n_pixels[0], :3])
        return SparseGraspImages(len(cands), 3, geometry.size, (part,))
    parts = [
        PixelValues(pixel[p, :n], p * _CHANNELS_PER_PROJECTION, values[p, :n])
        for p, n in enumerate(n_pixels)
    ]
    assert rng is not None and occlusion is not None
    parts += _occlusion_pixels(cands, occlusion, geometry, rng)
    return SparseGraspImages(len(cands), 15, geometry.size, tuple(parts))


@numba.njit(cache=True, error_model="numpy")
def _surface_pixels(cand, index, cell, unit, normals_world, frames, projections, size):
    """Mean hand-frame normal (mapped to [0, 1]) and depth channel of each projection, per
    occupied pixel: for projection p, pixels pixel[p, :n[p]] (sorted) with values[p, :n[p]]
    (k, 4) float32. cand (M,) sorted, index (M,) the point of each pair, cell / unit (M, 3).

    A pixel's normal is summed in point order, then divided by its count (as np.bincount does),
    so it does not depend on the other candidates; the depth is 1 - the normalised depth of the
    nearest point. Per candidate and projection the sums go into size x size accumulators, and
    the occupied pixels are read back in order from a bitmap.
    """
    n_pairs = len(cand)
    normal = np.empty((n_pairs, 3))
    for m in range(n_pairs):
        f, v = frames[cand[m]], normals_world[index[m]]
        for k in range(3):
            normal[m, k] = v[0] * f[0, k] + v[1] * f[1, k] + v[2] * f[2, k]
    n_proj, area = len(projections), size * size
    pixel = np.empty((n_proj, n_pairs), dtype=np.int64)
    values = np.empty((n_proj, n_pairs, 4), dtype=np.float32)
    n_pixels = np.zeros(n_proj, dtype=np.int64)
    count, sums, depth = np.zeros(area, dtype=np.int64), np.empty((area, 3)), np.empty(area)
    occupied = np.zeros((area + 63) // 64, dtype=np.uint64)
    first = 0
    while first < n_pairs:
        c = cand[first]
        last = first
        while last < n_pairs and cand[last] == c:
            last += 1
        for p in range(n_proj):
            r_ax, c_ax, d_ax = projections[p, 0], projections[p, 1], projections[p, 2]
            for m in range(first, last):
                pix = cell[m, r_ax] * size + cell[m, c_ax]
                d = 1.0 - unit[m, d_ax]
                if count[pix] == 0:
                    occupied[pix >> 6] |= np.uint64(1) << np.uint64(pix & 63)
                    for k in range(3):
                        sums[pix, k] = 0.0 + normal[m, k]  # as a sum from 0 (-0.0 -> 0.0)
                    depth[pix] = d
                else:
                    for k in range(3):
                        sums[pix, k] += normal[m, k]
                    depth[pix] = max(depth[pix], d)
                count[pix] += 1
            n = n_pixels[p]
            for w in range(len(occupied)):
                word = occupied[w]
                occupied[w] = 0
                while word:
                    pix = w * 64 + _lowest_set_bit(word)
                    word &= word - np.uint64(1)
                    pixel[p, n] = c * area + pix
                    for k in range(3):
                        values[p, n, k] = np.float32((sums[pix, k] / count[pix] + 1) / 2)
                    values[p, n, 3] = np.float32(depth[pix])
                    count[pix] = 0
                    n += 1
            n_pixels[p] = n
        first = last
    return pixel, values, n_pixels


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
    pixels, slot, probe_count, n_used = _probe_pixels(probes.tobytes(), geo)
    pixel, frac = _hidden_fractions(hidden, pixels, slot, probe_count, n_used, geo.size)
    return [
        PixelValues(
            pixel[p, : len(cands) * n], p * _CHANNELS_PER_PROJECTION + 4, frac[p, : len(cands) * n]
        )
        for p, n in enumerate(n_used)
    ]


@numba.njit(cache=True, error_model="numpy")
def _hidden_fractions(hidden, pixels, slot, probe_count, n_used, size):
    """Per projection p of the three: the probe pixels of every candidate, pixel[p, :C * U]
    (candidate-major, U = n_used[p]), and the fraction of their probes that are hidden (C, P),
    frac[p, :C * U] (float32, a column). Probe j is in pixel pixels[p, slot[j, p]], which has
    probe_count[p, u] probes."""
    n_cands, width = len(hidden), pixels.shape[1]
    # fraction[k, h] = float32(h / k): the few values a pixel of k probes can take.
    most = probe_count.max()
    fraction = np.zeros((most + 1, most + 1), dtype=np.float32)
    for k in range(1, most + 1):
        for h in range(k + 1):
            fraction[k, h] = np.float32(h / k)
    pixel = np.empty((3, n_cands * width), dtype=np.int64)
    frac = np.empty((3, n_cands * width, 1), dtype=np.float32)
    count = np.empty((3, width), dtype=np.int32)
    for c in range(n_cands):
        count[:] = 0
        for j in range(hidden.shape[1]):
            h = np.int32(hidden[c, j])  # added, not branched on: hidden is unpredictable
            count[0, slot[j, 0]] += h
            count[1, slot[j, 1]] += h
            count[2, slot[j, 2]] += h
        for p in range(3):
            n = n_used[p]
            for u in range(n):
                pixel[p, c * n + u] = c * size * size + pixels[p, u]
                frac[p, c * n + u, 0] = fraction[probe_count[p, u], count[p, u]]
    return pixel, frac


@functools.lru_cache(maxsize=8)
def _probe_pixels(probes_bytes: bytes, geo: ImageGeometry) -> tuple[np.ndarray, ...]:
    """Per projection p (rows): the n_used[p] pixels the probes fall in, sorted (pixels, padded to
    the longest), the pixel of each probe as an index into those (slot (P, 3)) and each pixel's
    probe count (padded with 1). The same for every batch of a detection (the probes come from
    the seed), so it is computed once."""
    probes = np.frombuffer(probes_bytes).reshape(-1, 3)
    cell, _ = _pixels(probes, geo)
    unique = []
    for r_ax, c_ax, _ in _PROJECTIONS:
        key = cell[:, r_ax] * geo.size + cell[:, c_ax]
        unique.append(np.unique(key, return_inverse=True, return_counts=True))
    n_used = np.array([len(u[0]) for u in unique])
    pixels = np.zeros((len(unique), n_used.max()), dtype=np.int64)
    probe_count = np.ones((len(unique), n_used.max()), dtype=np.int64)
    for p, (used, _, count) in enumerate(unique):
        pixels[p, : len(used)], probe_count[p, : len(used)] = used, count
    slot = np.stack([u[1].reshape(-1) for u in unique], axis=1)
    return pixels, slot, probe_count, n_used
