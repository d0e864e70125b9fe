"""argparse wiring for `bench assets build` and `bench assets fetch` (thin: parse, then call).

Usage from the bench CLI:
    assets = subparsers.add_parser("assets").add_subparsers(dest="assets_command", required=True)
    add_subcommands(assets)
    args = parser.parse_args(); sys.exit(args.func(args))
"""

from __future__ import annotations

import argparse
import dataclasses

from assets.paths import CACHE_ENV, ycb_root

# The build's modules (mujoco, trimesh, coacd) load when a command runs, not with `bench --help`.


def run_build(args: argparse.Namespace) -> int:
    """Build hulls and MJCF for the selected objects; print one line per object."""
    from assets.ycb.build import BuildParams, build_objects
    from assets.ycb.catalog import load_catalog

    given = {"threshold": args.threshold, "max_convex_hull": args.max_convex_hull}
    params = dataclasses.replace(BuildParams(), **{k: v for k, v in given.items() if v is not None})
    catalog = load_catalog(args.ycb_root, args.objects_dir)
    built = build_objects(catalog.select(args.objects), args.cache_dir, params, progress=True)
    for b in built:
        state = "cached" if b.from_cache else f"built in {b.meta['seconds']['total']:.1f} s"
        print(f"{b.spec.id}: {b.meta['hull_count']} hulls, {state} -> {b.mjcf_path}")
    return 0


def run_fetch(args: argparse.Namespace) -> int:
    """Download the YCB meshes that the selected objects need and that are missing."""
    from assets.ycb.catalog import required_ids
    from assets.ycb.download import ensure_objects

    root = ycb_root(args.ycb_root)
    for folder in ensure_objects(required_ids(args.objects), root, args.base_url):
        print(folder)
    return 0


def add_subcommands(subparsers: argparse._SubParsersAction) -> None:
    """Add `build` and `fetch` to an argparse subparsers object (e.g. the one of `bench assets`)."""
    build = subparsers.add_parser("build", help="build collision hulls and MJCF (cached)")
    build.add_argument("--objects", default="all", help="all | ycb | user | comma-separated names")
    build.add_argument("--ycb-root", default=None, help="YCB folder (default: $YCB_ROOT)")
    build.add_argument(
        "--objects-dir",
        default=None,
        help="folder with your objects.csv (default: $SIM3DSGRASP_OBJECTS_DIR)",
    )
    build.add_argument(
        "--cache-dir",
        default=None,
        help=f"build cache (default: ${CACHE_ENV}, else ~/.cache/sim3dsgrasp/build)",
    )
    build.add_argument(
        "--threshold", type=float, default=None, help="coacd (default: BuildParams.threshold)"
    )
    build.add_argument(
        "--max-convex-hull",
        type=int,
        default=None,
        help="hulls per object at most (default: BuildParams.max_convex_hull)",
    )
    build.set_defaults(func=run_build)

    fetch = subparsers.add_parser("fetch", help="download missing YCB meshes (official server)")
    fetch.add_argument("--objects", default="all", help="all | ycb | comma-separated names")
    fetch.add_argument("--ycb-root", default=None, help="YCB folder (default: $YCB_ROOT)")
    fetch.add_argument("--base-url", default=None, help="mirror (default: $YCB_BASE_URL/official)")
    fetch.set_defaults(func=run_fetch)
