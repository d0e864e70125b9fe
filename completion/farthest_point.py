"""Exact farthest point sampling (FPS) of one cloud in numpy, fast on CPU for large clouds.

`farthest_point_indices(points, n_samples, first)` returns exactly the indices of the textbook loop

    nearest = +inf (N,); current = first
    repeat n_samples times: record current; nearest = min(nearest, |p - p_current|^2);
                            current = the lowest index of max(nearest)

with |p - c|^2 evaluated as ((px - cx)^2 + (py - cy)^2) + (pz - cz)^2 in the points' dtype, which
is what the torch loop of `completion.pointops` computes. Data made before (the training shards)
therefore keeps its indices; tests compare both bit for bit, duplicate points included (once every
distinct point is taken, `nearest` is 0 everywhere and the loop repeats index 0).

Small jobs run that loop with preallocated buffers. Large ones (at least TILED_MIN_SAMPLES picks and
N * n_samples > PLAIN_MAX_WORK; a speed choice only) run an equivalent that skips work which cannot
change any value:

- tiles: the points in Morton order, cut into tiles of about TILE_POINTS, each with a bounding box
  and sphere (float64, the sphere inflated) and the maximum of `nearest` over its points;
- rounds: the CANDIDATES points with the largest `nearest` are updated exactly with every new pick
  (a candidate x candidate distance matrix); tau, the largest value outside them, bounds all other
  points (values only decrease), so while the best candidate exceeds tau it is the next pick, and
  the lowest index among equal candidates is the lowest index overall (candidates are searched in
  the tiles whose maximum is among the CANDIDATES + 1 largest only);
- update: at the end of a round its picks update `nearest` in the tiles they can reach. A pick made
  when max(nearest) was v cannot lower a point farther than sqrt(v), nor a point of tile t farther
  than sqrt(max of t); a tile is skipped only when its sphere or box is beyond that radius with a
  margin (MARGIN relative plus an absolute term) far above the rounding error of either side, so
  skipped points provably keep their values and the updated ones get the same min as the loop.
The first DENSE_STEPS picks run densely (early rounds would pick one or two points each).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Where the tiled variant is faster on a 2-core CPU (measured: 10k -> 2048 points 30 vs 50 ms).
PLAIN_MAX_WORK = 4_000_000
TILED_MIN_SAMPLES = 1024
TILE_POINTS = 32
CANDIDATES = 128
DENSE_STEPS = 32
MARGIN = 1e-5  # relative slack of the skip test: >> float32 rounding (~1e-6 of a squared distance)


def farthest_point_indices(points: np.ndarray, n_samples: int, first: int) -> np.ndarray:
    """Indices (n_samples,) int64 of the FPS of points (N, 3) float32 or float64 (any units)
    starting at index `first`; identical to the textbook loop in the module docstring."""
    if points.ndim != 2 or points.shape[1] != 3 or points.dtype not in (np.float32, np.float64):
        raise ValueError(
            f"points must be float32/float64 (N, 3), got {points.dtype} {points.shape}"
        )
    n = len(points)
    if not 0 < n_samples <= n:
        raise ValueError(f"cannot sample {n_samples} points from a cloud of {n}")
    if not 0 <= first < n:
        raise ValueError(f"start index {first} is outside the cloud of {n} points")
    if n_samples >= TILED_MIN_SAMPLES and n * n_samples > PLAIN_MAX_WORK and n > CANDIDATES:
        return tiled_indices(points, n_samples, first)
    return plain_indices(points, n_samples, first)


def plain_indices(points: np.ndarray, n_samples: int, first: int) -> np.ndarray:
    """The textbook loop itself, in numpy with preallocated buffers (O(N) work per pick)."""
    x, y, z = np.ascontiguousarray(points.T)
    nearest = np.full(len(points), np.inf, dtype=points.dtype)
    d = np.empty_like(nearest)
    t = np.empty_like(nearest)
    out = np.empty(n_samples, dtype=np.int64)
    current = first
    for i in range(n_samples):
        out[i] = current
        np.subtract(x, x[current], out=d)
        np.multiply(d, d, out=d)
        np.subtract(y, y[current], out=t)
        np.multiply(t, t, out=t)
        np.add(d, t, out=d)
        np.subtract(z, z[current], out=t)
        np.multiply(t, t, out=t)
        np.add(d, t, out=d)
        np.minimum(nearest, d, out=nearest)
        current = int(nearest.argmax())
    return out


def _sq_dist(xyz: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """((x - cx)^2 + (y - cy)^2) + (z - cz)^2 with xyz (3, ...) and centre broadcastable to it,
    in xyz's dtype: the loop's exact arithmetic, vectorised over any shape."""
    diff = xyz - centre
    diff *= diff
    out = diff[0]
    out += diff[1]
    out += diff[2]
    return out


@dataclass
class _Tiles:
    """The cloud in tiles: xyz (3, T, S) in the points' dtype, index (T, S) into the cloud, valid
    (T, S) (padding slots repeat a point of their tile and never count), and float64 bounds in the
    frame `points - origin`: boxes lo, hi (T, 3) and spheres centre (T, 3), radius (T,)."""

    xyz: np.ndarray
    index: np.ndarray
    valid: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    centre: np.ndarray
    radius: np.ndarray


def _morton_order(p64: np.ndarray) -> np.ndarray:
    """Permutation of p64 (N, 3) sorting it along a 3-D Morton curve at 10 bits per axis."""
    extent = float((p64.max(0) - p64.min(0)).max())
    q = ((p64 - p64.min(0)) * (1023.0 / max(extent, 1e-300))).astype(np.int64).clip(0, 1023)
    code = np.zeros(len(p64), dtype=np.int64)
    for axis in range(3):
        v = q[:, axis]
        v = (v | (v << 16)) & 0x030000FF
        v = (v | (v << 8)) & 0x0300F00F
        v = (v | (v << 4)) & 0x030C30C3
        v = (v | (v << 2)) & 0x09249249
        code |= v << axis
    return np.argsort(code, kind="stable")


def _make_tiles(points: np.ndarray, p64: np.ndarray) -> _Tiles:
    n = len(points)
    n_tiles = -(-n // TILE_POINTS)
    size = -(-n // n_tiles)
    # Consecutive Morton runs of `size` or `size - 1` points: at most one padding slot per tile.
    full = n - n_tiles * (size - 1)
    pos = np.arange(n)
    rest = np.maximum(pos - full * size, 0)
    tile = np.where(pos < full * size, pos // size, full + rest // max(size - 1, 1))
    slot = np.where(pos < full * size, pos % size, rest % max(size - 1, 1))
    index = np.zeros((n_tiles, size), dtype=np.int64)
    valid = np.zeros((n_tiles, size), dtype=bool)
    index[tile, slot] = _morton_order(p64)
    valid[tile, slot] = True
    index[~valid] = index[:, 0].repeat(size).reshape(n_tiles, size)[~valid]
    tp = p64[index]  # T, S, 3
    inside = valid[..., None]
    lo, hi = np.where(inside, tp, np.inf).min(1), np.where(inside, tp, -np.inf).max(1)
    centre = (lo + hi) / 2
    r2 = np.where(valid, ((tp - centre[:, None]) ** 2).sum(-1), 0.0).max(1)
    return _Tiles(
        xyz=np.ascontiguousarray(points[index].transpose(2, 0, 1)),
        index=index,
        valid=valid,
        lo=lo,
        hi=hi,
        centre=centre,
        radius=np.sqrt(r2) * (1 + 1e-9),
    )


def tiled_indices(points: np.ndarray, n_samples: int, first: int) -> np.ndarray:
    """The tiled equivalent of `plain_indices` (module docstring); needs N > CANDIDATES."""
    if len(points) <= CANDIDATES:
        raise ValueError(f"the tiled FPS needs more than {CANDIDATES} points, got {len(points)}")
    p64 = points.astype(np.float64)
    p64 -= (p64.min(0) + p64.max(0)) / 2
    tiles = _make_tiles(points, p64)
    # Absolute slack of the sphere test: far above float64 rounding of |c|^2 + |t|^2 - 2 c.t.
    abs_slack = 1e-9 * float((p64**2).sum(1).max()) + float(np.finfo(points.dtype).smallest_normal)
    nearest = np.where(tiles.valid, np.inf, -np.inf).astype(points.dtype)
    flat_near, flat_index = nearest.reshape(-1), tiles.index.reshape(-1)
    out = np.empty(n_samples, dtype=np.int64)
    current, count = first, 0
    while count < min(DENSE_STEPS, n_samples):
        out[count] = current
        count += 1
        np.minimum(nearest, _sq_dist(tiles.xyz, points[current][:, None, None]), out=nearest)
        current = _lowest_argmax(flat_near, flat_index)
    tile_max = nearest.max(1)
    while count < n_samples:
        picks = _round(points, _candidates(nearest, tiles.index, tile_max, CANDIDATES), out, count)
        if not picks:
            picks = [(_lowest_argmax(flat_near, flat_index), float(flat_near.max()))]
            out[count] = picks[0][0]
        count += len(picks)
        if count < n_samples:
            index, bound = (np.asarray(v) for v in zip(*picks, strict=True))
            _update(tiles, p64, nearest, tile_max, points, index, bound, abs_slack)
    return out


def _lowest_argmax(values: np.ndarray, index: np.ndarray) -> int:
    """The lowest `index` among the entries where `values` is maximal."""
    return int(index[values == values.max()].min())


def _candidates(
    nearest: np.ndarray, index: np.ndarray, tile_max: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray, float]:
    """(cloud indices ascending, their `nearest`) of the k largest values, and tau = the (k+1)-th
    largest value. Only tiles whose maximum reaches the (k+1)-th largest tile maximum can hold
    them (their k+1 maxima are k+1 values at least that large), so only those are searched."""
    n_tiles = len(tile_max)
    if k + 1 < n_tiles:
        floor = np.partition(tile_max, n_tiles - k - 1)[n_tiles - k - 1]
        top = np.flatnonzero(tile_max >= floor)
        near, idx = nearest[top].reshape(-1), index[top].reshape(-1)
    else:
        near, idx = nearest.reshape(-1), index.reshape(-1)
    size = len(near)
    part = np.argpartition(near, (size - k - 1, size - k))
    cand = part[size - k :]
    order = np.argsort(idx[cand])
    return idx[cand][order], near[cand][order], near[part[size - k - 1]]


def _round(
    points: np.ndarray,
    candidates: tuple[np.ndarray, np.ndarray, float],
    out: np.ndarray,
    count: int,
) -> list[tuple[int, float]]:
    """Picks from the candidates while they provably hold the maximum of `nearest`; writes them to
    out[count:] and returns [(cloud index, the value of `nearest` at the pick = the maximum then)].
    Empty when the candidates cannot decide (a tie with tau)."""
    cand_index, values, tau = candidates
    xyz = points[cand_index].T
    dist = _sq_dist(xyz[:, None, :], xyz[:, :, None])
    picks: list[tuple[int, float]] = []
    while count + len(picks) < len(out):
        j = int(values.argmax())
        if not values[j] > tau:
            break
        picks.append((int(cand_index[j]), float(values[j])))
        np.minimum(values, dist[j], out=values)
    out[count : count + len(picks)] = [i for i, _ in picks]
    return picks


def _update(
    tiles: _Tiles,
    p64: np.ndarray,
    nearest: np.ndarray,
    tile_max: np.ndarray,
    points: np.ndarray,
    picks: np.ndarray,
    bounds: np.ndarray,
    abs_slack: float,
) -> None:
    """nearest (T, S) = min(nearest, distance to each pick) wherever that can change a value;
    tile_max follows. A (tile, pick) pair is computed when the pick is within reach of the tile's
    sphere (one matrix product for all pairs) and of its box."""
    c64 = p64[picks]
    # Floor: squared distances above it keep full relative precision even in float32.
    info = np.finfo(points.dtype)
    floor = float(info.smallest_normal / info.eps)
    reach2_pick = bounds / (1 - MARGIN) + floor
    reach2_tile = tile_max.astype(np.float64) / (1 - MARGIN) + floor
    sq = tiles.centre @ (-2.0 * c64.T)
    sq += (tiles.centre**2).sum(1)[:, None]
    sq += (c64**2).sum(1)
    reach = np.sqrt(np.minimum(reach2_tile[:, None], reach2_pick))
    reach += tiles.radius[:, None]
    reach *= reach
    reach += abs_slack
    ti, ci = np.nonzero(sq <= reach)  # sorted by tile
    gap = np.maximum(tiles.lo[ti] - c64[ci], c64[ci] - tiles.hi[ti])
    np.maximum(gap, 0.0, out=gap)
    box = np.einsum("ij,ij->i", gap, gap)
    keep = box <= np.minimum(reach2_tile[ti], reach2_pick[ci]) * (1 + 1e-9) + abs_slack
    ti, ci = ti[keep], ci[keep]
    if ti.size == 0:
        return
    d = _sq_dist(tiles.xyz[:, ti], points[picks][ci].T[:, :, None])
    starts = np.flatnonzero(np.r_[True, ti[1:] != ti[:-1]])
    hit = ti[starts]
    block = nearest[hit]
    np.minimum(block, np.minimum.reduceat(d, starts, axis=0), out=block)
    nearest[hit] = block
    tile_max[hit] = block.max(1)
