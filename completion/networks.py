"""The completion architectures by name: how a checkpoint says which network its weights are for.

- "3dsgrasp": the 3DSGrasp network (completion/model.py) and its Table II variants A-D (A is the
  PoinTr-like baseline), sizes "small" and "paper";
- "pcn": PCN (completion/pcn.py), sizes "small" and "paper";
- "foldingnet": FoldingNet (completion/foldingnet.py), sizes "small" and "paper".

Every network maps a normalised partial (B, N, 3) to a `CompletionOutput` whose dense cloud is
its `cfg.n_predicted` points followed by the input. A checkpoint stores "architecture" beside
"config" (checkpoints without it are 3DSGrasp ones, the format before the other networks).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from completion.config import VARIANTS, CompletionConfig
from completion.foldingnet import FoldingNet, FoldingNetConfig
from completion.model import CompletionNet, CompletionNetwork, NetworkConfig
from completion.pcn import PCN, PCNConfig

DEFAULT_ARCHITECTURE = "3dsgrasp"
SIZES: tuple[str, ...] = ("small", "paper")


@dataclass(frozen=True)
class Architecture:
    """One network family: its config class (with `small()`, `paper()`, `from_dict()`), its
    module, whether it has Table II variants."""

    config_cls: Any
    module: Callable[[Any], CompletionNetwork]
    has_variants: bool = False


ARCHITECTURES: dict[str, Architecture] = {
    "3dsgrasp": Architecture(CompletionConfig, CompletionNet, has_variants=True),
    "pcn": Architecture(PCNConfig, PCN),
    "foldingnet": Architecture(FoldingNetConfig, FoldingNet),
}


def _architecture(name: str) -> Architecture:
    if name not in ARCHITECTURES:
        raise ValueError(f"unknown architecture {name!r}: choose one of {', '.join(ARCHITECTURES)}")
    return ARCHITECTURES[name]


def network_config(architecture: str, size: str, variant: str | None = None) -> NetworkConfig:
    """The config of `architecture` at `size` ("small" or "paper"); `variant` ("A".."D") only for
    3dsgrasp (default D)."""
    arch = _architecture(architecture)
    if size not in SIZES:
        raise ValueError(f"size must be one of {SIZES}, got {size!r}")
    if not arch.has_variants:
        if variant is not None:
            raise ValueError(f"architecture {architecture!r} has no variants (got {variant!r})")
        return getattr(arch.config_cls, size)()
    if variant is not None and variant not in VARIANTS:
        raise ValueError(f"variant must be one of {sorted(VARIANTS)}, got {variant!r}")
    return getattr(arch.config_cls, size)().with_variant(variant or "D")


def config_from_dict(architecture: str, config: dict[str, Any]) -> NetworkConfig:
    """A checkpoint's config dict as the config of its architecture."""
    return _architecture(architecture).config_cls.from_dict(config)


def architecture_of(config: NetworkConfig) -> str:
    """The architecture name of a config object."""
    for name, arch in ARCHITECTURES.items():
        if type(config) is arch.config_cls:
            return name
    raise ValueError(f"no architecture has configs of type {type(config).__name__}")


def build_network(config: NetworkConfig) -> CompletionNetwork:
    """A freshly initialised network for `config` (weights from torch's current RNG)."""
    return ARCHITECTURES[architecture_of(config)].module(config)


def checkpoint_config(ckpt: dict[str, Any]) -> NetworkConfig:
    """The network config a checkpoint dict (model.pt or checkpoint.pt) was written for."""
    return config_from_dict(ckpt.get("architecture", DEFAULT_ARCHITECTURE), ckpt["config"])
