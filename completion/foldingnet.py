"""FoldingNet (Yang et al., CVPR 2018) as a completion network, from the paper's description.

Encoder (graph-based): per point, the 3x3 covariance of its k = 16 nearest neighbours,
concatenated with its xyz (12 values) -> a shared MLP 12->64->64->64 -> graph layer 1 (max over
the kNN neighbourhood, then 64->128) -> graph layer 2 (the same, 128->1024) -> a global max-pool
-> MLP 1024->512->512 = the codeword. Decoder: two folding operations of a fixed 2-D grid, each a
shared MLP on [codeword, grid point] then on [codeword, first fold's 3-D point] -> 512 -> 512 ->
3 (the paper's m = 45 x 45 grid; here rows x cols = 64 x 96 = 6144 points, the leaderboard's
common output size).

FoldingNet has no coarse output: it is trained on the dense Chamfer term alone. Dense = the 6144
folded points followed by the input, as every completer here is merged with the observed points.
The folds use the 3DSGrasp rebuild's `Folding` block (BatchNorm + ReLU).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

from completion.config import config_from_dict
from completion.model import CompletionNetwork, CompletionOutput, Folding, TokenBatchNorm
from completion.pcn import shared_mlp
from completion.pointops import gather_points, knn


@dataclass(frozen=True)
class FoldingNetConfig:
    """Sizes of FoldingNet (defaults: the paper's, with a 64 x 96 grid)."""

    n_input: int = 2048
    k: int = 16
    point_mlp: tuple[int, int, int] = (64, 64, 64)
    graph_dims: tuple[int, int] = (128, 1024)
    codeword: tuple[int, int] = (512, 512)
    fold_grid: tuple[int, int] = (64, 96)
    fold_hidden: tuple[int, int] = (512, 512)
    grid_half_size: float = 0.3

    def __post_init__(self) -> None:
        if self.k < 2 or self.n_input < self.k:
            raise ValueError(f"need n_input >= k >= 2, got n_input {self.n_input}, k {self.k}")

    @property
    def n_predicted(self) -> int:
        return self.fold_grid[0] * self.fold_grid[1]

    @property
    def min_input_points(self) -> int:
        return self.k

    @classmethod
    def paper(cls) -> FoldingNetConfig:
        return cls()

    @classmethod
    def small(cls) -> FoldingNetConfig:
        """CPU-trainable (1.1 M parameters): folding MLPs of 256 -> 128, the same encoder."""
        return cls(fold_hidden=(256, 128))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FoldingNetConfig:
        return config_from_dict(cls, d)


def local_covariance(points: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """(B, N, 9): the flattened 3x3 covariance of each point's neighbours `idx` (B, N, k)."""
    neigh = gather_points(points, idx)  # B, N, k, 3
    centred = neigh - neigh.mean(dim=2, keepdim=True)
    cov = centred.transpose(2, 3) @ centred / idx.shape[-1]  # B, N, 3, 3
    return cov.flatten(start_dim=2)


class GraphLayer(nn.Module):
    """FoldingNet's graph layer: max over each point's kNN neighbourhood, then Linear (+ BN, ReLU
    unless last)."""

    def __init__(self, c_in: int, c_out: int, last: bool) -> None:
        super().__init__()
        self.linear = nn.Linear(c_in, c_out)
        self.post = nn.Identity() if last else nn.Sequential(TokenBatchNorm(c_out), nn.ReLU())

    def forward(self, feat: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        return self.post(self.linear(gather_points(feat, idx).amax(dim=2)))


class FoldingNet(CompletionNetwork):
    """See the module docstring. forward(partial (B, N, 3)) -> CompletionOutput (coarse None)."""

    cfg: FoldingNetConfig

    def __init__(self, cfg: FoldingNetConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.point_mlp = shared_mlp([12, *cfg.point_mlp], last_act=True)
        g1, g2 = cfg.graph_dims
        self.graph1 = GraphLayer(cfg.point_mlp[-1], g1, last=False)
        self.graph2 = GraphLayer(g1, g2, last=True)
        c1, c2 = cfg.codeword
        self.codeword = nn.Sequential(nn.Linear(g2, c1), nn.ReLU(), nn.Linear(c1, c2))
        f1, f2 = cfg.fold_hidden
        self.fold = Folding(c2, cfg.fold_grid, f1, hidden2=f2, extent=cfg.grid_half_size)

    def forward(self, partial: torch.Tensor) -> CompletionOutput:
        if partial.dim() != 3 or partial.shape[-1] != 3 or partial.shape[1] < self.cfg.k:
            raise ValueError(
                f"partial must be (B, N, 3) with N >= {self.cfg.k}, got {tuple(partial.shape)}"
            )
        idx = knn(partial, partial, self.cfg.k)[1]
        x = torch.cat([partial, local_covariance(partial, idx)], dim=-1)
        f = self.graph2(self.graph1(self.point_mlp(x), idx), idx)
        code = self.codeword(f.amax(dim=1))  # B, c2
        folded = self.fold(code.unsqueeze(1))[:, 0]  # B, G, 3
        return CompletionOutput(coarse=None, dense=torch.cat([folded, partial], dim=1))
