"""Detected grasps figure: the cloud with simple 2F-85 hands, green (best) to red (GPD Fig. 4)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from grasping.grasp import Grasp, to_gpd_hand
from grasping.hand import HandGeometry

# Length (m) of the wrist stub drawn behind the palm, only to show the approach direction.
_WRIST_M = 0.04


def hand_segments(grasp: Grasp, hand: HandGeometry, opening_m: float | None = None) -> np.ndarray:
    """Line segments (S, 2, 3) in the world frame: palm bar, two finger centre lines, wrist stub.

    The fingers are drawn `opening_m` apart (inner faces; None: the open aperture, the hand as
    GPD tests it for collisions). The one sketch of the 2F-85 of every figure.
    """
    base, frame = to_gpd_hand(grasp, hand)
    approach, closing = frame[:, 0], frame[:, 1]
    aperture = hand.aperture if opening_m is None else max(opening_m, 0.01)
    finger_v = (aperture + hand.finger_width) / 2
    tip = hand.hand_depth * approach
    left, right = base - finger_v * closing, base + finger_v * closing
    return np.array(
        [
            [left, right],
            [left, left + tip],
            [right, right + tip],
            [base, base - _WRIST_M * approach],
        ]
    )


def save_grasps_figure(
    path: Path,
    points_world: np.ndarray,
    grasps: Sequence[Grasp],
    hand: HandGeometry,
    title: str = "",
    max_points: int = 4000,
) -> None:
    """Write a PNG: the cloud (N, 3) (a fixed subsample of at most max_points) and the grasps,
    best first, coloured green (rank 0) to red (last)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = np.asarray(points_world, dtype=float)
    if len(pts) > max_points:
        pts = pts[np.linspace(0, len(pts) - 1, max_points).astype(int)]
    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d")
    ax.scatter(*pts.T, s=1, c=pts[:, 2], cmap="Greys", alpha=0.6, depthshade=False)
    colours = plt.get_cmap("RdYlGn_r")(np.linspace(0, 1, max(len(grasps), 2)))
    # Draw the worst first so the best ends up on top.
    for rank in reversed(range(len(grasps))):
        for seg in hand_segments(grasps[rank], hand):
            ax.plot(*seg.T, color=colours[rank], linewidth=2.5)
    everything = np.concatenate([pts, *(hand_segments(g, hand).reshape(-1, 3) for g in grasps)])
    centre = (everything.min(axis=0) + everything.max(axis=0)) / 2
    half = (everything.max(axis=0) - everything.min(axis=0)).max() / 2
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(title or f"{len(grasps)} grasps (green = best)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
