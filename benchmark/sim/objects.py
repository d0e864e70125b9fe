"""Which objects a command means, and their simulation assets: a selector or a name looked up in
the catalogue (YCB, proxies, the user's objects.csv), missing YCB meshes fetched, then built or
loaded from the cache (assets.ycb.build)."""

from __future__ import annotations

import contextlib
from pathlib import Path

from assets import paths
from assets.paths import DataPaths
from assets.ycb.build import BuildParams, BuiltObject, build_object
from assets.ycb.catalog import ObjectSpec, UnknownObjectError, load_catalog, required_ids
from assets.ycb.download import ensure_objects


def fetch_missing(selector: str, ycb_root: Path | None = None) -> Path:
    """Download the YCB meshes that `selector` ("all", "ycb", "user" or names) needs and the
    folder lacks, from the official server (as mujoco-menagerie does for the robot). Returns the
    YCB folder.

    Names that are not YCB objects (the user's objects, typos) are left for the catalogue, which
    knows the user's objects and rejects the rest with the list of valid names.
    """
    root = paths.ycb_root(ycb_root)
    ids: list[str] = []
    for part in selector.split(","):
        with contextlib.suppress(UnknownObjectError):
            ids += required_ids(part)
    ensure_objects(list(dict.fromkeys(ids)), root, progress=True)
    return root


def resolve_objects(selector: str, paths: DataPaths = DataPaths()) -> list[ObjectSpec]:  # noqa: B008
    """The catalogue objects of `selector` (with the user's objects.csv in paths.objects_dir,
    default $SIM3DSGRASP_OBJECTS_DIR), fetching missing YCB meshes first."""
    return load_catalog(fetch_missing(selector, paths.ycb_root), paths.objects_dir).select(selector)


def resolve_and_build(
    name: str,
    paths: DataPaths = DataPaths(),  # noqa: B008 (frozen dataclass: immutable default)
    params: BuildParams | None = None,
) -> tuple[ObjectSpec, BuiltObject]:
    """Look one object up (fetching its mesh if missing; user objects from paths.objects_dir) and
    build or load its simulation asset."""
    spec = load_catalog(fetch_missing(name, paths.ycb_root), paths.objects_dir).resolve(name)
    return spec, build_object(spec, paths.cache_dir, params or BuildParams())
