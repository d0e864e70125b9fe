"""Scripted grasps from the complete object geometry (numpy only): the physics sanity reference.

Stage: object surface points in the world (the full shape, as settled) -> ranked Grasps. The
planner sees what no detector does (the whole object), so a low success rate of its grasps means
the simulator or the executor is wrong, not perception. (Not the "oracle" completion methods,
gpd+oracle..., whose completion is the true surface but whose grasps GPD detects.)

Construction, for each horizontal closing direction d (a half-turn sampled evenly), each
approach elevation (90 deg = straight down, 0 = horizontal; side approaches pointing away from
the robot base first) and each pinch centre offset across d:
1. start the pinch point at the object's centre (the middle of its extents along d and across,
   at half its height), shifted across d by the offset (0, +-1 cm, ...: handles are off-centre);
2. back it off along the approach until the palm clears every point in the finger band (the slab
   the fingers sweep, `hand_height` thick across the finger axis) by `palm_clearance_m`;
3. the band points up to the fingertips must fit between the open fingers: their extent along d
   is the grasp width, at most `max_width_m`; the pinch point moves to the middle of that extent;
4. antipodal (grasping.antipodal.is_antipodal, the test GPD labels its training data with, with
   its settings `antipodal`) on the points within the pad length of the fingertips; the object
   must not stick out wider than the contact band just past the fingertips (an edge or corner
   pinch); the pinch stays `table_clearance_m` above the table.
Candidates are ranked by elevation preference, then offset from the centre, then approach side,
then width (narrowest first).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from grasping.antipodal import AntipodalSettings, is_antipodal
from grasping.grasp import Grasp
from grasping.hand import R2F85_HAND_DEPTH_M, HandGeometry

# Points sampled on the visual mesh to plan on. Not the collision hulls, although the fingers touch
# those: the hulls follow the mesh within ~2.5 mm, but on a thin part (the pitcher's handle) the
# facets of their union tilt the normals out of the antipodal test's 20 deg cone. Dense enough for
# that test's 6 viable contacts per jaw on a 2 cm handle (the pitcher's suite: 1/10 with 10,000
# points, 8/10 with 30,000; results/oracle_suite.md).
SCRIPTED_GRASP_POINTS = 30_000
# Pad contact patch: from the fingertips back this far along the approach (m), ~ the pad length.
_PAD_LENGTH_M = 0.035


@dataclass(frozen=True)
class ScriptedGraspConfig:
    """Planner parameters (m, deg). `elevations_deg` lists the approach elevations in preference
    order; within `past_tip_m` beyond the fingertips the object may stick out of the grasped
    section by at most the antipodal contact band."""

    hand: HandGeometry = field(default_factory=HandGeometry.robotiq_2f85)
    max_width_m: float = 0.080
    n_directions: int = 36
    elevations_deg: tuple[float, ...] = (90.0, 60.0, 30.0, 0.0)
    palm_clearance_m: float = 0.005
    band_margin_m: float = 0.004
    table_clearance_m: float = 0.015
    past_tip_m: float = 0.01
    min_band_points: int = 20
    # GPD's label test (its contact band, friction cone and viable contacts per jaw).
    antipodal: AntipodalSettings = field(default_factory=AntipodalSettings)
    # Pinch centres tried across the closing line, from the object's centre outward (handles).
    offset_step_m: float = 0.01

    @property
    def tip_beyond_pinch_m(self) -> float:
        """How far the fingertips reach past the pinch point along the approach (m)."""
        return R2F85_HAND_DEPTH_M - self.hand.base_to_pinch


def _frame(closing: np.ndarray, elevation_rad: float, side: np.ndarray) -> np.ndarray:
    """Rotation [approach, closing, finger_axis] for a horizontal closing direction."""
    approach = np.cos(elevation_rad) * side + np.sin(elevation_rad) * np.array([0.0, 0.0, -1.0])
    approach /= np.linalg.norm(approach)
    return np.column_stack([approach, closing, np.cross(approach, closing)])


def _candidate(
    hand_coords: np.ndarray,
    normals_closing: np.ndarray,
    rotation: np.ndarray,
    centre: np.ndarray,
    table_z: float,
    cfg: ScriptedGraspConfig,
) -> tuple[np.ndarray, float] | None:
    """Pinch point (3,) and width (m) of one oriented candidate, or None when it cannot work.

    hand_coords (N, 3): the points projected on [approach, closing, finger_axis] (world origin),
    sorted by the finger-axis coordinate; normals_closing (N,): their normals projected on the
    closing line, in the same order.
    """
    approach, closing, _ = rotation.T
    c = centre @ rotation
    half = cfg.hand.hand_height / 2 + cfg.band_margin_m
    first, last = np.searchsorted(hand_coords[:, 2], [c[2] - half, c[2] + half])
    if last - first < cfg.min_band_points:
        return None
    along = hand_coords[first:last, 0] - c[0]
    across_all = hand_coords[first:last, 1] - c[1]
    band_normals = normals_closing[first:last]
    # Back off so that no band point lies behind the palm plane (minus the clearance).
    palm_reach = cfg.hand.base_to_pinch - cfg.palm_clearance_m
    back = max(0.0, float(-along.min()) - palm_reach)
    along = along + back
    swept = along <= cfg.tip_beyond_pinch_m
    if swept.sum() < cfg.min_band_points:
        return None
    across = across_all[swept]
    lo, hi = float(across.min()), float(across.max())
    width = hi - lo
    if width > cfg.max_width_m:
        return None
    # The jaws must close on the pads: contacts within the pad length of the fingertips.
    pads = along[swept] >= cfg.tip_beyond_pinch_m - _PAD_LENGTH_M
    if not is_antipodal(across[pads], band_normals[swept][pads], lo, hi, cfg.antipodal):
        return None
    # Just past the fingertips the object must not stick out beyond the grasped section, or the
    # pads would close on an edge or a corner.
    past = (along > cfg.tip_beyond_pinch_m) & (along <= cfg.tip_beyond_pinch_m + cfg.past_tip_m)
    beyond = across_all[past]
    band = cfg.antipodal.contact_band_m
    if beyond.size and (beyond.min() < lo - band or beyond.max() > hi + band):
        return None
    pinch = centre - back * approach + 0.5 * (lo + hi) * closing
    if pinch[2] < table_z + cfg.table_clearance_m:
        return None
    return pinch, width


def scripted_grasps(
    points_world: np.ndarray,
    normals_world: np.ndarray,
    table_z: float,
    robot_base_xy: np.ndarray | None = None,
    config: ScriptedGraspConfig | None = None,
) -> list[Grasp]:
    """Ranked scripted grasps (rank 0 = best) for an object given by surface points (N, 3) and
    their outward unit normals (N, 3), world frame, m. Empty when nothing fits the hand (e.g.
    wider than `max_width_m` everywhere).

    robot_base_xy: where the robot stands (world xy, m; default the origin); side approaches
    pointing away from it come first.
    """
    cfg = config or ScriptedGraspConfig()
    pts = np.asarray(points_world, dtype=float)
    nrm = np.asarray(normals_world, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < cfg.min_band_points:
        raise ValueError(f"points_world must be (N, 3) with N >= {cfg.min_band_points}")
    if nrm.shape != pts.shape:
        raise ValueError(f"normals_world must match points_world {pts.shape}, got {nrm.shape}")
    base = np.zeros(2) if robot_base_xy is None else np.asarray(robot_base_xy, dtype=float)
    z_lo, z_hi = float(pts[:, 2].min()), float(pts[:, 2].max())
    outward = pts[:, :2].mean(axis=0) - base
    found: list[tuple[tuple[float, ...], Grasp]] = []
    for theta in np.arange(cfg.n_directions) * np.pi / cfg.n_directions:
        closing = np.array([np.cos(theta), np.sin(theta), 0.0])
        across = np.array([-closing[1], closing[0], 0.0])
        # Centre in the horizontal plane: middle of the extents along closing and across.
        c_closing = 0.5 * (np.min(pts @ closing) + np.max(pts @ closing))
        a_lo, a_hi = np.min(pts @ across), np.max(pts @ across)
        centre = c_closing * closing + 0.5 * (a_lo + a_hi) * across
        centre[2] = 0.5 * (z_lo + z_hi)
        n_off = int(0.5 * (a_hi - a_lo) // cfg.offset_step_m)
        offsets = cfg.offset_step_m * np.arange(-n_off, n_off + 1)
        sides = [across, -across] if across[:2] @ outward >= 0 else [-across, across]
        for pref, elevation in enumerate(cfg.elevations_deg):
            for side_rank, side in enumerate(sides if elevation < 90.0 else sides[:1]):
                rotation = _frame(closing, np.radians(elevation), side)
                hand_coords = pts @ rotation
                order = np.argsort(hand_coords[:, 2])
                hand_coords, normals_closing = hand_coords[order], nrm[order] @ closing
                for offset in offsets:
                    result = _candidate(
                        hand_coords,
                        normals_closing,
                        rotation,
                        centre + offset * across,
                        table_z,
                        cfg,
                    )
                    if result is None:
                        continue
                    pinch, width = result
                    grasp = Grasp(pinch, rotation, width, score=-width, source="scripted")
                    key = (pref, round(abs(offset) / cfg.offset_step_m), side_rank, width)
                    found.append((key, grasp))
    found.sort(key=lambda item: item[0])
    return [
        Grasp(g.position_world, g.rotation_world, g.width_m, g.score, rank=i, source=g.source)
        for i, (_, g) in enumerate(found)
    ]
