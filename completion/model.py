"""The 3DSGrasp completion network: PoinTr with offset-attention and encoder -> decoder skips.

Input: a normalised partial cloud (B, N, 3) (N = config.n_input, frame = the partial's unit ball).
Output: `CompletionOutput(coarse (B, 2Q, 3), dense (B, n_predicted + N, 3))`: coarse = Q predicted
centres followed by Q FPS points of the input; dense = the folded prediction followed by the input.

Stages: DGCNN grouper (N -> c1 -> c2 centres with features) -> positional + feature embedding ->
encoder (pre-LN transformer, kNN graph branch in block 0) -> query generator (global feature ->
Q coarse points -> query features) -> decoder (self-attention, cross-attention to the encoder
tokens, graph branches in block 0) -> FoldingNet rebuild of a grid per query, as an offset to its
coarse point.

Skip pairing (config.skip_connections): encoder block i's output tokens are added to the input of
decoder block i for i < min(#encoder, #decoder); with the paper's 6 / 8 blocks, decoder blocks 6
and 7 get no skip (the last decoder blocks refine without a direct encoder shortcut). Encoder
tokens live on c2 centres and decoder tokens on Q coarse points, so "element-wise" needs a
correspondence: each query takes the token of the encoder centre nearest to its coarse point (the
first of the cross-attention kNN neighbours), which is parameter-free and keeps the addition local
in space.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any, Protocol

import torch
import torch.nn.functional as F
from torch import nn

from completion.config import CompletionConfig
from completion.pointops import farthest_point_sample, gather_points, knn

__all__ = [
    "CompletionConfig",
    "CompletionNet",
    "CompletionNetwork",
    "NetworkConfig",
    "CompletionOutput",
    "ParameterCount",
    "count_parameters",
]


@dataclass
class CompletionOutput:
    """coarse (B, C, 3): the coarse stage's points, None for a network without one (FoldingNet);
    dense (B, n_predicted + N, 3): the prediction followed by the input."""

    coarse: torch.Tensor | None
    dense: torch.Tensor


class NetworkConfig(Protocol):
    """What the pipeline needs of any completion architecture's config (completion.networks)."""

    @property
    def n_input(self) -> int: ...
    @property
    def n_predicted(self) -> int: ...
    @property
    def min_input_points(self) -> int: ...
    def to_dict(self) -> dict[str, Any]: ...


class CompletionNetwork(nn.Module):
    """Base of every completion network: `cfg` is its config; forward(partial (B, N, 3)) ->
    CompletionOutput."""

    cfg: NetworkConfig


@dataclass(frozen=True)
class ParameterCount:
    stored: int
    in_use: int


class TokenBatchNorm(nn.BatchNorm1d):
    """BatchNorm1d over channels-last tokens (..., C): statistics over all tokens of the batch."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return super().forward(x.reshape(-1, x.shape[-1])).reshape(x.shape)


def _mlp(sizes: list[int], act: nn.Module, norm_first: bool = False) -> nn.Sequential:
    """Linear layers with `act` between them (and BatchNorm after the first one if norm_first)."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            if norm_first and i == 0:
                layers.append(TokenBatchNorm(b))
            layers.append(act)
    return nn.Sequential(*layers)


