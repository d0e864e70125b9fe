"""GPD hand candidate generation: every sample, orientation and finger placement is tested (the
point-by-point search runs compiled, in grasping.hand_search).

Hand frame of a candidate (GPD): columns [approach, binormal (closing), axis] with
axis = approach x binormal. Hand coordinates of a point q relative to a hand whose base centre is b:
u = (q - b) . approach, v = (q - b) . binormal, w = (q - b) . axis. With the HandGeometry:
  fingers:        0 <= u <= hand_depth, aperture/2 <= |v| <= outer_diameter/2, |w| <= hand_height/2
  closing region: 0 <= u <= hand_depth, |v| < aperture/2,                     |w| <= hand_height/2
  palm:           -palm_depth <= u < 0, |v| <= outer_diameter/2,               |w| <= hand_height/2
The search's collision test widens the fingers and the palm face by finger_clearance_m (0: these
volumes); CandidateSettings also say where the table enters (a filter after the search, or an
obstacle in it) and which local-frame axes the hand turns about (GPD's hand_axes).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import cKDTree

from grasping.hand import ArmBody, HandGeometry
from grasping.hand_search import normal_moments, search_hands
from grasping.neighbours import ball_pairs, box_pairs
from grasping.preprocess import Cloud


@dataclass(frozen=True)
class CandidateSettings:
    """GPD search parameters (defaults from the paper / GPD's configs; lengths in metres)."""

    num_samples: int = 500
    frame_radius_m: float = 0.01
    num_orientations: int = 8
    num_placements: int = 10
    deepen_step_m: float = 0.005
    width_margin_m: float = 0.0
    min_points: int = 20
    # Reject hands whose approach has a world z component above this (None: no filter).
    approach_z_max: float | None = None
    # GPD's filter_approach_direction: reject hands whose approach is more than approach_thresh_rad
    # from this world direction (None: no filter; it is normalised).
    approach_direction: tuple[float, float, float] | None = None
    approach_thresh_rad: float = 2.3
    # Reject hands whose open fingers or palm would reach below the table plane z = table_z plus
    # a clearance (None: no table known). A segmented cloud has no table points, so without this
    # the collision test alone happily proposes side grasps through the table on flat objects.
    table_z: float | None = None
    table_clearance_m: float = 0.005
    # The robot behind the palm (gripper body, wrist) must clear the table too: GPD's
    # workspace_grasps keeps a point 5 cm behind the hand in the box for this; None: fingers only.
    arm_body: ArmBody | None = None
    # The search keeps the cloud this far (m) from each finger's two faces along the closing
    # direction and its tip, and from the palm face: a point in that margin collides. The width
    # is still measured between the real fingers, so the widest object a hand takes is the
    # aperture minus twice the clearance. 0: GPD's search (a finger may touch the surface).
    finger_clearance_m: float = 0.0
    # With a finger_clearance_m above it: the hands wider than the aperture minus twice
    # finger_clearance_m, which that search cannot give, are searched again at this clearance
    # (0: a finger may touch), so the margin falls to it for hands near the full opening (an
    # object as wide as the opening is grasped). None: one search.
    wide_clearance_m: float | None = None
    # With table_z: the table is an obstacle of the finger-placement search, as in GPD, where the
    # table's points stay in the cloud: a placement starts and deepens only as far as its fingers,
    # palm and arm_body stay above table_z + table_clearance_m, instead of being deepened first
    # and dropped after. Where the table stops the first placement (fingertips init_bite past the
    # sample), it starts as deep as the table allows if the fingertips still reach min_bite_m
    # past the sample (a flat object). False: the table is a filter after the search.
    table_in_search: bool = False
    min_bite_m: float = 0.005
    # GPD's hand_axes: the axes of each sample's local frame the hand turns about, 0 the normal,
    # 1 the binormal, 2 the curvature axis (GPD's default), num_orientations angles each.
    hand_axes: tuple[int, ...] = (2,)

    def __post_init__(self) -> None:
        if self.num_orientations < 1 or self.num_placements < 1:
            raise ValueError("num_orientations and num_placements must be at least 1")
        if self.finger_clearance_m < 0 or self.min_bite_m < 0:
            raise ValueError(
                f"finger_clearance_m and min_bite_m must be >= 0 m, got "
                f"{self.finger_clearance_m}, {self.min_bite_m}"
            )
        if self.wide_clearance_m is not None and not (
            0 <= self.wide_clearance_m < self.finger_clearance_m
        ):
            raise ValueError(
                f"wide_clearance_m must be >= 0 m and below finger_clearance_m "
                f"{self.finger_clearance_m} m, got {self.wide_clearance_m}"
            )
        axes = tuple(self.hand_axes)
        if not axes or len(set(axes)) != len(axes) or not set(axes) <= {0, 1, 2}:
            raise ValueError(
                f"hand_axes must be distinct axes among 0 (normal), 1 (binormal) and 2 "
                f"(curvature axis), e.g. (2,) or (0, 1, 2); got {self.hand_axes!r}"
            )


@dataclass(frozen=True)
class HandCandidates:
    """C hands in GPD's convention (world frame): base centres (C, 3), frames (C, 3, 3) with
    columns [approach, binormal, axis], opening widths (C,) in metres, and the cloud index of the
    sample each hand came from (C,)."""

    base_world: np.ndarray
    frames_world: np.ndarray
    width_m: np.ndarray
    sample_index: np.ndarray

    def __len__(self) -> int:
        return len(self.width_m)

    @classmethod
    def empty(cls) -> HandCandidates:
        return cls(np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros(0), np.zeros(0, np.int64))


@dataclass
class CandidateCounts:
    """What happened to the hand placements (counts)."""

    samples: int = 0
    hands_tested: int = 0
    rejected_finger_collision: int = 0
    rejected_palm_collision: int = 0
    rejected_empty_closing: int = 0
    hands_feasible: int = 0
    rejected_aperture: int = 0
    rejected_approach: int = 0
    rejected_table: int = 0  # hands; with table_in_search, the placements the table stopped
    kept: int = 0


def local_frames(
    cloud: Cloud, sample_index: np.ndarray, radius_m: float, tree: cKDTree | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """GPD's local frame at each sample: (normal, binormal, curvature axis), each (S, 3).

    M = sum of n n^T over the normals within radius_m; normal = largest eigenvector (oriented like
    the sample's camera-facing normal), curvature axis = smallest, binormal = axis x normal.
    tree: a cKDTree of cloud.points_world, when the caller has one.
    """
    tree = cKDTree(cloud.points_world) if tree is None else tree
    query, index = ball_pairs(tree, cloud.points_world[sample_index], radius_m)
    m = normal_moments(query, index, cloud.normals_world, len(sample_index)).reshape(-1, 3, 3)
    _, vecs = np.linalg.eigh(m)
    normal, axis = vecs[:, :, 2], vecs[:, :, 0]
    flip = np.einsum("ij,ij->i", normal, cloud.normals_world[sample_index]) < 0
    normal[flip] *= -1
    binormal = np.cross(axis, normal)
    return normal, binormal, axis


def _lateral_bins(offsets: np.ndarray, half_a: float, half_outer: float) -> tuple:
    """Split the binormal line at every finger/gap boundary of every placement.

    Returns (edges (E,), finger (E+1, P), gap (E+1, P)): all points in one bin belong to the same
    region for each placement, so a per-bin minimum replaces a per-(point, placement) test.
    """
    edges = np.unique(
        np.concatenate(
            [offsets - half_outer, offsets - half_a, offsets + half_a, offsets + half_outer]
        )
    )
    mids = np.concatenate([[edges[0] - 1.0], (edges[:-1] + edges[1:]) / 2, [edges[-1] + 1.0]])
    lateral = np.abs(mids[:, None] - offsets[None, :])
    finger = (lateral >= half_a) & (lateral <= half_outer)
    gap = lateral < half_a
    return edges, finger, gap


@dataclass(frozen=True)
class _SearchGeometry:
    d0: float  # initial base offset along the approach from the sample point
    num_deepen: int
    offsets: np.ndarray  # finger placements: hand centre offsets along the binormal (P,)
    u_min: float
    u_max: float
    reach_plane: float  # in-plane radius around a sample covering every tested hand volume
    clearance: float  # finger_clearance_m
    d_shallowest: float  # the shallowest first placement the table may force (d0: none)

    @classmethod
    def build(cls, hand: HandGeometry, s: CandidateSettings) -> _SearchGeometry:
        a, clearance = hand.aperture, s.finger_clearance_m
        if clearance >= a / 2:
            raise ValueError(
                f"finger_clearance_m {clearance} m leaves no room between the fingers of a "
                f"{a * 1000:.1f} mm opening: use less than half of it"
            )
        offsets = -a / 2 + (np.arange(s.num_placements) + 0.5) * a / s.num_placements
        d0 = hand.init_bite - hand.hand_depth
        num_deepen = int(np.floor(hand.hand_depth / s.deepen_step_m + 1e-9))
        u_min = d0 - hand.palm_depth
        u_max = d0 + num_deepen * s.deepen_step_m + hand.hand_depth + clearance
        v_max = hand.outer_diameter / 2 + clearance + np.abs(offsets).max()
        reach_plane = float(np.sqrt(max(u_min**2, u_max**2) + v_max**2))
        d_shallowest = d0
        if s.table_in_search and s.table_z is not None:
            d_shallowest = min(d0, s.min_bite_m - hand.hand_depth)
        return cls(d0, num_deepen, offsets, u_min, u_max, reach_plane, clearance, d_shallowest)


@dataclass(frozen=True)
class _HandSlots:
    """The hand orientations to search: groups of slots, each group one sample's frame (rows
    normal, binormal, hand axis) whose slots turn it about its hand axis by (cos, sin).

    Turning about the curvature axis keeps the hand axis: one group per sample holds all its
    angles (they share the points near the hand's slab). Turning about the normal or the
    binormal moves the hand axis: one group per angle, its frame turned already (cos 1, sin 0).
    """

    group_sample: np.ndarray  # (G,) position in sample_index of each group's sample
    axes: np.ndarray  # (G, 3, 3) rows normal, binormal, hand axis of each group
    slot_start: np.ndarray  # (G + 1,) slots of group g: slot_start[g] .. slot_start[g + 1] - 1
    slot_group: np.ndarray  # (T,)
    cos: np.ndarray  # (T,)
    sin: np.ndarray  # (T,)
    orientation: np.ndarray  # (T,) GPD's orientation index: axis position * O + angle index


def _hand_slots(axes: np.ndarray, settings: CandidateSettings) -> _HandSlots:
    """The slots of samples with local frames axes (S, 3, 3) (rows normal, binormal, hand axis =
    -curvature axis) turned about each of settings.hand_axes by GPD's angles (_orientations).

    Turning about frame row k turns the other two rows (i < j) in their plane: row_i' = cos row_i
    + sin row_j, row_j' = -sin row_i + cos row_j (GPD's sense for the normal and the binormal;
    about the curvature axis GPD turns the other way, which only moves the half-turn's open end).
    Angle 0 is the same hand about every axis: only the first axis of hand_axes keeps it.
    """
    n_orient = settings.num_orientations
    cos, sin = _orientations(n_orient)
    angles = np.arange(n_orient)
    group_axes, group_cos, group_sin, group_orient = [], [], [], []
    for position, k in enumerate(settings.hand_axes):
        kept = angles if position == 0 else angles[2 * angles != n_orient]
        if k == 2:
            group_axes.append(axes)
            group_cos.append(cos[kept])
            group_sin.append(sin[kept])
            group_orient.append(position * n_orient + kept)
            continue
        i, j = (r for r in range(3) if r != k)
        for a in kept:
            turned = axes.copy()
            turned[:, i] = cos[a] * axes[:, i] + sin[a] * axes[:, j]
            turned[:, j] = -sin[a] * axes[:, i] + cos[a] * axes[:, j]
            group_axes.append(turned)
            group_cos.append(np.ones(1))
            group_sin.append(np.zeros(1))
            group_orient.append(np.array([position * n_orient + a]))
    n_samples, per_sample = len(axes), len(group_axes)
    sizes = np.tile([len(c) for c in group_cos], n_samples)
    slot_start = np.concatenate([[0], np.cumsum(sizes)])
    return _HandSlots(
        group_sample=np.repeat(np.arange(n_samples), per_sample),
        axes=np.stack(group_axes, axis=1).reshape(-1, 3, 3),
        slot_start=slot_start,
        slot_group=np.repeat(np.arange(len(sizes)), sizes),
        cos=np.tile(np.concatenate(group_cos), n_samples),
        sin=np.tile(np.concatenate(group_sin), n_samples),
        orientation=np.tile(np.concatenate(group_orient), n_samples),
    )


def draw_samples(cloud: Cloud, settings: CandidateSettings, rng: np.random.Generator) -> np.ndarray:
    """GPD's samples: min(num_samples, len(cloud)) distinct cloud indices, sorted; none when the
    cloud has fewer than settings.min_points points."""
    if len(cloud) < settings.min_points:
        return np.zeros(0, np.int64)
    size = min(settings.num_samples, len(cloud))
    return np.sort(rng.choice(len(cloud), size=size, replace=False))


def generate_candidates(
    cloud: Cloud,
    hand: HandGeometry,
    settings: CandidateSettings,
    rng: np.random.Generator,
) -> tuple[HandCandidates, CandidateCounts]:
    """Sample the cloud and return the collision-free GPD hands with their counts."""
    return candidates_at(cloud, draw_samples(cloud, settings, rng), hand, settings)


def candidates_at(
    cloud: Cloud,
    sample_index: np.ndarray,
    hand: HandGeometry,
    settings: CandidateSettings,
    tree: cKDTree | None = None,
) -> tuple[HandCandidates, CandidateCounts]:
    """The collision-free GPD hands at the given samples (cloud indices), ordered by sample (index)
    then orientation, with their counts. Each sample's hands depend on that sample alone, so the
    samples may be split into chunks (processed in any order) and the results concatenated.
    tree: a cKDTree of cloud.points_world, when the caller has one.
    """
    geo = _SearchGeometry.build(hand, settings)
    if len(sample_index) == 0:
        return HandCandidates.empty(), CandidateCounts()
    centres = cloud.points_world[sample_index]
    slots = _hand_slots(_sample_axes(cloud, sample_index, settings.frame_radius_m, tree), settings)
    slot, base_u, offset, width, tallies = _search(cloud, centres, slots, hand, settings, geo)
    if settings.wide_clearance_m is not None:
        slot, base_u, offset, width, tallies = _with_wide_hands(
            (slot, base_u, offset, width, tallies), cloud, centres, slots, hand, settings
        )
    counts = _search_counts(len(sample_index), len(slots.cos), settings, tallies)
    if len(slot) == 0:
        return HandCandidates.empty(), counts
    width = width + settings.width_margin_m
    group = slots.slot_group[slot]
    smp, orient = slots.group_sample[group], slots.orientation[slot]
    approach, closing = _rotated(slots.axes[group], slots.cos[slot], slots.sin[slot])
    base = centres[smp] + base_u[:, None] * approach + offset[:, None] * closing
    frames = np.stack([approach, closing, slots.axes[group, 2]], axis=2)
    ok = _feasible(base, approach, frames, width, hand, settings, counts)
    # By sample index, then orientation, then position in sample_index (for repeated indices).
    kept = np.flatnonzero(ok)
    kept = kept[np.lexsort((smp[kept], orient[kept], sample_index[smp[kept]]))]
    cands = HandCandidates(
        base_world=base[kept],
        frames_world=frames[kept],
        width_m=width[kept],
        sample_index=sample_index[smp[kept]],
    )
    counts.kept = len(cands)
    return cands, counts


def _with_wide_hands(
    found: tuple,
    cloud: Cloud,
    centres: np.ndarray,
    slots: _HandSlots,
    hand: HandGeometry,
    settings: CandidateSettings,
) -> tuple:
    """The search's (slot, base_u, offset, width, tallies) plus the hands of a second search at
    settings.wide_clearance_m that are wider than the first search's clearance allows, merged
    in slot order (a slot may then hold two hands); the tallies add the wide hands as feasible."""
    assert settings.wide_clearance_m is not None  # called only for a search with wide hands
    wide = replace(settings, finger_clearance_m=settings.wide_clearance_m, wide_clearance_m=None)
    geo = _SearchGeometry.build(hand, wide)
    w_slot, w_base_u, w_offset, w_width, _ = _search(cloud, centres, slots, hand, wide, geo)
    keep = w_width > hand.aperture - 2 * settings.finger_clearance_m
    slot, base_u, offset, width, tallies = found
    merged = [
        np.concatenate([a, b[keep]])
        for a, b in ((slot, w_slot), (base_u, w_base_u), (offset, w_offset), (width, w_width))
    ]
    order = np.argsort(merged[0], kind="stable")
    tallies = tallies.copy()
    tallies[_TALLY_FEASIBLE] += int(keep.sum())
    return (*(m[order] for m in merged), tallies)


def _sample_axes(
    cloud: Cloud, sample_index: np.ndarray, radius_m: float, tree: cKDTree | None
) -> np.ndarray:
    """(S, 3, 3): rows normal, binormal and hand axis of each sample's local frame."""
    normal, binormal, curv_axis = local_frames(cloud, sample_index, radius_m, tree)
    # Rotations about the curvature axis keep the hand axis fixed: axis = -curvature axis.
    return np.stack([normal, binormal, -curv_axis], axis=1)


def _orientations(num_orientations: int) -> tuple[np.ndarray, np.ndarray]:
    """cos, sin (O,) of the hand rotations about its axis: O angles from -pi/2, pi/O apart."""
    angles = -np.pi / 2 + np.arange(num_orientations) * np.pi / num_orientations
    return np.cos(angles), np.sin(angles)


def _search(
    cloud: Cloud,
    centres: np.ndarray,
    slots: _HandSlots,
    hand: HandGeometry,
    settings: CandidateSettings,
    geo: _SearchGeometry,
) -> tuple:
    """grasping.hand_search.search_hands on the slots of the samples at centres (S, 3), with the
    limits, lateral bins and table of this hand and search."""
    half = np.array([geo.reach_plane, geo.reach_plane, hand.hand_height / 2])
    half_a, half_outer = hand.aperture / 2, hand.outer_diameter / 2
    # The fingers' collision volumes are widened by the clearance on both faces.
    edges, finger_tab, gap_tab = _lateral_bins(
        geo.offsets, half_a - geo.clearance, half_outer + geo.clearance
    )
    limits = np.array(
        [
            geo.u_min,
            geo.u_max,
            geo.d0,
            hand.hand_depth,
            settings.deepen_step_m,
            geo.num_deepen,
            half_a,
            geo.clearance,
            geo.d_shallowest,
        ]
    )
    return search_hands(
        np.ascontiguousarray(cloud.points_world, dtype=np.float64),
        np.ascontiguousarray(centres[slots.group_sample], dtype=np.float64),
        np.ascontiguousarray(slots.axes),
        slots.slot_start,
        slots.cos,
        slots.sin,
        _slot_tables(centres, slots, hand, settings),
        half,
        geo.reach_plane**2,
        limits,
        edges,
        finger_tab,
        gap_tab,
        geo.offsets,
    )


def _slot_tables(
    centres: np.ndarray, slots: _HandSlots, hand: HandGeometry, settings: CandidateSettings
) -> np.ndarray:
    """(T, 3) per slot [approach z, closing z, floor] for search_hands' table: a hand of the slot
    with base centre + base_u * approach + offset * closing clears table_z + table_clearance_m
    when base_u * approach z + offset * closing z >= floor. (0, 3) without the table in the
    search."""
    if not settings.table_in_search or settings.table_z is None:
        return np.zeros((0, 3))
    approach, closing = _rotated(slots.axes[slots.slot_group], slots.cos, slots.sin)
    frames = np.stack([approach, closing, slots.axes[slots.slot_group, 2]], axis=2)
    origin = np.zeros((len(frames), 3))
    lowest = _lowest_hand_z(origin, frames, hand)
    if settings.arm_body is not None:
        lowest = np.minimum(lowest, _lowest_body_z(origin, frames, settings.arm_body))
    sample_z = centres[slots.group_sample[slots.slot_group], 2]
    floor = settings.table_z + settings.table_clearance_m - sample_z - lowest
    return np.column_stack([approach[:, 2], closing[:, 2], floor])


# The kernel's tallies, by index: palm collisions, finger collisions, empty closing regions,
# feasible hands, placements the table stopped.
_TALLY_FEASIBLE = 3


def _search_counts(
    n_samples: int, n_slots: int, settings: CandidateSettings, tallies: np.ndarray
) -> CandidateCounts:
    """The counts of the search (search_hands' tallies over n_slots orientations); the filters'
    counts are still 0, but for the table's when it is in the search (placements it stopped)."""
    return CandidateCounts(
        samples=n_samples,
        hands_tested=n_slots * settings.num_placements,
        rejected_palm_collision=int(tallies[0]),
        rejected_finger_collision=int(tallies[1]),
        rejected_empty_closing=int(tallies[2]),
        hands_feasible=int(tallies[_TALLY_FEASIBLE]),
        rejected_table=int(tallies[4]),
    )


def _rotated(axes: np.ndarray, cos: np.ndarray, sin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Approach and closing direction (H, 3) of hands rotated by (cos, sin) (H,) about the hand
    axis of their sample's frame (axes (H, 3, 3)); at angle 0 the approach is -normal."""
    c, s = cos[:, None], sin[:, None]
    normal, binormal = axes[:, 0], axes[:, 1]
    return -(c * normal + s * binormal), -s * normal + c * binormal


def _feasible(
    base: np.ndarray,
    approach: np.ndarray,
    frames: np.ndarray,
    width: np.ndarray,
    hand: HandGeometry,
    settings: CandidateSettings,
    counts: CandidateCounts,
) -> np.ndarray:
    """(H,) bool: the collision-free hands that also pass the aperture, approach and table
    filters (the table's unless it was in the search); each filter's count (of the hands it is
    the first to reject) goes into counts."""
    ok = np.isfinite(width) & (width <= hand.max_aperture)
    counts.rejected_aperture = int((~ok).sum())
    bad_approach = _bad_approach(approach, settings)
    counts.rejected_approach = int((ok & bad_approach).sum())
    ok &= ~bad_approach
    if settings.table_z is not None and not settings.table_in_search:
        lowest = _lowest_hand_z(base, frames, hand)
        if settings.arm_body is not None:
            lowest = np.minimum(lowest, _lowest_body_z(base, frames, settings.arm_body))
        low = ok & (lowest < settings.table_z + settings.table_clearance_m)
        counts.rejected_table = int(low.sum())
        ok &= ~low
    return ok


def _bad_approach(approach: np.ndarray, settings: CandidateSettings) -> np.ndarray:
    """The hands that fail the approach filters (approach_z_max, approach_direction)."""
    bad = np.zeros(len(approach), dtype=bool)
    if settings.approach_z_max is not None:
        bad |= approach[:, 2] > settings.approach_z_max
    if settings.approach_direction is not None:
        direction = np.asarray(settings.approach_direction, dtype=float)
        direction = direction / np.linalg.norm(direction)
        bad |= approach @ direction < np.cos(settings.approach_thresh_rad)
    return bad


def _lowest_box_z(base: np.ndarray, frames: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """World z (m) of the lowest corner of a box [lo, hi] in each hand frame (u, v, w)."""
    z_per_axis = frames[:, 2, :]  # world z of [approach, binormal, axis]
    return base[:, 2] + np.minimum(lo * z_per_axis, hi * z_per_axis).sum(axis=1)


def _lowest_hand_z(base: np.ndarray, frames: np.ndarray, hand: HandGeometry) -> np.ndarray:
    """World z (m) of the lowest point of each open hand: the box from `palm_depth` behind the
    hand base to the fingertips, `outer_diameter` across and `hand_height` thick."""
    lo = np.array([-hand.palm_depth, -hand.outer_diameter / 2, -hand.hand_height / 2])
    hi = np.array([hand.hand_depth, hand.outer_diameter / 2, hand.hand_height / 2])
    return _lowest_box_z(base, frames, lo, hi)


def _lowest_body_z(base: np.ndarray, frames: np.ndarray, body: ArmBody) -> np.ndarray:
    """World z (m) of the lowest point of the robot behind each hand: its boxes, and the wrist
    cylinder about the approach axis."""
    lowest = np.full(len(base), np.inf)
    for lo, hi in body.boxes:
        lowest = np.minimum(lowest, _lowest_box_z(base, frames, np.array(lo), np.array(hi)))
    u_from, u_to, radius = body.wrist_cylinder
    approach_z = frames[:, 2, 0]
    ends = base[:, 2] + np.minimum(u_from * approach_z, u_to * approach_z)
    return np.minimum(lowest, ends - radius * np.sqrt(np.clip(1.0 - approach_z**2, 0.0, 1.0)))


def points_in_hand_box(
    points_world: np.ndarray, cands: HandCandidates, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points inside the box lo <= (u, v, w) <= hi of each hand's frame.

    (u, v, w) are coordinates along [approach, binormal, axis] relative to the hand base centre.
    Returns (candidate index (M,), point index (M,), uvw (M, 3)), sorted by candidate.
    """
    return box_pairs(points_world, cands.base_world, cands.frames_world, lo, hi)
