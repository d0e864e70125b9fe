"""Check `bench scene` on every benchmark object at poses 0-9 (issue: >500 points, IoU >= 0.9).

    python scripts/experiments/scene_check.py [--objects all] [--poses 10] [--seed 0] [--noise d430]

Writes results/scene_check.md (and .csv) and exits 1 if any pose misses either threshold.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from benchmark.results.files import markdown_table
from benchmark.sim.views import benchmark_views
from benchmark.sim.world import WorldConfig

MIN_POINTS = 500
MIN_IOU = 0.9


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--objects", default="all")
    parser.add_argument("--poses", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--noise", default="d430", choices=("d430", "none"))
    parser.add_argument("--out", type=Path, default=Path("results/scene_check"))
    args = parser.parse_args()

    config = WorldConfig(noise=args.noise)
    rows = []
    for view in benchmark_views(args.objects, range(args.poses), args.seed, config):
        snap = view.snapshot
        rows.append(
            {
                "object": view.spec.name,
                "pose": view.pose_index,
                "points": len(snap.perception.object_cloud),
                "iou": round(snap.perception.segmentation_iou, 4),
                "settle_s": round(snap.settle.time_s, 3),
                "perception_ms": round(1000 * snap.timings_s["perception_total"], 1),
                "message": snap.message,
            }
        )
        print(rows[-1], flush=True)
    table = pd.DataFrame(rows)
    table["ok"] = (table["points"] > MIN_POINTS) & (table["iou"] >= MIN_IOU)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out.with_suffix(".csv"), index=False)
    per_object = table.groupby("object", sort=False).agg(
        poses_ok=("ok", "sum"),
        min_points=("points", "min"),
        median_points=("points", "median"),
        min_iou=("iou", "min"),
        median_iou=("iou", "median"),
    )
    command = " ".join(["python", "scripts/experiments/scene_check.py", *sys.argv[1:]])
    text = (
        f"# Scene check: object points and segmentation IoU per pose\n\n"
        f"Command: `{command}` (seed {args.seed}, noise {args.noise}, poses 0-{args.poses - 1}).\n"
        f"Thresholds: more than {MIN_POINTS} object points and IoU >= {MIN_IOU}.\n\n"
        + markdown_table(per_object)
        + f"\n\nAll poses pass: {bool(table['ok'].all())}\n"
    )
    args.out.with_suffix(".md").write_text(text)
    print(text)
    return 0 if table["ok"].all() else 1


if __name__ == "__main__":
    sys.exit(main())
