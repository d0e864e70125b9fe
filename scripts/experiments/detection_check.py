"""Check the detector on the benchmark's own partial clouds: every object, poses 0-9.

Run: python scripts/experiments/detection_check.py --poses 10 --seed 0 --scorer antipodal \
         --threads 1 \
         --out results/detection_check
     python scripts/experiments/detection_check.py --poses 1 --seed 0 --scorer cnn --threads 2 \
         --out results/detection_check_cnn

Per (object, pose): settle, observe and segment (benchmark_views), then run the full detector
(the benchmark's DetectorConfig: 500 samples, the table plane; --scorer cnn = the shipped LeNet)
on the segmented cloud.
The check passes when every cloud yields at least one collision-free candidate within the
aperture. Also reports the median time per stage over all clouds (wall clock; the machine's load
average is printed, compare timings only at similar load) and writes OUT.md + OUT.csv.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import os
import sys
from pathlib import Path

from benchmark.run.threads import limit_threads


def _parse() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, required=True)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--threads", type=int, required=True)
    parser.add_argument("--scorer", choices=("cnn", "antipodal"), required=True)
    parser.add_argument("--objects", default="all", help="catalogue selector (all: the ten)")
    parser.add_argument("--out", type=Path, required=True, help="writes OUT.md and OUT.csv")
    return parser.parse_args()


STAGES = ("preprocess", "candidates", "images", "scoring")


def main() -> None:
    args = _parse()
    limit_threads(args.threads)
    import torch

    from benchmark.methods.registry import detector_config
    from benchmark.sim.views import benchmark_views
    from grasping.detector import detect

    torch.set_num_threads(args.threads)
    # The benchmark's own detector settings (table plane included), with the chosen scorer.
    cfg = dataclasses.replace(detector_config(), scorer=args.scorer)
    rows = []
    for view in benchmark_views(args.objects, range(args.poses), args.seed):
        res = detect(view.points_world, view.camera_pos_world, cfg)
        d = res.diagnostics
        rows.append(
            {
                "object": view.spec.name,
                "pose": view.pose_index,
                "points": len(view.points_world),
                "samples": d.samples,
                "feasible": d.kept,
                "grasps": len(res.grasps),
                "best_score": res.grasps[0].score if res.grasps else float("nan"),
                **{s: res.timings[s] for s in STAGES},
                "total_s": sum(res.timings.values()),
                "reason": d.reason or view.snapshot.message,
            }
        )
        r = rows[-1]
        print(
            f"{r['object']} pose {r['pose']}: {r['points']} pts, {r['feasible']} feasible, "
            f"{r['total_s']:.2f} s {r['reason']}",
            flush=True,
        )
    _write(args, rows, cfg, os.getloadavg()[0])


def _write(args, rows, cfg, load: float) -> None:
    import numpy as np

    out = args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_suffix(".csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    failed = [r for r in rows if r["feasible"] == 0]
    med = {s: float(np.median([r[s] for r in rows])) for s in (*STAGES, "total_s")}
    command = "python scripts/experiments/detection_check.py " + " ".join(sys.argv[1:])
    lines = [
        "# Detection check on the benchmark's partial clouds",
        "",
        f"Command: `{command}` (load average at the end: {load:.1f} on {os.cpu_count()} cores)",
        "",
        f"Detector: num_samples {cfg.num_samples}, scorer {cfg.scorer}"
        + (f" (shipped LeNet, {cfg.channels}-channel images)." if cfg.scorer == "cnn" else "."),
        "",
        f"**{len(rows) - len(failed)} / {len(rows)} clouds have at least one feasible candidate**"
        + ("." if not failed else f"; failures: {[(r['object'], r['pose']) for r in failed]}"),
        "",
        "Median seconds per cloud: "
        + ", ".join(f"{s} {med[s]:.3f}" for s in STAGES)
        + f", total {med['total_s']:.3f}.",
        "",
        "| object | pose | points | feasible candidates | best score | total s | note |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['object']} | {r['pose']} | {r['points']} | {r['feasible']} | "
            f"{r['best_score']:.2f} | {r['total_s']:.2f} | {r['reason']} |"
        )
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print(f"wrote {out.with_suffix('.md')}")


if __name__ == "__main__":
    main()
