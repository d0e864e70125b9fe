"""Compiled (numba) kernels of the GPD hand search in grasping/candidates.py.

They do, point by point, the float64 operations of GPD's search in the order the vectorised numpy
version did (per formula, without fast-math, so without FMA contraction): the results are
bit-identical to it. Only minima and maxima are taken in another order, which cannot change them
(a tie of -0.0 and 0.0 only ever reaches comparisons and sums with nonzero terms).
numba caches the machine code in grasping/__pycache__ (`cache=True`): the first call in a fresh
environment compiles for several seconds, later processes load it.
"""

from __future__ import annotations

import numba
import numpy as np

# Cells of the table that narrows the search for a point's bin along the binormal.
_BIN_CELLS = 1024


@numba.njit(cache=True)
def normal_moments(
    query: np.ndarray, index: np.ndarray, normals: np.ndarray, n_queries: int
) -> np.ndarray:
    """(Q, 9) sums of n n^T (row-major) over the normals[index] of each query's (query, index)
    pairs, added in pair order as np.bincount(query, weights) does."""
    m = np.zeros((n_queries, 9))
    for k in range(len(query)):
        q, i = query[k], index[k]
        for a in range(3):
            for b in range(3):
                m[q, 3 * a + b] += normals[i, a] * normals[i, b]
    return m


@numba.njit(cache=True)
def _reach_points(
    points_t: np.ndarray,
    centre: np.ndarray,
    axes: np.ndarray,
    half: np.ndarray,
    reach2: float,
    w: np.ndarray,
    slab: np.ndarray,
    rn: np.ndarray,
    rb: np.ndarray,
) -> int:
    """Store in rn, rb the (normal, binormal) coordinates (m) of the points (points_t (3, N), world)
    in the box |coordinate along axes[k]| <= half[k] around centre that lie in the disc
    rn^2 + rb^2 <= reach2; returns how many. axes (3, 3): rows normal, binormal, hand axis.
    w (N,), slab (N,): scratch (coordinates along the hand axis, the points in its slab)."""
    x, y, z = points_t[0], points_t[1], points_t[2]
    cx, cy, cz = centre[0], centre[1], centre[2]
    ax, ay, az = axes[2, 0], axes[2, 1], axes[2, 2]
    for i in range(len(w)):  # the thin side first, all points at once (SIMD): it rejects most
        w[i] = (x[i] - cx) * ax + (y[i] - cy) * ay + (z[i] - cz) * az
    n_slab = 0
    for i in range(len(w)):  # branch-free compaction of the points in the slab
        slab[n_slab] = i
        n_slab += (w[i] >= -half[2]) & (w[i] <= half[2])
    count = 0
    for j in range(n_slab):
        i = slab[j]
        d0, d1, d2 = x[i] - cx, y[i] - cy, z[i] - cz
        n = d0 * axes[0, 0] + d1 * axes[0, 1] + d2 * axes[0, 2]
        b = d0 * axes[1, 0] + d1 * axes[1, 1] + d2 * axes[1, 2]
        if n < -half[0] or n > half[0] or b < -half[1] or b > half[1] or n * n + b * b > reach2:
            continue
        rn[count] = n
        rb[count] = b
        count += 1
    return count


@numba.njit(cache=True)
def _bin_windows(edges: np.ndarray) -> tuple:
    """A table for `_bin_in_window`: (first edge of each cell's window, window length W, cells per
    m, edges padded with W infinities). Cell c covers [e0 + c h, e0 + (c + 1) h) with
    h = (edges[-1] - e0) / _BIN_CELLS; its window holds the edges up to one cell either side, so a
    value that rounding puts into a neighbouring cell is still decided by its own comparisons."""
    n, e0 = len(edges), edges[0]
    per_m = _BIN_CELLS / (edges[n - 1] - e0) if n > 1 else 1.0
    first = np.empty(_BIN_CELLS, np.int64)
    window = 0
    for cell in range(_BIN_CELLS):
        lo = 0 if cell == 0 else np.searchsorted(edges, e0 + (cell - 1) / per_m, side="right")
        hi = n
        if cell < _BIN_CELLS - 1:
            hi = np.searchsorted(edges, e0 + (cell + 2) / per_m, side="right")
        first[cell] = lo
        window = max(window, hi - lo)
    padded = np.full(n + window, np.inf)
    padded[:n] = edges
    return first, window, per_m, padded


