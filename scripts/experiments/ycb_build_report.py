"""Build the benchmark objects from scratch and write assets/ycb/BUILD_REPORT.md.

Per object: hull count, build time, and hull fidelity (hull/mesh volume, surface distances). Then a
comparison of coacd settings on the concave objects (--compare), which is how the defaults in
`BuildParams` were chosen. Each build goes into a fresh temporary cache, so times are cold builds;
timings are single runs (a mug build takes ~30 s; pass --repeats for medians).

    OMP_NUM_THREADS=2 python scripts/experiments/ycb_build_report.py [--objects all] \
        [--compare mug,clamp]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
from collections.abc import Sequence
from pathlib import Path

from assets.ycb.build import BuildParams, build_object
from assets.ycb.catalog import ObjectSpec, load_catalog

REPO = Path(__file__).resolve().parents[1]

VARIANTS: dict[str, BuildParams] = {
    "default (fast search)": BuildParams(),
    "coacd's own search (res 2000, mcts 20/150/3)": BuildParams(
        resolution=2000, mcts_nodes=20, mcts_iterations=150, mcts_max_depth=3
    ),
    "threshold 0.07, max 24 hulls": BuildParams(threshold=0.07, max_convex_hull=24),
}


def _cold_build(spec: ObjectSpec, params: BuildParams, repeats: int) -> tuple[dict, float]:
    """Build `repeats` times into fresh caches; the last build's meta and the median seconds."""
    seconds = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as cache:
            meta = build_object(spec, Path(cache), params).meta
            seconds.append(meta["seconds"]["total"])
    return meta, statistics.median(seconds)


def _fmt(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def _row(label: str, meta: dict, seconds: float) -> str:
    fid = meta["fidelity"]
    cells = [
        label,
        str(meta["hull_count"]),
        f"{seconds:.1f}",
        f"{meta['seconds']['coacd']:.1f}",
        _fmt(fid["hull_to_mesh_volume"], ".2f"),
        f"{fid['chamfer_mm']:.2f}",
        f"{fid['mesh_to_hull_mean_mm']:.2f}",
        f"{fid['hull_to_mesh_mean_mm']:.2f}",
        f"{fid['hausdorff_mm']:.1f}",
    ]
    return "| " + " | ".join(cells) + " |"


_HEADER = (
    "| {first} | hulls | build s | coacd s | hull/mesh volume | Chamfer mm "
    "| mesh->hull mm | hull->mesh mm | Hausdorff mm |\n|---|---|---|---|---|---|---|---|---|"
)


def report(objects: str, compare: Sequence[str], repeats: int, ycb_root: Path | None) -> str:
    catalog = load_catalog(ycb_root)
    params = BuildParams()
    lines = [
        "# YCB build report",
        "",
        "Produced by `scripts/experiments/ycb_build_report.py` (cold builds into a fresh cache; "
        f"median of {repeats} run(s)). Machine: {os.cpu_count()} CPUs, "
        f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}, "
        f"load average before: {', '.join(f'{x:.1f}' for x in os.getloadavg())} (other jobs on "
        "the machine inflate the times).",
        "",
        f"Default `BuildParams`: `{params}`.",
        "",
        "Fidelity: hull/mesh volume is the hulls' summed volume over the closed mesh's volume "
        "(- when the scan is open); distances are from 5000 points sampled on one surface to a "
        "200k-point sample of the other (floor ~0.3 mm); hull->mesh uses only the outer surface "
        "of the hull union (faces buried inside another hull are dropped); Chamfer is the mean "
        "of both directions.",
        "",
        "## Benchmark objects, default parameters",
        "",
        _HEADER.format(first="object"),
    ]
    total = 0.0
    for spec in catalog.select(objects):
        meta, seconds = _cold_build(spec, params, repeats)
        total += seconds
        lines.append(_row(f"{spec.name} ({spec.id})", meta, seconds))
        print(lines[-1], flush=True)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    lines += ["", f"Total build time: {total:.0f} s (load average after: {load}).", ""]
    for name in compare:
        spec = catalog.resolve(name)
        lines += [f"## coacd settings compared on {spec.id}", "", _HEADER.format(first="variant")]
        for label, variant in VARIANTS.items():
            meta, seconds = _cold_build(spec, variant, repeats)
            lines.append(_row(label, meta, seconds))
            print(lines[-1], flush=True)
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", default="all", help="catalogue selector (default: all)")
    parser.add_argument("--compare", default="mug", help="comma-separated objects for variants")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--ycb-root", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=REPO / "assets" / "ycb" / "BUILD_REPORT.md")
    args = parser.parse_args()
    compare = [c for c in args.compare.split(",") if c.strip()]
    text = report(args.objects, compare, args.repeats, args.ycb_root)
    args.out.write_text(text + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
