"""GPD hand candidate generation: every sample, orientation and finger placement is tested (the
point-by-point search runs compiled, in grasping.hand_search).

Hand frame of a candidate (GPD): columns [approach, binormal (closing), axis] with
axis = approach x binormal. Hand coordinates of a point q relative to a hand whose base centre is b:
u = (q - b) . approach, v = (q - b) . binormal, w = (q - b) . axis. With the HandGeometry:
  fingers:        0 <= u <= hand_depth, aperture/2 <= |v| <= outer_diameter/2, |w| <= hand_height/2
  closing region: 0 <= u <= hand_depth, |v| < aperture/2,                     |w| <= hand_height/2
  palm:           -palm_depth <= u < 0, |v| <= outer_diameter/2,               |w| <= hand_height/2
"""

from __future__ import annotations

from dataclasses import dataclass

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
    rejected_table: int = 0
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

    @classmethod
    def build(cls, hand: HandGeometry, s: CandidateSettings) -> _SearchGeometry:
        a = hand.aperture
        offsets = -a / 2 + (np.arange(s.num_placements) + 0.5) * a / s.num_placements
        d0 = hand.init_bite - hand.hand_depth
        num_deepen = int(np.floor(hand.hand_depth / s.deepen_step_m + 1e-9))
        u_min = d0 - hand.palm_depth
        u_max = d0 + num_deepen * s.deepen_step_m + hand.hand_depth
        v_max = hand.outer_diameter / 2 + np.abs(offsets).max()
        reach_plane = float(np.sqrt(max(u_min**2, u_max**2) + v_max**2))
        return cls(d0, num_deepen, offsets, u_min, u_max, reach_plane)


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
    axes = _sample_axes(cloud, sample_index, settings.frame_radius_m, tree)
    cos, sin = _orientations(settings.num_orientations)
    smp, orient, base_u, offset, width, tallies = _search(
        cloud, centres, axes, cos, sin, hand, settings, geo
    )
    counts = _search_counts(len(sample_index), settings, tallies)
    if len(smp) == 0:
        return HandCandidates.empty(), counts
    width = width + settings.width_margin_m
    approach, closing = _rotated(axes[smp], cos[orient], sin[orient])
    base = centres[smp] + base_u[:, None] * approach + offset[:, None] * closing
    frames = np.stack([approach, closing, axes[smp, 2]], axis=2)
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
    axes: np.ndarray,
    cos: np.ndarray,
    sin: np.ndarray,
    hand: HandGeometry,
    settings: CandidateSettings,
    geo: _SearchGeometry,
) -> tuple:
    """grasping.hand_search.search_hands at each sample (centres, axes) in each orientation (cos,
    sin), with the limits and lateral bins of this hand and search."""
    half = np.array([geo.reach_plane, geo.reach_plane, hand.hand_height / 2])
    half_a, half_outer = hand.aperture / 2, hand.outer_diameter / 2
    edges, finger_tab, gap_tab = _lateral_bins(geo.offsets, half_a, half_outer)
    limits = np.array(
        [
            geo.u_min,
            geo.u_max,
            geo.d0,
            geo.d0 + hand.hand_depth,
            hand.hand_depth,
            settings.deepen_step_m,
            geo.num_deepen,
            half_a,
        ]
    )
    return search_hands(
        np.ascontiguousarray(cloud.points_world, dtype=np.float64),
        np.ascontiguousarray(centres, dtype=np.float64),
        np.ascontiguousarray(axes),
        half,
        geo.reach_plane**2,
        cos,
        sin,
        limits,
        edges,
        finger_tab,
        gap_tab,
        geo.offsets,
    )


def _search_counts(
    n_samples: int, settings: CandidateSettings, tallies: np.ndarray
) -> CandidateCounts:
    """The counts of the search (search_hands' tallies); the filters' counts are still 0."""
    return CandidateCounts(
        samples=n_samples,
        hands_tested=n_samples * settings.num_orientations * settings.num_placements,
        rejected_palm_collision=int(tallies[0]),
        rejected_finger_collision=int(tallies[1]),
        rejected_empty_closing=int(tallies[2]),
        hands_feasible=int(tallies[3]),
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
    filters; each filter's count (of the hands it is the first to reject) goes into counts."""
    ok = np.isfinite(width) & (width <= hand.max_aperture)
    counts.rejected_aperture = int((~ok).sum())
    bad_approach = _bad_approach(approach, settings)
    counts.rejected_approach = int((ok & bad_approach).sum())
    ok &= ~bad_approach
    if settings.table_z is not None:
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
