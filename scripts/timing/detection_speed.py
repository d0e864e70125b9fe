"""Check a faster detector against the old one: same grasps? how much faster? (1 torch thread).

Run (after copying the unchanged grasping package to OLD/old_grasping, its imports renamed):
    mkdir -p /tmp/old_grasping && cp -r grasping /tmp/old_grasping/old_grasping
    sed -i 's/from grasping\\./from old_grasping./' /tmp/old_grasping/old_grasping/*.py
    python scripts/timing/detection_speed.py --old /tmp/old_grasping \
        --clouds '/tmp/det_clouds/*.npz'

Clouds: .npz files with `points` (N, 3) world (m) and `camera` (3,) world (m), e.g. the
benchmark's partial clouds (benchmark.world.World.snapshot(...).perception.object_cloud) and the
merged clouds of its completion method; the detector runs in-process with torch limited to one
thread, as in a `bench run` worker, with the benchmark's settings (DetectorConfig with the table
plane z = 0, the shipped LeNet, cnn_dtype auto).
Exactness, per cloud: the candidates (bases, frames, widths), their scores and the top-5 grasps of
the new code are compared with the old code's, bit for bit (np.array_equal on float64).
Timing: --runs rounds of old, new, old, new... per cloud (after one warm-up each); per cloud the
ratio new / old of the median seconds per stage (DetectionResult.timings) and of the wall time of
detect(); printed: the median of those ratios over the clouds, and the absolute medians.
"""

from __future__ import annotations

import argparse
import glob
import os
import sys
import time
from pathlib import Path

from benchmark.threads import limit_threads

STAGES = ("preprocess", "candidates", "images", "scoring")


def _parse() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", type=Path, required=True, help="folder holding old_grasping/")
    parser.add_argument("--clouds", required=True, help="glob of .npz clouds (points, camera)")
    parser.add_argument("--runs", type=int, default=3, help="timed (old, new) rounds per cloud")
    return parser.parse_args()


def _scored_candidates(module, cfg, classifier, points, camera):  # noqa: ANN001, ANN202
    """(candidates, scores) exactly as the module's detect() ranks them."""
    import numpy as np

    hand = module.HandGeometry.robotiq_2f85()
    cloud, _ = module._preprocess(points, camera, cfg, {})
    timings: dict[str, float] = {}
    cands, _, scores = module._search_and_score(
        cloud, np.asarray(camera, float), cfg, hand, classifier, timings
    )
    return cands, scores


def main() -> None:
    args = _parse()
    limit_threads(1)
    sys.path.insert(0, str(args.old.resolve()))
    import numpy as np
    import old_grasping.detector as old
    import torch

    import grasping.detector as new

    torch.set_num_threads(1)
    files = sorted(glob.glob(args.clouds))
    if not files:
        raise SystemExit(f"no clouds match {args.clouds!r}: write them first (see the docstring)")
    setups = {
        "old": (old, old.DetectorConfig(table_z=0.0), old.default_classifier()),
        "new": (new, new.DetectorConfig(table_z=0.0), new.default_classifier()),
    }
    load_start = os.getloadavg()[0]
    keys = (*STAGES, "total")
    ratios: dict[str, list[float]] = {k: [] for k in keys}
    absolute: dict[str, dict[str, list[float]]] = {s: {k: [] for k in keys} for s in setups}
    exact_cands = exact_scores = exact_top5 = 0
    for name in files:
        blob = np.load(name)
        points, camera = blob["points"], blob["camera"]
        found = {}
        for label, (module, cfg, net) in setups.items():
            cands, scores = _scored_candidates(module, cfg, net, points, camera)
            found[label] = (cands, scores, module.detect(points, camera, cfg, net).grasps)
        (co, so, go), (cn, sn, gn) = found["old"], found["new"]
        same_cands = len(co) == len(cn) and all(
            np.array_equal(getattr(co, f), getattr(cn, f))
            for f in ("base_world", "frames_world", "width_m", "sample_index")
        )
        same_scores = same_cands and np.array_equal(so, sn)
        same_top5 = len(go) == len(gn) and all(
            np.array_equal(a.position_world, b.position_world)
            and np.array_equal(a.rotation_world, b.rotation_world)
            and a.width_m == b.width_m
            and a.score == b.score
            for a, b in zip(go, gn, strict=True)
        )
        exact_cands += same_cands
        exact_scores += same_scores
        exact_top5 += same_top5
        seconds: dict[str, dict[str, list[float]]] = {s: {k: [] for k in keys} for s in setups}
        for _ in range(args.runs):
            for label, (module, cfg, net) in setups.items():
                t0 = time.perf_counter()
                result = module.detect(points, camera, cfg, net)
                seconds[label]["total"].append(time.perf_counter() - t0)
                for stage in STAGES:
                    seconds[label][stage].append(result.timings[stage])
        med = {s: {k: float(np.median(v)) for k, v in seconds[s].items()} for s in setups}
        for k in keys:
            ratios[k].append(med["new"][k] / max(med["old"][k], 1e-9))
            for s in setups:
                absolute[s][k].append(med[s][k])
        print(
            f"{Path(name).stem}: {len(cn)} candidates, exact cands/scores/top5 "
            f"{same_cands}/{same_scores}/{same_top5}, total old {med['old']['total']:.3f} s "
            f"new {med['new']['total']:.3f} s, ratio {ratios['total'][-1]:.2f}",
            flush=True,
        )
    n = len(files)
    print(f"\n{n} clouds, torch {torch.__version__}, 1 thread, cnn_dtype auto, {args.runs} rounds")
    print(f"load average {load_start:.2f} at the start, {os.getloadavg()[0]:.2f} at the end")
    print(
        f"bit-exact: candidates {exact_cands}/{n}, scores {exact_scores}/{n}, "
        f"top-5 {exact_top5}/{n}"
    )
    print("| | " + " | ".join(keys) + " |")
    print("|---" * (len(keys) + 1) + "|")
    cells = " | ".join(f"{np.median(ratios[k]):.2f}" for k in keys)
    print(f"| median ratio new/old | {cells} |")
    for s in setups:
        cells = " | ".join(f"{np.median(absolute[s][k]):.3f}" for k in keys)
        print(f"| median s, {s} | {cells} |")


if __name__ == "__main__":
    main()
