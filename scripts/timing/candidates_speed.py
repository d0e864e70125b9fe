"""GPD's hand search alone (grasping.candidates.candidates_at), against an older revision: same
hands and counts? how much faster? (1 thread). Also the numba compile time on a cold cache and the
load time from the cache in a fresh process.

Run (the old search is grasping/ at git revision REV; the clouds are detection_speed.py's .npz):
    python scripts/timing/candidates_speed.py --baseline-rev REV --clouds-dir /tmp/det_clouds

Each cloud is preprocessed and sampled as the detector does (benchmark settings, table z = 0);
a round times the cKDTree plus candidates_at, as the detector's "candidates" stage does.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmark.run.threads import limit_threads

# A fresh process: import, then time the first and the second search on a synthetic cloud.
_FIRST_CALL = """
import time
import numpy as np
from grasping.candidates import CandidateSettings, generate_candidates
from grasping.hand import HandGeometry
from grasping.preprocess import preprocess
from grasping.synthetic import DEFAULT_CAMERA_POS, partial_box_cloud
cloud = preprocess(partial_box_cloud(camera_pos_world=DEFAULT_CAMERA_POS), DEFAULT_CAMERA_POS)
seconds = []
for _ in range(2):
    t0 = time.perf_counter()
    generate_candidates(cloud, HandGeometry.robotiq_2f85(), CandidateSettings(),
                        np.random.default_rng(0))
    seconds.append(time.perf_counter() - t0)
print(seconds[0] - seconds[1])
"""


def _parse() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-rev", required=True, help="git revision of the old grasping/")
    parser.add_argument("--clouds-dir", type=Path, required=True, help="detection_speed's clouds")
    parser.add_argument("--runs", type=int, default=5, help="timed (old, new) rounds per cloud")
    return parser.parse_args()


def _first_call_overheads() -> tuple[float, float]:
    """(seconds the first search takes beyond the second with an empty numba cache, the same
    with the cache the first process wrote), each in a fresh process."""
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        runs = [
            subprocess.run(
                [sys.executable, "-c", _FIRST_CALL], env=env, check=True, capture_output=True
            )
            for _ in range(2)
        ]
    cold, warm = (float(r.stdout.split()[-1]) for r in runs)
    return cold, warm


def _search(module, cloud, samples, hand, settings):  # noqa: ANN001, ANN202
    """The detector's candidates stage with `module`'s candidates_at (the old code reads the new
    inputs' attributes): a cKDTree of the cloud, then the search."""
    from scipy.spatial import cKDTree

    tree = cKDTree(cloud.points_world)
    return module.candidates_at(cloud, samples, hand, settings, tree)


def main() -> None:
    args = _parse()
    limit_threads(1)
    from detection_speed import _old_package

    sys.path.insert(0, str(_old_package(args.baseline_rev)))
    import numpy as np
    import old_grasping.candidates as old_candidates

    import grasping.candidates as new_candidates
    import grasping.detector as new_detector
    from benchmark.methods.registry import detector_config

    cold, warm = _first_call_overheads()
    cfg = dataclasses.replace(detector_config(), table_z=0.0)
    files = sorted(args.clouds_dir.glob("*.npz"))
    if not files:
        raise SystemExit(f"no .npz clouds in {args.clouds_dir}: write them with detection_speed.py")
    modules = {"old": old_candidates, "new": new_candidates}
    hand = new_candidates.HandGeometry.robotiq_2f85()
    medians: dict[str, list[float]] = {"old": [], "new": []}
    exact = 0
    for name in files:
        blob = np.load(name)
        cloud, _ = new_detector._preprocess(blob["points"], blob["camera"], cfg, {})
        settings = cfg.candidate_settings()
        samples = new_candidates.draw_samples(cloud, settings, new_detector._candidate_rng(cfg))
        job = (cloud, samples, hand, settings)
        (co, no), (cn, nn) = _search(old_candidates, *job), _search(new_candidates, *job)
        same = dataclasses.asdict(no) == dataclasses.asdict(nn) and all(
            np.array_equal(getattr(co, f.name), getattr(cn, f.name)) for f in dataclasses.fields(cn)
        )
        exact += same
        seconds: dict[str, list[float]] = {"old": [], "new": []}
        for _ in range(args.runs):
            for label in seconds:
                t0 = time.perf_counter()
                _search(modules[label], *job)
                seconds[label].append(time.perf_counter() - t0)
        for label in seconds:
            medians[label].append(float(np.median(seconds[label])))
        print(
            f"{name.stem}: {len(cloud)} points, {len(cn)} hands, exact {same}, "
            f"old {medians['old'][-1] * 1e3:.1f} ms new {medians['new'][-1] * 1e3:.1f} ms",
            flush=True,
        )
    ratios = np.array(medians["new"]) / np.array(medians["old"])
    print(
        f"\n{len(files)} clouds, 1 thread, {args.runs} rounds; "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    print(f"bit-exact (hands and counts): {exact}/{len(files)}")
    print(
        f"median s per search: old {np.median(medians['old']):.4f} new "
        f"{np.median(medians['new']):.4f}; median ratio new/old {np.median(ratios):.3f}"
    )
    print(
        f"first search beyond the second: {cold:.2f} s (empty numba cache), {warm:.2f} s (cached)"
    )


if __name__ == "__main__":
    main()
