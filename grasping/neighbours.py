"""Vectorised neighbour queries returning flat (query, point) index pairs."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

# Pairs are screened and tested in chunks of about this many: the temporaries then stay in the
# CPU caches (2M pairs per chunk was 2x slower).
_PAIRS_PER_CHUNK = 100_000
_F32_SLACK_M = 1e-5


def ball_pairs(
    tree: cKDTree, queries: np.ndarray, radius_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """All (query index, tree index) pairs within radius_m, sorted by query index."""
    lists = tree.query_ball_point(queries, radius_m, workers=-1)
    counts = np.fromiter(map(len, lists), dtype=np.int64, count=len(lists))
    query = np.repeat(np.arange(len(lists)), counts)
    index = np.concatenate(lists).astype(np.int64) if counts.sum() else np.zeros(0, np.int64)
    return query, index


def box_pairs(
    points: np.ndarray, origins: np.ndarray, frames: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points inside an oriented box around each query, with their box-frame coordinates.

    origins (Q, 3), frames (Q, 3, 3) whose columns are the box axes, lo/hi (3,) the box bounds along
    those axes; put the box's thinnest side last. Returns (query (M,), point index (M,),
    coordinates (M, 3) in float64), sorted by query, then by point index.

    Candidate pairs are screened in float32 (with a little slack), then tested exactly in float64.
    The screen is dense (queries x points, in cache-sized chunks: for object-sized clouds faster
    than a ball query, because a box's reach covers much of the object), except that queries which
    share their thin axis (the hands of one GPD sample do) are screened together: one slab test per
    group instead of three dot products per query.
    """
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if len(points) == 0 or len(origins) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3))
    thin_axes, group = np.unique(frames[:, :, 2], axis=0, return_inverse=True)
    if 2 * len(thin_axes) <= len(origins):
        query, index = _screen_grouped(points, origins, frames, thin_axes, group, lo, hi)
    else:
        query, index = _screen_dense(points, origins, frames, lo, hi)
    return _exact(points, origins, frames, query, index, lo, hi)


def _screen_dense(
    points: np.ndarray, origins: np.ndarray, frames: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(query, point index) pairs that pass a float32 test of all three box sides."""
    pts32 = points.T.astype(np.float32)  # (3, N)
    lo32, hi32 = (lo - _F32_SLACK_M).astype(np.float32), (hi + _F32_SLACK_M).astype(np.float32)
    chunk = max(1, _PAIRS_PER_CHUNK // len(points))
    queries, indices = [], []
    for start in range(0, len(origins), chunk):
        axes = frames[start : start + chunk].transpose(0, 2, 1)  # (q, 3 box axes, xyz)
        offset = np.einsum("qkj,qj->qk", axes, origins[start : start + chunk]).astype(np.float32)
        axes32 = axes.astype(np.float32)
        inside = None
        for k in (2, 0, 1):  # thinnest side first: it rejects the most pairs
            c = _dot(axes32[:, k], pts32) - offset[:, k, None]
            ok = (c >= lo32[k]) & (c <= hi32[k])
            inside = ok if inside is None else inside & ok
        q, i = np.nonzero(inside)
        queries.append(q + start)
        indices.append(i)
    return np.concatenate(queries), np.concatenate(indices)


def _screen_grouped(
    points: np.ndarray,
    origins: np.ndarray,
    frames: np.ndarray,
    thin_axes: np.ndarray,
    group: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(query, point index) pairs of the points in the slab of the query's group: along the shared
    thin axis, within the union of the members' slabs (a float32 test with slack)."""
    n_groups = len(thin_axes)
    height = np.einsum("qj,qj->q", origins, thin_axes[group])  # origin along its thin axis
    slab_lo, slab_hi = np.full(n_groups, np.inf), np.full(n_groups, -np.inf)
    np.minimum.at(slab_lo, group, height)
    np.maximum.at(slab_hi, group, height)
    slab_lo = (slab_lo + lo[2] - _F32_SLACK_M).astype(np.float32)
    slab_hi = (slab_hi + hi[2] + _F32_SLACK_M).astype(np.float32)
    pts32, axes32 = points.T.astype(np.float32), thin_axes.astype(np.float32)
    chunk = max(1, _PAIRS_PER_CHUNK // len(points))
    groups, indices = [], []
    for start in range(0, n_groups, chunk):
        stop = start + chunk
        c = _dot(axes32[start:stop], pts32)
        g, i = np.nonzero((c >= slab_lo[start:stop, None]) & (c <= slab_hi[start:stop, None]))
        groups.append(g + start)
        indices.append(i)
    index = np.concatenate(indices)
    # Every query takes all pairs of its group (a group's pairs are contiguous, by point index).
    per_group = np.bincount(np.concatenate(groups), minlength=n_groups)
    first = np.cumsum(per_group) - per_group
    length = per_group[group]
    query = np.repeat(np.arange(len(origins)), length)
    within = np.arange(len(query)) - np.repeat(np.cumsum(length) - length, length)
    return query, index[np.repeat(first[group], length) + within]


def _dot(axes32: np.ndarray, pts32: np.ndarray) -> np.ndarray:
    """(q, N) dot products of axes (q, 3) with points (3, N), by broadcasting: a K = 3 BLAS
    product is slow when BLAS runs several threads."""
    a = axes32[:, :, None]
    return a[:, 0] * pts32[0] + a[:, 1] * pts32[1] + a[:, 2] * pts32[2]


def _exact(
    points: np.ndarray,
    origins: np.ndarray,
    frames: np.ndarray,
    query: np.ndarray,
    index: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The screened pairs (sorted by query) that are inside in float64, with their box
    coordinates (M, 3)."""
    points_t, origins_t = points.T.copy(), origins.T
    out_q, out_i, out_c = [], [], []
    for start in range(0, len(query), _PAIRS_PER_CHUNK):
        q, i = query[start : start + _PAIRS_PER_CHUNK], index[start : start + _PAIRS_PER_CHUNK]
        counts = np.bincount(q - q[0])
        per_query = slice(q[0], q[0] + len(counts))
        d = np.take(points_t, i, axis=1) - np.repeat(origins_t[:, per_query], counts, axis=1)
        coords = in_frames(d, frames[per_query], counts)
        inside = (coords[0] >= lo[0]) & (coords[0] <= hi[0])
        for k in (1, 2):
            inside &= (coords[k] >= lo[k]) & (coords[k] <= hi[k])
        out_q.append(q[inside])
        out_i.append(i[inside])
        out_c.append(coords[:, inside].T)
    if not out_q:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3))
    return np.concatenate(out_q), np.concatenate(out_i), np.concatenate(out_c)


def in_frames(vectors_t: np.ndarray, frames: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Coordinates (3, M) along the columns of frames (Q, 3, 3) of world vectors (3, M) (rows
    x, y, z), the first counts[0] vectors in frame 0, the next counts[1] in frame 1, and so on.

    Per-frame values are repeated (a copy of runs) rather than gathered, and the products are
    taken row by row: ~4x faster than an einsum over gathered (M, 3, 3) frames, same float64 sums.
    """
    f = np.repeat(frames.reshape(-1, 9).T, counts, axis=1)  # row 3 j + k: component j of axis k
    v = vectors_t
    return np.stack([v[0] * f[k] + v[1] * f[3 + k] + v[2] * f[6 + k] for k in range(3)])
