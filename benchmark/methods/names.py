"""The names of the built-in methods: cheap to import (the CLI's help text), and the keys the
registry in benchmark.methods.registry must have (checked there when it is built)."""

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
