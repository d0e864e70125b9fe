"""Benchmark the GPD-like detector on the benchmark's own clouds: seconds per stage.

Run (with MENAGERIE_ROOT, YCB_ROOT and MUJOCO_GL=egl set):
    python scripts/timing/detection.py --poses 1 --runs 3 --setups 1x1 1x2 \
        --out results/detection_bench

Clouds: for each benchmark object (--objects, default the ten) and pose 0..K-1 of --seed, the
segmented partial cloud, as the benchmark sees it (benchmark.sim.views.benchmark_views).
Detector: the benchmark's own settings (benchmark.methods.detector_config(): the default hand
search, its sample count (or --samples) and its LeNet, the table plane) with the CNN in --dtype.
Setups "TxW": T torch threads and W worker processes (DetectorConfig.workers: the samples are
dealt out to W processes that search and score their hands; numpy holds the GIL, so threads
would not help). 1x1 is how the benchmark's worker processes run; on 2 cores, 1x2 gives the
detector both cores. The pool of a setup is started by one warm-up detection before timing.
Timing: the setups take turns on each cloud (for each of --runs rounds, every setup detects
once), so a slow spell of a shared machine hits them alike; the median per stage (preprocess,
candidates, images, scoring; wall-clock seconds, shares of the wall time, see
grasping.detector.DetectionResult) and of the wall time of detect() per cloud, then the median
over the clouds. "vs first" is the median over clouds of the ratio of a setup's time to the
first setup's: steadier than the absolute times, which drift by +-30% on a shared machine.
With --compare float32 (default) each cloud is also detected once with a float32 CNN, and the
output says how many of the top-5 hands (and the top-1) are the same.
Writes OUT.md and OUT.csv (one row per cloud and setup).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from benchmark.run.threads import limit_threads

if TYPE_CHECKING:
    import numpy as np

    from grasping.detector import DetectorConfig
    from grasping.grasp import Grasp

STAGES = ("preprocess", "candidates", "images", "scoring")


def _setup(text: str) -> tuple[int, int]:
    threads, _, workers = text.partition("x")
    try:
        t, w = int(threads), int(workers)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"setup must be THREADSxWORKERS, e.g. 1x2: {text!r}"
        ) from None
    if t < 1 or w < 1:
        raise argparse.ArgumentTypeError(f"threads and workers must be at least 1: {text!r}")
    return t, w


def _parse() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=1, help="poses 0..K-1 of each object")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--objects", default="all", help="catalogue selector (all: the ten)")
    parser.add_argument("--samples", type=int, default=None, help="default: the search's own")
    parser.add_argument(
        "--setups",
        type=_setup,
        nargs="+",
        default=[(1, 1), (1, 2)],
        help="torch threads x workers, e.g. 1x1 2x1 1x2",
    )
    parser.add_argument("--image-batch", type=int, default=None, help="default: the config's")
    parser.add_argument("--dtype", choices=("auto", "float32", "bfloat16"), default="auto")
    parser.add_argument("--runs", type=int, default=3, help="timed detections per cloud")
    parser.add_argument("--compare", choices=("float32", "none"), default="float32")
    parser.add_argument("--out", type=Path, default=Path("results/detection_bench"))
    return parser.parse_args()


def _clouds(selector: str, poses: int, seed: int) -> list[tuple[str, int, np.ndarray, np.ndarray]]:
    """(object name, pose, points_world (N, 3), camera_pos_world (3,)) of every non-empty cloud."""
    from benchmark.sim.views import benchmark_views

    out = []
    for view in benchmark_views(selector, range(poses), seed):
        name, pose = view.spec.name, view.pose_index
        if len(view.points_world) == 0:
            print(f"{name} pose {pose}: skipped, {view.snapshot.message}", flush=True)
            continue
        out.append((name, pose, view.points_world, view.camera_pos_world))
    return out


def _hand(g: Grasp) -> tuple:
    """A hashable identity of a grasp's hand (pose and width, not its score)."""
    return (*g.position_world.round(9), *g.rotation_world.ravel().round(9), round(g.width_m, 9))


def _agreement(grasps: list[Grasp], reference: list[Grasp]) -> tuple[int, bool]:
    """(how many of the top 5 hands are also in reference's top 5, same top-1)."""
    top, ref = [_hand(g) for g in grasps[:5]], [_hand(g) for g in reference[:5]]
    return len(set(top) & set(ref)), bool(top and ref and top[0] == ref[0])


