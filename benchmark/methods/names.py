"""The names of the built-in methods and their grammar: cheap to import (the CLI's help text, the
readers of a run folder), and the keys the registry in benchmark.methods.registry must have
(checked there when it is built)."""

import re

from assets.errors import UserError
from completion.leaderboard import load_plan


class MethodError(UserError, ValueError):
    """A method spec that cannot be resolved, or a method whose file is missing."""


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
    # The completion leaderboard's networks (completion/checkpoints/leaderboard/plan.toml).
    *(network.method for network in load_plan().networks),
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


def is_builtin(name: str) -> bool:
    """Whether `name` is a built-in method's (a plug-in may not take it: its rows would pass as
    the built-in's)."""
    return name in BUILTIN_METHODS or ORACLE_NAME.match(name) is not None


def spec_source(spec: str) -> str:
    """Where the method of a spec comes from, as run.json records it: "built-in", a plug-in's
    "module:factory", or "entry point NAME"."""
    name, sep, target = spec.partition("=")
    if sep:
        return target.strip()
    return "built-in" if is_builtin(name.strip()) else f"entry point {name.strip()}"


def check_plugin_name(name: str, target: str) -> None:
    """Refuse a plug-in (NAME=target) under a built-in method's name."""
    if is_builtin(name):
        raise MethodError(
            f"method name {name!r} is a built-in method's: give the plug-in {target} another "
            f"name (e.g. my-{name}={target})"
        )


def parse_method_specs(text: str) -> list[str]:
    """Comma-separated specs -> list (no duplicates by name, no plug-in under a built-in name)."""
    specs = [s.strip() for s in text.split(",") if s.strip()]
    if not specs:
        raise MethodError("--methods is empty: give e.g. gpd,gpd+completion")
    names = [s.partition("=")[0].strip() for s in specs]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise MethodError(f"method(s) given twice: {', '.join(dupes)}")
    for spec in specs:
        name, sep, target = spec.partition("=")
        if sep:
            check_plugin_name(name.strip(), target.strip())
    return specs
