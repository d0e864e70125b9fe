"""What a method is (a completer and a detector), the names of the built-in ones and their grammar,
the registry that resolves a name (or a `module:factory`, or an entry point of the group
`sim3dsgrasp.methods`) to a Method, and the completion + detection pipeline of one cloud.

May import torch, `completion`, `grasping`, `benchmark.sim` and `benchmark.results`; its names
(`benchmark.methods.names`) import nothing heavy, so readers of a run can parse them.
"""

from typing import Any

# The public face of the registry, loaded on first use: `from benchmark.methods import
# network_method` works, while `benchmark.methods.names` (all a run reader needs) stays cheap.
_PUBLIC = (
    "COMPLETION_CHECKPOINT",
    "CompletionContext",
    "Method",
    "MethodError",
    "aware_detector",
    "default_detector",
    "detector_config",
    "network_method",
    "resolve_method",
)
__all__ = list(_PUBLIC)


def __getattr__(name: str) -> Any:
    if name in _PUBLIC:
        from benchmark.methods import registry

        return getattr(registry, name)
    raise AttributeError(f"module 'benchmark.methods' has no attribute {name!r}")
