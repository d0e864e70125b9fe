"""Flags and argument types that several `bench` commands share."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from assets.errors import UserError
from assets.paths import DataPaths

# What argparse's add_subparsers returns (its class is private).
Subparsers = Any


class UsageError(UserError):
    """Bad input from the command line (flags that do not fit together); says how to fix it."""


def pose_index(text: str) -> int:
    """argparse type of --pose: an integer >= 0."""
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {value}")
    return value


def add_trial_flags(parser: argparse.ArgumentParser, seed: bool = True) -> None:
    """--object and --pose (and --seed): which object, where, under which seed."""
    parser.add_argument("--object", required=True, help="object name, alias or YCB id")
    parser.add_argument("--pose", type=pose_index, required=True, help="pose index (0, 1, ...)")
    if seed:
        parser.add_argument("--seed", type=int, default=0, help="seed of poses and noise")


def add_data_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--ycb-root",
        type=Path,
        default=None,
        help="YCB folder in the official layout (default: $YCB_ROOT or ~/.cache/sim3dsgrasp/ycb)",
    )
    parser.add_argument(
        "--cache-dir",
        type=Path,
        default=None,
        help="asset build cache (default: $SIM3DSGRASP_CACHE or ~/.cache/sim3dsgrasp/build)",
    )
    parser.add_argument(
        "--objects-dir",
        type=Path,
        default=None,
        help="folder with your objects.csv (name,mesh,mass_kg,friction): your own meshes as "
        "objects, and mass/friction overrides of YCB objects (default: $SIM3DSGRASP_OBJECTS_DIR)",
    )


def data_paths(args: argparse.Namespace) -> DataPaths:
    """The --ycb-root, --cache-dir and --objects-dir of a command (add_data_flags)."""
    return DataPaths(args.ycb_root, args.cache_dir, args.objects_dir)
