"""Completion as a pipeline stage: world-frame partial cloud in, completed world-frame cloud out.

`Completer` is the protocol every completion method satisfies (the network here, the mirror baseline
in completion/mirror.py): a callable points_world (N, 3) -> CompletionResult.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import torch

from completion.model import CompletionNetwork
from completion.networks import build_network, checkpoint_config
from completion.normalize import fit_partial
from completion.pointops import farthest_point_sample_np
from completion.training import load_checkpoint

# Shipped checkpoints are package data: found beside this file in a checkout and in a wheel.
CHECKPOINTS_DIR = Path(__file__).resolve().parent / "checkpoints"


@dataclass(frozen=True)
class CompletionResult:
    """All arrays in the world frame (metres).

    merged_world (P + O, 3): predicted_world followed by observed_world (the paper's PC = PM u PP).
    predicted_world (P, 3): the points the method added (PM).
    observed_world (O, 3): the observed points the method used (PP; for the network the 2048-point
    FPS / resampling of the input).
    """

    merged_world: np.ndarray
    predicted_world: np.ndarray
    observed_world: np.ndarray


class Completer(Protocol):
    def __call__(self, points_world: np.ndarray) -> CompletionResult: ...


class TooFewPointsError(ValueError):
    """A cloud with fewer points than a completer needs (bad input, not a bug)."""


def validate_points(points_world: np.ndarray, min_points: int) -> np.ndarray:
    """(N, 3) finite float64 copy of `points_world`, or ValueError saying what is needed
    (TooFewPointsError for too small a cloud)."""
    pts = np.asarray(points_world, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points_world must have shape (N, 3), got {pts.shape}")
    if not np.isfinite(pts).all():
        raise ValueError("points_world contains NaN or inf: drop invalid depth pixels first")
    if len(pts) < min_points:
        raise TooFewPointsError(
            f"completion needs at least {min_points} observed points, got {len(pts)}: move the "
            "camera closer or check the segmentation"
        )
    return pts


def sample_input(
    points: np.ndarray, n: int, min_points: int, rng: np.random.Generator
) -> np.ndarray:
    """Exactly `n` points from points (N, 3): FPS if N >= n (deterministic, start = the point
    farthest from the centroid), else all points plus N - n duplicates drawn with replacement from
    `rng`."""
    pts = validate_points(points, min_points)
    if len(pts) >= n:
        return pts[farthest_point_sample_np(pts, n)]
    extra = rng.choice(len(pts), size=n - len(pts), replace=True)
    return np.concatenate([pts, pts[extra]])


class NetworkCompleter:
    """The trained completion network as a `Completer` (CPU, eval mode, deterministic).

    complete(): FPS/resample to n_input points, normalise with the partial's T_p and S_p, run the
    network, map the dense prediction back to the world frame, merge with the sampled observed
    points. No post-hoc scaling is applied (the authors' real-robot script stretched outputs by
    7/6).
    """

    def __init__(self, model: CompletionNetwork, min_points: int = 64, seed: int = 0) -> None:
        needed = model.cfg.min_input_points
        if min_points < needed:
            raise ValueError(f"min_points must be >= {needed}, got {min_points}")
        self.model = model.eval()
        self.min_points = min_points
        self.seed = seed

    @classmethod
    def from_checkpoint(
        cls, path: str | Path, min_points: int = 64, seed: int = 0
    ) -> NetworkCompleter:
        """Load a checkpoint written by completion.training (model weights + config) of any
        architecture of completion.networks."""
        ckpt = load_checkpoint(path)
        model = build_network(checkpoint_config(ckpt))
        model.load_state_dict(ckpt["model"])
        return cls(model, min_points, seed)

    def complete(self, points_world: np.ndarray, seed: int | None = None) -> CompletionResult:
        """Complete one partial cloud (N, 3) in the world frame; `seed` only matters when N <
        n_input (resampling with replacement) and defaults to the completer's seed."""
        cfg = self.model.cfg
        rng = np.random.default_rng(self.seed if seed is None else seed)
        observed = sample_input(points_world, cfg.n_input, self.min_points, rng)
        norm = fit_partial(observed)
        x = torch.as_tensor(norm.apply(observed), dtype=torch.float32).unsqueeze(0)
        with torch.no_grad():
            dense = self.model(x).dense[0, : cfg.n_predicted].double().numpy()
        predicted = norm.invert(dense)
        return CompletionResult(
            merged_world=np.concatenate([predicted, observed]),
            predicted_world=predicted,
            observed_world=observed,
        )

    def __call__(self, points_world: np.ndarray) -> CompletionResult:
        return self.complete(points_world)
