"""The names of the built-in methods and their grammar: cheap to import (the CLI's help text, the
readers of a run folder), and the keys the registry in benchmark.methods.registry must have
(checked there when it is built)."""

import re

DEFAULT_METHODS: tuple[str, ...] = ("gpd", "gpd+completion")
BUILTIN_METHODS: tuple[str, ...] = (
    "gpd",
    "gpd+completion",
    "gpd+completion+aware",
    "gpd+oracle",
    "gpd+oracle-hulls",
    "gpd+oracle+aware",
    "gpd+mirror",
    "gpd+completion+carve",
)
# Oracles also come with any noise and surface: gpd+oracle@<sigma>mm, -hulls, +aware.
ORACLE_PATTERN = "gpd+oracle[-hulls][@<sigma>mm][+aware]"

# ORACLE_PATTERN as a regular expression.
ORACLE_NAME = re.compile(
    r"^gpd\+oracle(?P<hulls>-hulls)?(?:@(?P<mm>\d+(?:\.\d+)?)mm)?(?P<aware>\+aware)?$"
)


def oracle_noise_mm(name: str) -> float | None:
    """The noise sigma (mm) of a visual-surface oracle method name (0 for `gpd+oracle`), else
    None (not an oracle, or the hull oracle)."""
    match = ORACLE_NAME.match(name)
    if match is None or match["hulls"] or match["aware"]:
        return None
    return float(match["mm"] or 0.0)
