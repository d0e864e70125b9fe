"""PCN, the Point Completion Network (Yuan et al., 3DV 2018), from the paper's description.

Input: a normalised partial cloud (B, N, 3). Encoder: two stacked PointNets, a shared MLP
3->128->256 per point, max-pooled to a global 256-d feature that is concatenated back onto every
point, a shared MLP 512->512->1024, max-pooled to the 1024-d code v. Decoder: fully connected
1024->1024->1024->3s gives s coarse points; around each, a u x u grid (PCN: u = 4, half-size
0.05) is folded by a shared MLP on [grid, coarse point, v] -> 512 -> 512 -> 3 into offsets from
the coarse point: s u^2 fine points.

Output sizes here: s = 384 coarse points x 16 = 6144 fine ones (the paper's 1024 x 16 = 16384
would exceed the 6144 every completer of the leaderboard predicts); dense = the 6144 folded
points followed by the input (the paper's merge with the observed points at inference). The
coarse output is trained with Chamfer (the paper: EMD or CD) like the fine one, 1:1 (the paper
ramps the fine term's weight from 0.01 to 1 over its first 50k steps).

The fold uses the 3DSGrasp rebuild's `Folding` block (BatchNorm + ReLU, one fold).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

from completion.config import config_from_dict
from completion.model import CompletionNetwork, CompletionOutput, Folding, TokenBatchNorm


@dataclass(frozen=True)
class PCNConfig:
    """Sizes of PCN (defaults: the paper's, with 384 coarse points)."""

    n_input: int = 2048
    point_mlp: tuple[int, int] = (128, 256)
    global_mlp: tuple[int, int] = (512, 1024)
    coarse_hidden: tuple[int, int] = (1024, 1024)
    n_coarse: int = 384
    fold_grid: tuple[int, int] = (4, 4)
    fold_hidden: tuple[int, int] = (512, 512)
    grid_half_size: float = 0.05

    def __post_init__(self) -> None:
        if self.n_input < 1 or self.n_coarse < 1:
            raise ValueError(f"need n_input, n_coarse >= 1, got {self.n_input}, {self.n_coarse}")

    @property
    def n_predicted(self) -> int:
        return self.n_coarse * self.fold_grid[0] * self.fold_grid[1]

    @property
    def min_input_points(self) -> int:
        return 1  # a PointNet takes any number of points

    @classmethod
    def paper(cls) -> PCNConfig:
        return cls()

    @classmethod
    def small(cls) -> PCNConfig:
        """CPU-trainable (1.7 M parameters): half the widths, the same output counts."""
        return cls(
            global_mlp=(256, 512),
            coarse_hidden=(512, 512),
            fold_hidden=(256, 128),
        )

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PCNConfig:
        return config_from_dict(cls, d)


def shared_mlp(sizes: tuple[int, ...] | list[int], last_act: bool) -> nn.Sequential:
    """Point-wise Linear layers with BatchNorm + ReLU between them (and after the last one if
    `last_act`)."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        layers.append(nn.Linear(a, b))
        if last_act or i < len(sizes) - 2:
            layers += [TokenBatchNorm(b), nn.ReLU()]
    return nn.Sequential(*layers)


class PCN(CompletionNetwork):
    """See the module docstring. forward(partial (B, N, 3)) -> CompletionOutput."""

    cfg: PCNConfig

    def __init__(self, cfg: PCNConfig) -> None:
        super().__init__()
        self.cfg = cfg
        p1, p2 = cfg.point_mlp
        g1, g2 = cfg.global_mlp
        self.point_mlp = shared_mlp([3, p1, p2], last_act=False)
        self.global_mlp = shared_mlp([2 * p2, g1, g2], last_act=False)
        h1, h2 = cfg.coarse_hidden
        self.coarse_mlp = nn.Sequential(
            nn.Linear(g2, h1),
            nn.ReLU(),
            nn.Linear(h1, h2),
            nn.ReLU(),
            nn.Linear(h2, 3 * cfg.n_coarse),
        )
        f1, f2 = cfg.fold_hidden
        self.fold = Folding(
            g2 + 3, cfg.fold_grid, f1, hidden2=f2, folds=1, extent=cfg.grid_half_size
        )

    def forward(self, partial: torch.Tensor) -> CompletionOutput:
        if partial.dim() != 3 or partial.shape[-1] != 3:
            raise ValueError(f"partial must be (B, N, 3), got {tuple(partial.shape)}")
        f = self.point_mlp(partial)  # B, N, p2
        g = f.amax(dim=1, keepdim=True).expand_as(f)
        code = self.global_mlp(torch.cat([f, g], dim=-1)).amax(dim=1)  # B, g2
        b, s = partial.shape[0], self.cfg.n_coarse
        coarse = self.coarse_mlp(code).view(b, s, 3)
        query = torch.cat([code.unsqueeze(1).expand(-1, s, -1), coarse], dim=-1)
        fine = (coarse.unsqueeze(2) + self.fold(query)).reshape(b, -1, 3)
        return CompletionOutput(coarse=coarse, dense=torch.cat([fine, partial], dim=1))
