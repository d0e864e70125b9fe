"""Check a faster detector against the old one: same grasps? how much faster? (1 torch thread).

Run (the old detector is grasping/ at git revision REV, loaded as `old_grasping`; the clouds are
written once, from the benchmark, into --clouds-dir):
    python scripts/timing/detection_speed.py --baseline-rev REV --clouds-dir /tmp/det_clouds \
        --objects all --poses 2 --runs 3

Clouds: for each object and pose 0..--poses-1 of seed 0, the benchmark's partial cloud
(benchmark.sim.views.benchmark_views) and, with --merged, the merged cloud of gpd+completion, as
.npz (`points` (N, 3) world m, `camera` (3,) world m); an existing folder is reused. The
detector runs in-process with torch limited to one thread, as in a `bench run` worker, with the
benchmark's settings (DetectorConfig with the table plane z = 0, the shipped LeNet,
cnn_dtype auto)."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from _revision import package_at  # (this script's folder is on sys.path)

from benchmark.run.threads import limit_threads

STAGES = ("preprocess", "candidates", "images", "scoring")


def _parse() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-rev", required=True, help="git revision of the old grasping/")
    parser.add_argument(
        "--clouds-dir", type=Path, required=True, help="the .npz clouds (made once)"
    )
    parser.add_argument("--objects", default="all", help="objects of the clouds (default all)")
    parser.add_argument("--poses", type=int, default=2, help="poses 0..N-1 of seed 0")
    parser.add_argument("--merged", action="store_true", help="also gpd+completion's clouds")
    parser.add_argument("--runs", type=int, default=3, help="timed (old, new) rounds per cloud")
    return parser.parse_args()


def _write_clouds(folder: Path, objects: str, poses: int, merged: bool) -> None:
    """The benchmark's clouds as .npz files (see the module docstring)."""
    import numpy as np

    from benchmark.methods.registry import CompletionContext, resolve_method
    from benchmark.sim.views import benchmark_views

    folder.mkdir(parents=True, exist_ok=True)
    completer = resolve_method("gpd+completion").completer_factory if merged else None
    for view in benchmark_views(objects, range(poses), seed=0):
        points, camera = view.points_world, view.camera_pos_world
        stem = f"{view.spec.id}_{view.pose_index}"
        np.savez(folder / f"{stem}_partial.npz", points=points, camera=camera)
        if completer is not None:
            context = CompletionContext(camera, np.random.default_rng(view.pose_index), None, None)
            out = completer(context)(points).merged_world
            np.savez(folder / f"{stem}_merged.npz", points=out, camera=camera)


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
    if not any(args.clouds_dir.glob("*.npz")):
        _write_clouds(args.clouds_dir, args.objects, args.poses, args.merged)
    with package_at(args.baseline_rev, "grasping", "old_grasping") as root:
        sys.path.insert(0, str(root))
        _compare(args)


def _compare(args: argparse.Namespace) -> None:
    """Old and new detector on every cloud: bit-exactness, then the timed rounds (printed)."""
    import numpy as np
    import old_grasping.detector as old
    import torch

    import grasping.detector as new

    torch.set_num_threads(1)
    files = sorted(str(f) for f in args.clouds_dir.glob("*.npz"))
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
