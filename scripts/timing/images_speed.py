"""Check the grasp-image stage against an old revision: bit-identical images? how much faster?

Run (the old grasping/ at git revision REV is loaded as `old_grasping`; the clouds are the .npz
files that scripts/timing/detection_speed.py writes, `points` (N, 3) and `camera` (3,) world m):
    python scripts/timing/images_speed.py --baseline-rev HEAD --clouds-dir /tmp/det_clouds

Per cloud: the benchmark's hands (the current candidate search, DetectorConfig with the table plane
z = 0), then the 15-channel sparse images in batches of cfg.image_batch exactly as the detector
makes them (one OcclusionMap per cloud, the image seed's rng per batch), old and new, compared
part by part (pixels, channel, values bit for bit), and the 3-channel images of the first batch.
Times are the whole stage per cloud (OcclusionMap + all batches), the median of --runs rounds,
with one thread; the first round of the new code includes loading its compiled kernels.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from benchmark.run.threads import limit_threads


def _parse() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-rev", required=True, help="git revision of the old grasping/")
    parser.add_argument("--clouds-dir", type=Path, required=True, help="the .npz clouds")
    parser.add_argument("--runs", type=int, default=3, help="timed (old, new) rounds per cloud")
    return parser.parse_args()


def _same(a, b) -> bool:
    """Two SparseGraspImages with the same parts, array for array, bit for bit."""
    import numpy as np

    if (a.count, a.channels, a.size, len(a.parts)) != (b.count, b.channels, b.size, len(b.parts)):
        return False
    return all(
        pa.channel == pb.channel
        and pa.pixel.dtype == pb.pixel.dtype
        and np.array_equal(pa.pixel, pb.pixel)
        and pa.values.dtype == pb.values.dtype
        and pa.values.shape == pb.values.shape
        and np.array_equal(pa.values.view(np.uint32), pb.values.view(np.uint32))
        for pa, pb in zip(a.parts, b.parts, strict=True)
    )


def _stage(images, cloud, camera, cands, cfg, subset) -> list:
    """The detector's image stage on one cloud: the sparse images of every batch."""
    import numpy as np

    occlusion = images.OcclusionMap(cloud.seen_points(), camera, cfg.voxel_m)
    seed = np.random.SeedSequence(cfg.seed).spawn(2)[1]
    return [
        images.sparse_grasp_images(
            cloud,
            subset(cands, slice(start, start + cfg.image_batch)),
            occlusion,
            15,
            images.ImageGeometry(),
            np.random.default_rng(seed),
        )
        for start in range(0, len(cands), cfg.image_batch)
    ]


def main() -> None:
    args = _parse()
    limit_threads(1)  # before numpy is imported
    import numpy as np
    from detection_speed import _old_package  # (this script's folder is on sys.path)

    sys.path.insert(0, str(_old_package(args.baseline_rev)))
    import old_grasping.images as old_images

    import grasping.images as new_images
    from benchmark.methods.registry import detector_config
    from grasping import detector
    from grasping.candidates import generate_candidates
    from grasping.hand import HandGeometry

    cfg = detector_config()
    cfg = dataclasses.replace(cfg, table_z=0.0) if cfg.table_z is None else cfg
    exact, ratios, old_s, new_s = 0, [], [], []
    paths = sorted(args.clouds_dir.glob("*.npz"))
    for path in paths:
        data = np.load(path)
        cloud, _ = detector._preprocess(data["points"], data["camera"], cfg, {})
        rng = detector._candidate_rng(cfg)
        cands, _ = generate_candidates(
            cloud, HandGeometry.robotiq_2f85(), cfg.candidate_settings(), rng
        )
        timings = {"old": [], "new": []}
        outputs = {}
        for _ in range(args.runs):
            for label, images in (("old", old_images), ("new", new_images)):
                t0 = time.perf_counter()
                outputs[label] = _stage(images, cloud, data["camera"], cands, cfg, detector.subset)
                timings[label].append(time.perf_counter() - t0)
        first = detector.subset(cands, slice(0, cfg.image_batch))
        three = [m.sparse_grasp_images(cloud, first, None, 3) for m in (old_images, new_images)]
        same = _same(*three) and all(
            _same(a, b) for a, b in zip(outputs["old"], outputs["new"], strict=True)
        )
        exact += same
        old_t, new_t = np.median(timings["old"]), np.median(timings["new"])
        ratios.append(new_t / old_t)
        old_s.append(old_t)
        new_s.append(new_t)
        print(
            f"{path.stem}: {len(cands)} candidates, bit-identical {same}, "
            f"old {old_t:.4f} s new {new_t:.4f} s, ratio {new_t / old_t:.2f}",
            flush=True,
        )
    print(f"bit-identical images: {exact}/{len(paths)} clouds")
    print(
        f"images stage median s: old {np.median(old_s):.4f}, new {np.median(new_s):.4f}; "
        f"median ratio new/old {np.median(ratios):.2f}"
    )


if __name__ == "__main__":
    main()
