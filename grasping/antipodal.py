"""GPD's antipodal grasp test: the labelling rule on complete clouds and a geometry-only scorer."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasping.candidates import HandCandidates, points_in_hand_box
from grasping.hand import HandGeometry


@dataclass(frozen=True)
class AntipodalSettings:
    """GPD's antipodal parameters: friction cone half-angle, viable contacts needed per finger,
    and how far (m) from the outermost point along the closing direction a point still counts as
    touching that finger."""

    cone_deg: float = 20.0
    min_viable: int = 6
    contact_band_m: float = 0.003


@dataclass(frozen=True)
class ContactStats:
    """Per candidate (C,) and finger: viable contact counts, cone-weighted sums (1 on the cone axis,
    0 at and beyond the cone) and the mean alignment of the contact normals with the direction
    pointing at that finger (0 without contacts)."""

    viable_left: np.ndarray
    viable_right: np.ndarray
    weight_left: np.ndarray
    weight_right: np.ndarray
    alignment_left: np.ndarray
    alignment_right: np.ndarray


def jaw_contacts(
    v: np.ndarray, v_lo: np.ndarray | float, v_hi: np.ndarray | float, settings: AntipodalSettings
) -> tuple[np.ndarray, np.ndarray]:
    """Which points touch the left / right finger when the hand closes: those within
    contact_band_m of the lowest (v_lo) / highest (v_hi) coordinate v along the closing direction
    (+binormal, m) of the points between the fingers."""
    return v <= v_lo + settings.contact_band_m, v >= v_hi - settings.contact_band_m


def _cos_cone(settings: AntipodalSettings) -> float:
    return float(np.cos(np.deg2rad(settings.cone_deg)))


def _both_viable(
    viable_left: np.ndarray | int, viable_right: np.ndarray | int, settings: AntipodalSettings
) -> np.ndarray | bool:
    return (viable_left >= settings.min_viable) & (viable_right >= settings.min_viable)


def is_antipodal(
    v: np.ndarray,
    normals_along: np.ndarray,
    v_lo: float,
    v_hi: float,
    settings: AntipodalSettings = AntipodalSettings(),
) -> bool:
    """GPD's label for one closing hand, given its points between the fingers: their coordinates
    v (N,) along the closing direction (m), the outward normals' components along it (N,), and the
    jaw positions v_lo (left finger) and v_hi (right finger). `antipodal_labels` for a cloud and
    hand candidates; this form serves planners that already hold the points in the hand frame."""
    left, right = jaw_contacts(v, v_lo, v_hi, settings)
    cos_cone = _cos_cone(settings)
    viable_left = int(np.sum(left & (-normals_along >= cos_cone)))
    viable_right = int(np.sum(right & (normals_along >= cos_cone)))
    return bool(_both_viable(viable_left, viable_right, settings))


def contact_stats(
    points_world: np.ndarray,
    normals_world: np.ndarray,
    cands: HandCandidates,
    hand: HandGeometry,
    settings: AntipodalSettings = AntipodalSettings(),
) -> ContactStats:
    """Contacts of each hand's two fingers with the cloud when it closes.

    The points in the closing region within contact_band_m of its lowest (left finger) or highest
    (right finger) binormal coordinate are the contacts. A contact is viable when its outward normal
    lies inside the friction cone around the direction pointing at that finger (-binormal for the
    left, +binormal for the right). Normals must point out of the object (camera-facing normals of
    a single view do, on the visible side).
    """
    n_c = len(cands)
    half_a, half_h = hand.aperture / 2, hand.hand_height / 2
    cand, index, uvw = points_in_hand_box(
        points_world,
        cands,
        np.array([0, -half_a, -half_h]),
        np.array([hand.hand_depth, half_a, half_h]),
    )
    v = uvw[:, 1]
    v_lo = np.full(n_c, np.inf)
    v_hi = np.full(n_c, -np.inf)
    np.minimum.at(v_lo, cand, v)
    np.maximum.at(v_hi, cand, v)
    along = np.einsum("mi,mi->m", normals_world[index], cands.frames_world[cand, :, 1])
    cos_cone = _cos_cone(settings)

    def side(is_contact: np.ndarray, alignment: np.ndarray) -> tuple[np.ndarray, ...]:
        viable = is_contact & (alignment >= cos_cone)
        weight = np.where(is_contact, np.clip((alignment - cos_cone) / (1 - cos_cone), 0, 1), 0)
        n_contacts = np.bincount(cand, weights=is_contact, minlength=n_c)
        align_sum = np.bincount(cand, weights=np.where(is_contact, alignment, 0), minlength=n_c)
        return (
            np.bincount(cand, weights=viable, minlength=n_c).astype(np.int64),
            np.bincount(cand, weights=weight, minlength=n_c),
            align_sum / np.maximum(n_contacts, 1),
        )

    left, right = jaw_contacts(v, v_lo[cand], v_hi[cand], settings)
    n_left, w_left, a_left = side(left, -along)
    n_right, w_right, a_right = side(right, along)
    return ContactStats(n_left, n_right, w_left, w_right, a_left, a_right)


def antipodal_labels(
    points_world: np.ndarray,
    normals_world: np.ndarray,
    cands: HandCandidates,
    hand: HandGeometry,
    settings: AntipodalSettings = AntipodalSettings(),
) -> np.ndarray:
    """GPD's training label (C,) bool: at least min_viable viable contacts on both fingers.

    Use a COMPLETE object cloud with outward normals (e.g. sampled from the mesh), as GPD does.
    """
    stats = contact_stats(points_world, normals_world, cands, hand, settings)
    return np.asarray(_both_viable(stats.viable_left, stats.viable_right, settings))


def antipodal_scores(
    points_world: np.ndarray,
    normals_world: np.ndarray,
    cands: HandCandidates,
    hand: HandGeometry,
    settings: AntipodalSettings = AntipodalSettings(),
) -> np.ndarray:
    """Geometry-only grasp score (C,), higher is better, on whatever cloud it is given.

    sqrt((L + 1)(R + 1)) - 1 of the cone-weighted contact sums L, R: on a complete cloud it prefers
    contacts on both fingers; on a single view, where the far side is unseen, it still ranks
    closing directions by how well the visible contacts oppose them. A finger whose contacts face
    away from it on average (e.g. both fingers on one visible wall) scores -1, the minimum.
    """
    stats = contact_stats(points_world, normals_world, cands, hand, settings)
    score = np.sqrt((stats.weight_left + 1) * (stats.weight_right + 1)) - 1
    facing_away = (stats.alignment_left < 0) | (stats.alignment_right < 0)
    return np.where(facing_away, -1.0, score)
