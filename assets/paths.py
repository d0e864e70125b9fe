"""Where the project finds its external data: the YCB folder, the user's objects, the build cache.

Each comes from an explicit argument first, then an environment variable, then a default, so
that a CLI flag, a test fixture and a user's shell all use the same lookup.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

YCB_ROOT_ENV = "YCB_ROOT"
CACHE_ENV = "SIM3DSGRASP_CACHE"
OBJECTS_DIR_ENV = "SIM3DSGRASP_OBJECTS_DIR"
DEFAULT_YCB_ROOT = Path.home() / ".cache" / "sim3dsgrasp" / "ycb"
DEFAULT_CACHE = Path.home() / ".cache" / "sim3dsgrasp" / "build"


def ycb_root(override: str | os.PathLike[str] | None = None) -> Path:
    """The YCB folder in the official layout `<id>_<name>/google_16k/textured.obj`.

    Order: `override`, then `$YCB_ROOT`, then `~/.cache/sim3dsgrasp/ycb` (where the downloader
    puts missing objects).
    """
    if override is not None:
        return Path(override).expanduser().resolve()
    env = os.environ.get(YCB_ROOT_ENV)
    return Path(env).expanduser().resolve() if env else DEFAULT_YCB_ROOT


def objects_dir(override: str | os.PathLike[str] | None = None) -> Path | None:
    """The user's object folder (objects.csv + meshes, see `assets.ycb.user_table`), or None.

    Order: `override`, then `$SIM3DSGRASP_OBJECTS_DIR`; None (no user objects) when neither is set.
    """
    if override is not None:
        return Path(override).expanduser().resolve()
    env = os.environ.get(OBJECTS_DIR_ENV)
    return Path(env).expanduser().resolve() if env else None


def cache_dir(override: str | os.PathLike[str] | None = None) -> Path:
    """The build cache (cleaned meshes, coacd hulls, MJCF fragments), keyed by content hash."""
    if override is not None:
        return Path(override).expanduser().resolve()
    env = os.environ.get(CACHE_ENV)
    return Path(env).expanduser().resolve() if env else DEFAULT_CACHE


@dataclass(frozen=True)
class DataPaths:
    """The three folders a run reads from, as given (None = the environment's or the default:
    ycb_root(), cache_dir(), objects_dir() above): the YCB meshes, the build cache, and the
    user's objects.csv folder."""

    ycb_root: Path | None = None
    cache_dir: Path | None = None
    objects_dir: Path | None = None