def main() -> None:
    args = _parse()
    # Thread limits must be set before numpy / torch load their thread pools.
    max_threads = max(t for t, _ in args.setups)
    limit_threads(max_threads)
    import numpy as np
    import torch

    from benchmark.methods.registry import detector_config
    from grasping.detector import detect

    base = dataclasses.replace(detector_config(), cnn_dtype=args.dtype)
    if args.samples is not None:
        base = dataclasses.replace(base, num_samples=args.samples)
    if args.image_batch is not None:
        base = dataclasses.replace(base, image_batch=args.image_batch)
    if base.scorer != "cnn":
        raise SystemExit("the LeNet weights are missing: this benchmark times the CNN")
    t0 = time.perf_counter()
    clouds = _clouds(args.objects, args.poses, args.seed)
    print(f"{len(clouds)} clouds in {time.perf_counter() - t0:.0f} s", flush=True)
    load_start = os.getloadavg()[0]
    cfgs = {(t, w): dataclasses.replace(base, workers=w) for t, w in args.setups}
    for (threads, _), cfg in cfgs.items():
        torch.set_num_threads(threads)
        detect(clouds[0][2], clouds[0][3], cfg)  # warm-up: weights, oneDNN kernels, the pool
    rows = []
    for name, pose, points, camera in clouds:
        results = {setup: [] for setup in cfgs}
        walls = {setup: [] for setup in cfgs}
        for _ in range(args.runs):
            for (threads, workers), cfg in cfgs.items():
                torch.set_num_threads(threads)
                t0 = time.perf_counter()
                results[threads, workers].append(detect(points, camera, cfg))
                walls[threads, workers].append(time.perf_counter() - t0)
        first_setup, first_total = next(iter(cfgs)), None
        for (threads, workers), mine in results.items():
            res = mine[0]
            total = float(np.median(walls[threads, workers]))
            first_total = total if first_total is None else first_total
            row = {
                "setup": f"{threads}x{workers}",
                "object": name,
                "pose": pose,
                "points": len(points),
                "n_candidates": res.diagnostics.kept,
                **{s: float(np.median([r.timings[s] for r in mine])) for s in STAGES},
                "total_s": total,
                "vs_first": total / first_total,
                "best_score": res.grasps[0].score if res.grasps else float("nan"),
                "same_as_first": _agreement(res.grasps, results[first_setup][0].grasps)[0],
            }
            if args.compare == "float32" and (threads, workers) == first_setup:
                ref = detect(points, camera, dataclasses.replace(cfg, cnn_dtype="float32"))
                row["float32_total_s"] = sum(ref.timings.values())
                row["top5_same"], row["top1_same"] = _agreement(res.grasps, ref.grasps)
            rows.append(row)
            print(
                f"{row['setup']} {name} pose {pose}: {row['n_candidates']} candidates, "
                + ", ".join(f"{s} {row[s]:.3f}" for s in STAGES)
                + f", total {row['total_s']:.3f} s",
                flush=True,
            )
    _write(args, rows, base, load_start, os.getloadavg()[0])


def _write(
    args: argparse.Namespace,
    rows: list[dict],
    cfg: DetectorConfig,
    load_start: float,
    load_end: float,
) -> None:
    import numpy as np
    import torch

    from grasping.classifier import native_bfloat16

    out = args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    fields = list(dict.fromkeys(k for r in rows for k in r))
    with open(out.with_suffix(".csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    setups = list(dict.fromkeys(r["setup"] for r in rows))
    first = [r for r in rows if r["setup"] == setups[0]]
    counts = [r["n_candidates"] for r in first]
    effective = cfg.to_dict()["cnn_dtype_effective"]
    command = "python scripts/timing/detection.py " + " ".join(sys.argv[1:])
    lines = [
        "# GPD-like detector timing on the benchmark's partial clouds",
        "",
        f"Command: `{command}`",
        "",
        f"Machine: {os.cpu_count()} cores, load average {load_start:.2f} at the start and "
        f"{load_end:.2f} at the end (other jobs share the cores: compare at similar load); "
        f"torch {torch.__version__}, native bfloat16: {native_bfloat16()}.",
        "",
        f"Detector: benchmark.methods.detector_config() with num_samples {cfg.num_samples}, "
        f"LeNet {cfg.classifier_weights or 'shipped'}, cnn_dtype {cfg.cnn_dtype} "
        f"(ran as {effective}), image_batch {cfg.image_batch}. {len(first)} clouds "
        f"(poses 0..{args.poses - 1}, seed {args.seed}), "
        f"{args.runs} timed rounds each (the setups take turns) after one warm-up per setup.",
        "",
        f"Candidates per cloud: median {np.median(counts):.0f}, min {min(counts)}, "
        f"max {max(counts)}.",
        "",
        "Median over clouds of the per-cloud median wall-clock seconds (setup = torch threads x "
        "worker processes; vs first = median ratio to the first setup on the same cloud):",
        "",
        "| setup | preprocess | candidates | images | scoring | total | vs first | <= 0.5 s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    keys = (*STAGES, "total_s", "vs_first")
    for setup in setups:
        mine = [r for r in rows if r["setup"] == setup]
        med = {k: float(np.median([r[k] for r in mine])) for k in keys}
        verdict = "yes" if med["total_s"] <= 0.5 else "no"
        cells = " | ".join(f"{med[k]:.3f}" if k != "vs_first" else f"{med[k]:.2f}" for k in keys)
        lines.append(f"| {setup} | {cells} | {verdict} |")
    same = [r["same_as_first"] for r in rows if r["setup"] != setups[0]]
    lines += [
        "",
        f"Every setup's top-5 hands equal the first setup's: {sum(s == 5 for s in same)} / "
        f"{len(same)} (cloud, setup) pairs.",
        "",
    ]
    if "top5_same" in first[0]:
        top5 = [r["top5_same"] for r in first]
        top1 = sum(r["top1_same"] for r in first)
        ref = float(np.median([r["float32_total_s"] for r in first]))
        lines += [
            f"Against a float32 CNN (setup {setups[0]}, one run per cloud, median total "
            f"{ref:.3f} s): the top-1 hand is the same on {top1} / {len(first)} clouds; "
            f"{sum(top5)} / {5 * len(first)} of the top-5 hands are the same (per cloud: {top5}).",
            "",
        ]
    header = ["object", "pose", "points", "n_candidates"]
    lines += [
        "Per cloud: total seconds per setup.",
        "",
        "| " + " | ".join(header + setups) + " |",
        "|---" * (len(header) + len(setups)) + "|",
    ]
    for r in first:
        totals = [
            f"{x['total_s']:.3f}"
            for x in rows
            if (x["object"], x["pose"]) == (r["object"], r["pose"])
        ]
        lines.append("| " + " | ".join([str(r[k]) for k in header] + totals) + " |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print(f"wrote {out.with_suffix('.md')} and .csv")


if __name__ == "__main__":
    main()