def _edge_features(ref: torch.Tensor, query: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """[neighbour - centre, centre] (B, M, k, 2C) for ref (B, N, C), query (B, M, C), idx (B, M,
    k)."""
    neigh = gather_points(ref, idx)
    centre = query.unsqueeze(2).expand_as(neigh)
    return torch.cat([neigh - centre, centre], dim=-1)


class EdgeConv(nn.Module):
    """DGCNN EdgeConv: 1x1 conv on edge features, GroupNorm, LeakyReLU(0.2), max over neighbours."""

    def __init__(self, c_in: int, c_out: int, groups: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(2 * c_in, c_out, 1, bias=False)
        self.norm = nn.GroupNorm(groups, c_out)
        self.act = nn.LeakyReLU(0.2)

    def forward(self, ref: torch.Tensor, query: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        e = _edge_features(ref, query, idx).permute(0, 3, 1, 2)  # B, 2C, M, k
        return self.act(self.norm(self.conv(e))).amax(dim=-1).transpose(1, 2)  # B, M, C_out


class Grouper(nn.Module):
    """Point proxies: (B, N, 3) -> centres (B, c2, 3) and features (B, c2, channels[-1])."""

    def __init__(self, cfg: CompletionConfig) -> None:
        super().__init__()
        c0, c1, c2, c3, c4 = cfg.grouper_channels
        g = cfg.grouper_groups
        self.k = cfg.grouper_k
        self.centres = cfg.grouper_centres
        self.input_conv = nn.Linear(3, c0)
        self.edges = nn.ModuleList(
            [EdgeConv(c0, c1, g), EdgeConv(c1, c2, g), EdgeConv(c2, c3, g), EdgeConv(c3, c4, g)]
        )

    def _downsample(
        self, xyz: torch.Tensor, f: torch.Tensor, n: int, edge: nn.Module
    ) -> tuple[torch.Tensor, torch.Tensor]:
        idx = farthest_point_sample(xyz, n)
        xyz_q, f_q = gather_points(xyz, idx), gather_points(f, idx)
        return xyz_q, edge(f, f_q, knn(xyz_q, xyz, self.k)[1])

    def forward(self, xyz: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        f = self.input_conv(xyz)
        f = self.edges[0](f, f, knn(xyz, xyz, self.k)[1])
        xyz, f = self._downsample(xyz, f, self.centres[0], self.edges[1])
        f = self.edges[2](f, f, knn(xyz, xyz, self.k)[1])
        return self._downsample(xyz, f, self.centres[1], self.edges[3])


def _split_heads(x: torch.Tensor, heads: int) -> torch.Tensor:
    b, n, c = x.shape
    return x.view(b, n, heads, c // heads).transpose(1, 2)


def _merge_heads(x: torch.Tensor) -> torch.Tensor:
    b, h, n, d = x.shape
    return x.transpose(1, 2).reshape(b, n, h * d)


class SelfAttention(nn.Module):
    """Multi-head self-attention; with `offset`, the projection sees x - SA(x)
    (offset-attention)."""

    def __init__(self, dim: int, heads: int, offset: bool) -> None:
        super().__init__()
        self.heads = heads
        self.offset = offset
        self.qkv = nn.Linear(dim, 3 * dim, bias=False)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        q, k, v = (_split_heads(t, self.heads) for t in self.qkv(x).chunk(3, dim=-1))
        sa = _merge_heads(F.scaled_dot_product_attention(q, k, v))
        return self.proj(x - sa if self.offset else sa)


class CrossAttention(nn.Module):
    """Multi-head attention of queries (B, M, C) over memory tokens (B, N, C)."""

    def __init__(self, dim: int, heads: int) -> None:
        super().__init__()
        self.heads = heads
        self.q_map = nn.Linear(dim, dim, bias=False)
        self.k_map = nn.Linear(dim, dim, bias=False)
        self.v_map = nn.Linear(dim, dim, bias=False)
        self.proj = nn.Linear(dim, dim)

    def forward(self, q: torch.Tensor, mem: torch.Tensor) -> torch.Tensor:
        h = self.heads
        out = F.scaled_dot_product_attention(
            _split_heads(self.q_map(q), h),
            _split_heads(self.k_map(mem), h),
            _split_heads(self.v_map(mem), h),
        )
        return self.proj(_merge_heads(out))


class GraphBranch(nn.Module):
    """kNN branch: Linear(2C -> C) + LeakyReLU on edge features, max over neighbours, concatenated
    with the attention output and merged by Linear(2C -> C)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.edge = nn.Sequential(nn.Linear(2 * dim, dim), nn.LeakyReLU(0.2))
        self.merge = nn.Linear(2 * dim, dim)

    def forward(
        self, attn_out: torch.Tensor, ref: torch.Tensor, query: torch.Tensor, idx: torch.Tensor
    ) -> torch.Tensor:
        g = self.edge(_edge_features(ref, query, idx)).amax(dim=2)
        return self.merge(torch.cat([attn_out, g], dim=-1))


class FeedForward(nn.Sequential):
    def __init__(self, dim: int, hidden: int) -> None:
        super().__init__(nn.Linear(dim, hidden), nn.GELU(), nn.Linear(hidden, dim))


class EncoderBlock(nn.Module):
    def __init__(self, cfg: CompletionConfig, graph: bool) -> None:
        super().__init__()
        d = cfg.width
        self.norm1 = nn.LayerNorm(d)
        self.attn = SelfAttention(d, cfg.heads, cfg.uses_offset)
        self.graph = GraphBranch(d) if graph else None
        self.norm2 = nn.LayerNorm(d)
        self.mlp = FeedForward(d, cfg.mlp_hidden)

    def forward(self, x: torch.Tensor, knn_idx: torch.Tensor) -> torch.Tensor:
        h = self.norm1(x)
        a = self.attn(h)
        if self.graph is not None:
            a = self.graph(a, h, h, knn_idx)
        x = x + a
        return x + self.mlp(self.norm2(x))


class DecoderBlock(nn.Module):
    def __init__(self, cfg: CompletionConfig, graph: bool) -> None:
        super().__init__()
        d = cfg.width
        self.norm1 = nn.LayerNorm(d)
        self.self_attn = SelfAttention(d, cfg.heads, cfg.uses_offset)
        self.self_graph = GraphBranch(d) if graph else None
        self.norm_q = nn.LayerNorm(d)
        self.norm_mem = nn.LayerNorm(d)
        self.cross_attn = CrossAttention(d, cfg.heads)
        self.cross_graph = GraphBranch(d) if graph else None
        self.norm2 = nn.LayerNorm(d)
        self.mlp = FeedForward(d, cfg.mlp_hidden)

    def forward(
        self, q: torch.Tensor, mem: torch.Tensor, self_idx: torch.Tensor, cross_idx: torch.Tensor
    ) -> torch.Tensor:
        h = self.norm1(q)
        a = self.self_attn(h)
        if self.self_graph is not None:
            a = self.self_graph(a, h, h, self_idx)
        q = q + a
        hq, hm = self.norm_q(q), self.norm_mem(mem)
        c = self.cross_attn(hq, hm)
        if self.cross_graph is not None:
            c = self.cross_graph(c, hm, hq, cross_idx)
        q = q + c
        return q + self.mlp(self.norm2(q))


class Folding(nn.Module):
    """FoldingNet: per query feature (B, M, C), fold a rows x cols grid in [-e, e]^2 (e =
    `extent`) into 3-D offsets (B, M, G, 3) with two MLPs (C+2)->H->H2->3 and (C+3)->H->H2->3
    (BatchNorm + ReLU; H2 = H/2 unless given), or with the first one only (folds=1, PCN's fine
    decoder).

    The first layer of each MLP is split into a per-query and a per-grid-point term (the same
    affine map as a Linear on the concatenation) so the C-wide part runs once per query, not once
    per point.
    """

    def __init__(
        self,
        dim: int,
        grid: tuple[int, int],
        hidden: int,
        hidden2: int | None = None,
        folds: int = 2,
        extent: float = 1.0,
    ) -> None:
        super().__init__()
        if folds not in (1, 2):
            raise ValueError(f"folds must be 1 or 2, got {folds}")
        rows, cols = grid
        u, v = torch.meshgrid(
            torch.linspace(-extent, extent, rows),
            torch.linspace(-extent, extent, cols),
            indexing="ij",
        )
        self.register_buffer("seed", torch.stack([u, v], dim=-1).reshape(-1, 2), persistent=False)
        h2 = hidden // 2 if hidden2 is None else hidden2
        self.feat1, self.seed1 = nn.Linear(dim, hidden), nn.Linear(2, hidden, bias=False)
        self.tail1 = self._tail(hidden, h2)
        self.feat2 = nn.Linear(dim, hidden) if folds == 2 else None
        self.seed2 = nn.Linear(3, hidden, bias=False) if folds == 2 else None
        self.tail2 = self._tail(hidden, h2) if folds == 2 else None

    @staticmethod
    def _tail(hidden: int, hidden2: int) -> nn.Sequential:
        return nn.Sequential(
            TokenBatchNorm(hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden2),
            TokenBatchNorm(hidden2),
            nn.ReLU(),
            nn.Linear(hidden2, 3),
        )

    def forward(self, feat: torch.Tensor) -> torch.Tensor:
        f1 = self.feat1(feat).unsqueeze(2)  # B, M, 1, H
        fold1 = self.tail1(f1 + self.seed1(self.seed))  # B, M, G, 3
        if self.feat2 is None or self.seed2 is None or self.tail2 is None:
            return fold1
        return self.tail2(self.feat2(feat).unsqueeze(2) + self.seed2(fold1))


class CompletionNet(CompletionNetwork):
    """See the module docstring. forward(partial (B, N, 3)) -> CompletionOutput."""

    cfg: CompletionConfig

    def __init__(self, cfg: CompletionConfig) -> None:
        super().__init__()
        self.cfg = cfg
        d, g = cfg.width, cfg.global_dim
        lrelu = nn.LeakyReLU(0.2)
        self.grouper = Grouper(cfg)
        self.pos_embed = _mlp([3, 128, d], lrelu, norm_first=True)
        self.input_proj = _mlp([cfg.grouper_channels[-1], d, d], lrelu, norm_first=True)
        self.encoder = nn.ModuleList(
            [EncoderBlock(cfg, graph=i == 0) for i in range(cfg.encoder_blocks)]
        )
        self.increase_dim = _mlp([d, g, g], lrelu, norm_first=True)
        self.coarse_pred = _mlp([g, g, 3 * cfg.n_queries], nn.ReLU())
        self.query_mlp = _mlp([g + 3, g, g, d], lrelu)
        self.decoder = nn.ModuleList(
            [DecoderBlock(cfg, graph=i == 0) for i in range(cfg.decoder_blocks)]
        )
        self.rebuild_increase = _mlp([d, g, g], lrelu, norm_first=True)
        self.reduce_map = nn.Linear(g + d + 3, d)
        self.folding = Folding(d, cfg.fold_grid, cfg.fold_hidden)
        self.apply(_init_weights)

    def forward(self, partial: torch.Tensor) -> CompletionOutput:
        cfg = self.cfg
        if (
            partial.dim() != 3
            or partial.shape[-1] != 3
            or partial.shape[1] < cfg.grouper_centres[0]
        ):
            raise ValueError(
                f"partial must be (B, N, 3) with N >= {cfg.grouper_centres[0]} (the network was "
                f"built for N = {cfg.n_input}), got {tuple(partial.shape)}"
            )
        centres, feat = self.grouper(partial)
        pos = self.pos_embed(centres)
        x = self.input_proj(feat)
        enc_knn = knn(centres, centres, cfg.graph_k)[1]
        enc_out = []
        for blk in self.encoder:
            x = blk(x + pos, enc_knn)
            enc_out.append(x)

        global_feat = self.increase_dim(x).amax(dim=1)  # B, G
        b, q_count = partial.shape[0], cfg.n_queries
        coarse = self.coarse_pred(global_feat).view(b, q_count, 3)
        q = self.query_mlp(
            torch.cat([global_feat.unsqueeze(1).expand(-1, q_count, -1), coarse], dim=-1)
        )

        coarse_d = coarse.detach()  # neighbourhoods are index sets: no gradient through them
        self_idx = knn(coarse_d, coarse_d, cfg.graph_k)[1]
        cross_idx = knn(coarse_d, centres, cfg.graph_k)[1]
        nearest_centre = cross_idx[..., 0]
        for i, blk in enumerate(self.decoder):
            if cfg.skip_connections and i < len(enc_out):
                q = q + gather_points(enc_out[i], nearest_centre)
            q = blk(q, x, self_idx, cross_idx)

        rebuild_global = self.rebuild_increase(q).amax(dim=1)
        build = self.reduce_map(
            torch.cat([rebuild_global.unsqueeze(1).expand(-1, q_count, -1), q, coarse], dim=-1)
        )
        predicted = (coarse.unsqueeze(2) + self.folding(build)).reshape(b, -1, 3)

        input_sparse = gather_points(partial, farthest_point_sample(partial, q_count))
        return CompletionOutput(
            coarse=torch.cat([coarse, input_sparse], dim=1),
            dense=torch.cat([predicted, partial], dim=1),
        )


def _init_weights(m: nn.Module) -> None:
    if isinstance(m, nn.Linear):
        nn.init.trunc_normal_(m.weight, std=0.02)
        if m.bias is not None:
            nn.init.zeros_(m.bias)


def count_parameters(model: CompletionNetwork) -> ParameterCount:
    """Stored parameters, and those that receive a gradient in one forward/backward pass (in use).

    The probe runs on a copy, so `model` (weights, BatchNorm statistics, grads) is left untouched.
    """
    probe_model = copy.deepcopy(model).train()
    probe = torch.randn(2, model.cfg.n_input, 3, generator=torch.Generator().manual_seed(0))
    out = probe_model(probe)
    coarse = out.coarse.sum() if out.coarse is not None else 0.0
    (coarse + out.dense.sum()).backward()
    params = list(probe_model.parameters())
    in_use = sum(p.numel() for p in params if p.grad is not None)
    return ParameterCount(stored=sum(p.numel() for p in params), in_use=in_use)
