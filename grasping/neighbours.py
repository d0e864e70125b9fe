"""Neighbour queries returning flat (query, point) index pairs."""

from __future__ import annotations

import numba
import numpy as np
from scipy.spatial import cKDTree

_F32_SLACK_M = 1e-5


def ball_pairs(
    tree: cKDTree, queries: np.ndarray, radius_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """All (query index, tree index) pairs within radius_m, sorted by query index."""
    # One thread: the benchmark runs one detection per core (threads here would oversubscribe).
    lists = tree.query_ball_point(queries, radius_m, workers=1)
    counts = np.fromiter(map(len, lists), dtype=np.int64, count=len(lists))
    query = np.repeat(np.arange(len(lists)), counts)
    index = np.concatenate(lists).astype(np.int64) if counts.sum() else np.zeros(0, np.int64)
    return query, index


def box_pairs(
    points: np.ndarray, origins: np.ndarray, frames: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points inside an oriented box around each query, with their box-frame coordinates.

    points (N, 3), origins (Q, 3), frames (Q, 3, 3) whose columns are the box axes, lo/hi (3,) the
    box bounds along those axes (all float64; put the box's thinnest side last). Returns (query
    (M,), point index (M,), coordinates (M, 3) in float64), sorted by query, then by point index.
    A point is inside when lo <= (point - origin) @ frame <= hi, the coordinate k summed as
    d0 * f0k + d1 * f1k + d2 * f2k in float64.

    Candidate pairs are screened in float32 (with a little slack), then tested exactly in float64
    (compiled loops over queries x points: for object-sized clouds faster than a ball query,
    because a box's reach covers much of the object). Queries that share their thin axis (the
    hands of one GPD sample do) are screened together: one slab test per group instead of three
    dot products per query.
    """
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if len(points) == 0 or len(origins) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3))
    return _box_pairs(
        np.ascontiguousarray(points, dtype=float),
        np.ascontiguousarray(origins, dtype=float),
        np.ascontiguousarray(frames, dtype=float),
        lo,
        hi,
        _F32_SLACK_M,
    )


@numba.njit(cache=True, error_model="numpy")
def _box_pairs(points, origins, frames, lo, hi, slack):
    """box_pairs: the grouped screen when there are at most half as many thin axes as queries."""
    points32 = points.T.astype(np.float32)  # (3, N)
    group, n_groups = _thin_axis_groups(frames)
    if 2 * n_groups <= len(origins):
        return _grouped_pairs(points, points32, origins, frames, group, n_groups, lo, hi, slack)
    return _dense_pairs(points, points32, origins, frames, lo, hi, slack)


@numba.njit(cache=True, error_model="numpy")
def _thin_axis_groups(frames):
    """Group of each query (Q,) by equal thin axes frames[:, :, 2] (compared as floats, as
    np.unique does), numbered by first appearance, and the number of groups."""
    n_queries = len(frames)
    group, first = np.empty(n_queries, np.int64), np.empty(n_queries, np.int64)
    n_groups = 0
    for q in range(n_queries):
        a = frames[q, :, 2]
        g = n_groups - 1  # the previous query's group first: a sample's hands are contiguous
        while g >= 0:
            b = frames[first[g], :, 2]
            if a[0] == b[0] and a[1] == b[1] and a[2] == b[2]:
                break
            g -= 1
        if g < 0:
            g, first[n_groups] = n_groups, q
            n_groups += 1
        group[q] = g
    return group, n_groups


@numba.njit(cache=True, error_model="numpy")
def _exact(points, origin, frame, lo, hi, screened, n_screened, index_out, coords_out):
    """The first n_screened points of screened that are inside the box in float64: writes their
    indices and box coordinates to index_out / coords_out and returns how many."""
    m = 0
    for s in range(n_screened):
        i = screened[s]
        d0, d1, d2 = points[i, 0] - origin[0], points[i, 1] - origin[1], points[i, 2] - origin[2]
        inside = True
        for k in range(3):
            c = d0 * frame[0, k] + d1 * frame[1, k] + d2 * frame[2, k]
            coords_out[m, k] = c
            inside &= (c >= lo[k]) & (c <= hi[k])
        index_out[m] = i
        m += inside  # no branch: a screened point is inside about one time in three
    return m


@numba.njit(cache=True, error_model="numpy")
def _pair_buffers(n):
    """Empty (query or point index (n,), point index (n,), coordinates (n, 3)) buffers."""
    return np.empty(n, np.int64), np.empty(n, np.int64), np.empty((n, 3))


@numba.njit(cache=True, error_model="numpy")
def _append(query_out, index_out, coords_out, n, q, index, coords, m):
    """Append m pairs of query q (doubling the buffers when full); returns buffers and count."""
    if n + m > len(query_out):
        query_new, index_new, coords_new = _pair_buffers(max(2 * len(query_out), n + m))
        query_new[:n], index_new[:n], coords_new[:n] = query_out[:n], index_out[:n], coords_out[:n]
        query_out, index_out, coords_out = query_new, index_new, coords_new
    query_out[n : n + m] = q
    index_out[n : n + m] = index[:m]
    coords_out[n : n + m] = coords[:m]
    return query_out, index_out, coords_out, n + m


@numba.njit(cache=True, error_model="numpy")
def _dense_pairs(points, points32, origins, frames, lo, hi, slack):
    """box_pairs with every query screened on its own: three float32 side tests per pair, of
    coordinate k = axis_k . point - axis_k . origin (the axes and offsets rounded to float32)."""
    n_points = len(points)
    lo32, hi32 = (lo - slack).astype(np.float32), (hi + slack).astype(np.float32)
    x, y, z = points32[0], points32[1], points32[2]
    screened, index, coords = _pair_buffers(n_points)
    query_out, index_out, coords_out = _pair_buffers(n_points)
    n = 0
    for q in range(len(origins)):
        f, o = frames[q], origins[q]
        a = f.T.astype(np.float32)  # rows: box axes
        offset = np.empty(3, np.float32)
        for k in range(3):
            offset[k] = np.float32(f[0, k] * o[0] + f[1, k] * o[1] + f[2, k] * o[2])
        ns = 0
        for i in range(n_points):
            # Thinnest side first: it rejects the most pairs.
            c = a[2, 0] * x[i] + a[2, 1] * y[i] + a[2, 2] * z[i] - offset[2]
            if not (c >= lo32[2] and c <= hi32[2]):
                continue
            c = a[0, 0] * x[i] + a[0, 1] * y[i] + a[0, 2] * z[i] - offset[0]
            if not (c >= lo32[0] and c <= hi32[0]):
                continue
            c = a[1, 0] * x[i] + a[1, 1] * y[i] + a[1, 2] * z[i] - offset[1]
            if c >= lo32[1] and c <= hi32[1]:
                screened[ns] = i
                ns += 1
        m = _exact(points, o, f, lo, hi, screened, ns, index, coords)
        query_out, index_out, coords_out, n = _append(
            query_out, index_out, coords_out, n, q, index, coords, m
        )
    return query_out[:n].copy(), index_out[:n].copy(), coords_out[:n].copy()


@numba.njit(cache=True, error_model="numpy")
def _grouped_pairs(points, points32, origins, frames, group, n_groups, lo, hi, slack):
    """box_pairs with the queries screened per group: the points (float32) within the union of
    the members' slabs along their shared thin axis (with slack), then each member's exact test."""
    n_points = len(points)
    x, y, z = points32[0], points32[1], points32[2]
    slab_lo, slab_hi = np.full(n_groups, np.inf), np.full(n_groups, -np.inf)
    axis = np.empty((n_groups, 3))
    for q in range(len(origins)):
        g = group[q]
        axis[g] = frames[q, :, 2]
        height = (
            origins[q, 0] * axis[g, 0] + origins[q, 1] * axis[g, 1] + origins[q, 2] * axis[g, 2]
        )
        slab_lo[g], slab_hi[g] = min(slab_lo[g], height), max(slab_hi[g], height)
    # The screened points of each group, in point order (CSR: members[start[g]:start[g + 1]]).
    members, start = np.empty(n_points, np.int64), np.zeros(n_groups + 1, np.int64)
    for g in range(n_groups):
        a = axis[g].astype(np.float32)
        low, high = np.float32(slab_lo[g] + lo[2] - slack), np.float32(slab_hi[g] + hi[2] + slack)
        ns = start[g]
        if ns + n_points > len(members):
            grown = np.empty(max(2 * len(members), ns + n_points), np.int64)
            grown[:ns] = members[:ns]
            members = grown
        for i in range(n_points):
            c = a[0] * x[i] + a[1] * y[i] + a[2] * z[i]
            members[ns] = i
            ns += (c >= low) & (c <= high)  # no branch
        start[g + 1] = ns
    _, index, coords = _pair_buffers(n_points)
    query_out, index_out, coords_out = _pair_buffers(n_points)
    n = 0
    for q in range(len(origins)):
        g = group[q]
        screened = members[start[g] : start[g + 1]]
        m = _exact(points, origins[q], frames[q], lo, hi, screened, len(screened), index, coords)
        query_out, index_out, coords_out, n = _append(
            query_out, index_out, coords_out, n, q, index, coords, m
        )
    return query_out[:n].copy(), index_out[:n].copy(), coords_out[:n].copy()
