"""Sizes and switches of the 3DSGrasp completion network (`CompletionConfig`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, TypeVar

C = TypeVar("C")

# Table II of the paper: A baseline PoinTr, B + skip connections, C + offset-attention, D both.
VARIANTS: dict[str, tuple[bool, bool]] = {
    "A": (False, False),
    "B": (False, True),
    "C": (True, False),
    "D": (True, True),
}


@dataclass(frozen=True)
class CompletionConfig:
    """All sizes of the network. Points are in the partial's normalised frame (unit ball).

    Output counts: coarse = 2 * n_queries (predicted + FPS of the input), dense = n_predicted +
    n_input with n_predicted = n_queries * fold_grid[0] * fold_grid[1].

    offset_attention: encoder self-attention and decoder self-attention use offset-attention
    (PCT): proj(LN(x) - SA(LN(x))) instead of proj(SA(LN(x))). offset_subtraction=False reproduces
    the authors' later public clean-up, which comments the subtraction out, i.e. offset-attention
    degenerates to standard attention; the effective switch is `uses_offset`.
    skip_connections: encoder block i's output is added to decoder block i's input (see model.py).
    """

    n_input: int = 2048
    grouper_centres: tuple[int, int] = (512, 128)
    grouper_k: int = 16
    grouper_channels: tuple[int, int, int, int, int] = (8, 32, 64, 64, 128)
    grouper_groups: int = 4
    width: int = 384
    heads: int = 6
    mlp_hidden: int = 768
    encoder_blocks: int = 6
    decoder_blocks: int = 8
    graph_k: int = 8
    n_queries: int = 96
    global_dim: int = 1024
    fold_grid: tuple[int, int] = (8, 8)
    fold_hidden: int = 256
    offset_attention: bool = True
    offset_subtraction: bool = True
    skip_connections: bool = True

    def __post_init__(self) -> None:
        if self.width % self.heads:
            raise ValueError(f"width {self.width} must be divisible by heads {self.heads}")
        c1, c2 = self.grouper_centres
        if not self.n_input >= c1 >= c2 >= self.graph_k:
            raise ValueError(
                f"need n_input >= grouper_centres[0] >= grouper_centres[1] >= graph_k, got "
                f"{self.n_input}, {self.grouper_centres}, {self.graph_k}"
            )
        if self.n_queries > self.n_input:
            raise ValueError(f"n_queries {self.n_queries} exceeds n_input {self.n_input}")

    @property
    def n_predicted(self) -> int:
        return self.n_queries * self.fold_grid[0] * self.fold_grid[1]

    @property
    def n_dense(self) -> int:
        return self.n_predicted + self.n_input

    @property
    def n_coarse(self) -> int:
        return 2 * self.n_queries

    @property
    def uses_offset(self) -> bool:
        return self.offset_attention and self.offset_subtraction

    @classmethod
    def paper(cls, variant: str = "D") -> CompletionConfig:
        """The published sizes (~31 M parameters): 2048 in, 96 + 96 coarse, 6144 + 2048 dense."""
        return cls().with_variant(variant)

    @classmethod
    def small(cls, variant: str = "D") -> CompletionConfig:
        """CPU-trainable: width 128, 4 + 4 blocks, 256 -> 64 centres, 64 queries x 8 x 12 grid.

        Dense output keeps the paper's counts: 64 * 96 = 6144 predicted + 2048 input = 8192.
        """
        return cls(
            grouper_centres=(256, 64),
            width=128,
            heads=4,
            mlp_hidden=256,
            encoder_blocks=4,
            decoder_blocks=4,
            n_queries=64,
            global_dim=512,
            fold_grid=(8, 12),
            fold_hidden=64,
        ).with_variant(variant)

    def with_variant(self, variant: str) -> CompletionConfig:
        """This config with the Table II switches of variant "A".."D"."""
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {sorted(VARIANTS)}, got {variant!r}")
        offset, skip = VARIANTS[variant]
        return dataclasses.replace(self, offset_attention=offset, skip_connections=skip)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CompletionConfig:
        """Inverse of `to_dict` (JSON turns tuples into lists)."""
        return config_from_dict(cls, d)

    @property
    def min_input_points(self) -> int:
        """The fewest distinct observed points a completion needs (the kNN graphs' k)."""
        return self.graph_k


def config_from_dict(cls: type[C], d: dict[str, Any]) -> C:
    """A frozen config dataclass `cls` from its `dataclasses.asdict` form (JSON turns tuples into
    lists); an unknown field is a ValueError naming it."""
    fields = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = set(d) - fields
    if unknown:
        raise ValueError(f"unknown {cls.__name__} fields {sorted(unknown)}")
    kwargs: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
    return cls(**kwargs)