@numba.njit(cache=True)
def _bin_in_window(v: float, start: int, window: int, padded: np.ndarray) -> int:
    """np.searchsorted(edges, v, side="right") (how many edges are <= v) for a finite v whose window
    starts at edge `start`: the edges before it are all <= v, those after it all > v, the ones in
    it are compared (without branches: a point's bin is unpredictable)."""
    if window == 1:  # cells finer than the gaps between the edges
        return start + (padded[start] <= v)
    count = start
    for j in range(window):
        count += padded[start + j] <= v
    return count


@numba.njit(cache=True)
def _bins_per_placement(table: np.ndarray) -> tuple:
    """The bins that table (bins, P) marks for each placement, as (start (P + 1,), bins)."""
    start = np.zeros(table.shape[1] + 1, np.int64)
    bins = np.empty(table.size, np.int64)
    n = 0
    for p in range(table.shape[1]):
        for b in range(table.shape[0]):
            if table[b, p]:
                bins[n] = b
                n += 1
        start[p + 1] = n
    return start, bins


@numba.njit(cache=True)
def _middle_of_longest_run(valid: np.ndarray) -> int:
    """Index of the middle placement of the first longest run of valid placements."""
    run, best, end = 0, 0, 0
    for k in range(len(valid)):
        run = run + 1 if valid[k] else 0
        if run > best:
            best, end = run, k
    return end - best // 2


@numba.njit(cache=True)
def _table_limit(approach_z: float, closing_z: float, floor: float, offset: float, d0: float):
    """The deepest base_u (m along the approach) at which a hand at lateral `offset` keeps its
    lowest point on or above the table: base_u * approach_z + offset * closing_z >= floor. A hand
    that does not go down as it deepens is limited at no depth (+inf) when it clears the table at
    the first placement d0, else at every depth (-inf)."""
    if approach_z < 0:
        return (floor - offset * closing_z) / approach_z
    return np.inf if d0 * approach_z + offset * closing_z >= floor else -np.inf


@numba.njit(cache=True)
def search_hands(
    points: np.ndarray,
    centres: np.ndarray,
    axes: np.ndarray,
    slot_start: np.ndarray,
    cos: np.ndarray,
    sin: np.ndarray,
    table: np.ndarray,
    half: np.ndarray,
    reach2: float,
    limits: np.ndarray,
    edges: np.ndarray,
    finger_tab: np.ndarray,
    gap_tab: np.ndarray,
    offsets: np.ndarray,
) -> tuple:
    """GPD's hand search for frame groups (centres (G, 3) world m: the sample of each group; axes
    (G, 3, 3): rows normal, binormal, hand axis) in each of a group's orientations: slots
    slot_start[g] .. slot_start[g + 1] - 1, with (cos, sin) (T,) of the rotation about the hand
    axis.

    The points (N, 3) in the box `half` (3,) around a sample and in the disc rn^2 + rb^2 <= reach2
    of its (normal, binormal) plane are the ones a hand can touch. limits: [u_min, u_max, d0,
    hand_depth, deepen step, number of deepen steps, half aperture, clearance, shallowest first
    placement] (m, along the hand's approach u / binormal v from the sample). In each orientation
    the points with u_min <= u <= u_max are binned along v at `edges` (finger_tab / gap_tab
    (bins, P): the finger / gap bins of each placement `offsets` (P,), the fingers widened by the
    clearance); each placement is classified by the smallest u in its fingers and gap: a point
    closer than the clearance to the palm face, or to a finger short of its tip plus the
    clearance, collides. The middle placement of the longest valid run is deepened and its width
    measured between the real fingers (the half aperture).

    table (T, 3): per slot [approach z, closing z, floor], the hand's lowest point being
    base_u * approach z + offset * closing z above the floor when it clears the table; (0, 3): no
    table in the search. With it a placement starts at the first placement d0 or, where the table
    stops it sooner, at the table (no shallower than the shallowest first placement), and the
    deepening stops at the table too.

    Returns (slot, base_u, offset, width) of the feasible hands, in slot order, and the tallies
    [palm hits, finger hits, empty closings, feasible hands, table hits].
    """
    u_min, u_max, d0, depth, step, num_deepen, half_a, clearance, d_shallowest = limits
    use_table = len(table) > 0
    n_groups, n_slots, n_bins, n_place = len(centres), len(cos), len(edges) + 1, len(offsets)
    out_slot = np.empty(n_slots, np.int64)
    out_base_u = np.empty(n_slots)
    out_offset = np.empty(n_slots)
    out_width = np.empty(n_slots)
    tallies = np.zeros(5, np.int64)
    n_points = len(points)
    points_t = np.ascontiguousarray(points.T)
    w, rn, rb = np.empty(n_points), np.empty(n_points), np.empty(n_points)
    slab = np.empty(n_points, np.int64)
    u, v, cell = np.empty(n_points), np.empty(n_points), np.empty(n_points, np.int64)
    binmin = np.empty(n_bins)
    first_finger, first_gap = np.empty(n_place), np.empty(n_place)
    first_depth, table_depth = np.full(n_place, d0), np.full(n_place, np.inf)
    valid = np.empty(n_place, np.bool_)
    first, window, per_m, padded = _bin_windows(edges)
    finger_start, finger_bins = _bins_per_placement(finger_tab)
    gap_start, gap_bins = _bins_per_placement(gap_tab)
    e0 = edges[0]
    n_out = 0
    for grp in range(n_groups):
        n_near = _reach_points(points_t, centres[grp], axes[grp], half, reach2, w, slab, rn, rb)
        for o in range(slot_start[grp], slot_start[grp + 1]):
            c, s = cos[o], sin[o]
            for k in range(n_near):  # without branches or scattered stores: SIMD
                u[k] = -(c * rn[k] + s * rb[k])  # along approach = -(rotated normal)
                v[k] = -s * rn[k] + c * rb[k]  # along the rotated binormal
                cell[k] = int(min(max((v[k] - e0) * per_m, 0.0), _BIN_CELLS - 1.0))
            binmin[:] = np.inf
            for k in range(n_near):
                if (u[k] >= u_min) & (u[k] <= u_max):
                    b = _bin_in_window(v[k], first[cell[k]], window, padded)
                    binmin[b] = min(binmin[b], u[k])
            any_valid = False
            for p in range(n_place):
                ff, fg = np.inf, np.inf
                for k in range(finger_start[p], finger_start[p + 1]):
                    ff = min(ff, binmin[finger_bins[k]])
                for k in range(gap_start[p], gap_start[p + 1]):
                    fg = min(fg, binmin[gap_bins[k]])
                first_finger[p], first_gap[p] = ff, fg
                d = d0
                if use_table:
                    table_depth[p] = _table_limit(
                        table[o, 0], table[o, 1], table[o, 2], offsets[p], d0
                    )
                    d = first_depth[p] = min(d0, table_depth[p])
                # Classify at the first depth (table, palm, then fingers, then empty closing).
                valid[p] = False
                if d < d_shallowest:
                    tallies[4] += 1
                elif ff < d + clearance or fg < d + clearance:
                    tallies[0] += 1
                elif ff <= d + depth + clearance:
                    tallies[1] += 1
                elif fg > d + depth:
                    tallies[2] += 1
                else:
                    valid[p] = any_valid = True
            if not any_valid:
                continue
            pick = _middle_of_longest_run(valid)
            # Deepen in steps while the fingers stay clear, the palm stays behind the object and
            # the hand above the table.
            d = first_depth[pick]
            j_finger = np.ceil((first_finger[pick] - depth - clearance - d) / step - 1e-9) - 1
            j_gap = np.floor((first_gap[pick] - clearance - d) / step + 1e-9)
            j = min(min(j_finger, j_gap), num_deepen)
            if use_table:
                j = min(j, np.floor((table_depth[pick] - d) / step + 1e-9))
            base_u = d + j * step
            offset = offsets[pick]
            # Width: extent along the binormal of the points in the closing region.
            v_lo, v_hi = np.inf, -np.inf
            for k in range(n_near):
                uu, vv = u[k] - base_u, v[k] - offset
                inside = (u[k] >= u_min) & (u[k] <= u_max) & (uu >= 0) & (uu <= depth)
                inside &= abs(vv) < half_a
                v_lo = min(v_lo, vv) if inside else v_lo
                v_hi = max(v_hi, vv) if inside else v_hi
            out_slot[n_out] = o
            out_base_u[n_out], out_offset[n_out], out_width[n_out] = base_u, offset, v_hi - v_lo
            n_out += 1
    tallies[3] = n_out
    return out_slot[:n_out], out_base_u[:n_out], out_offset[:n_out], out_width[:n_out], tallies
