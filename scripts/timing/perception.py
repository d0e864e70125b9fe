"""Median time of render + sensor model + cloud + segmentation at 848x480 (target <= 100 ms).

    python scripts/timing/perception.py [--objects mustard,jello,mug] [--poses 3] [--repeats 10]

Each pose is settled once; the observation and perception are then repeated `--repeats` times
(fresh noise each time) so the figure is per frame, without physics settling.
"""

from __future__ import annotations

import argparse
import platform
import statistics

import numpy as np

from benchmark.perception.pipeline import perceive
from benchmark.sim.views import benchmark_views

STAGES = ("render_depth", "sensor_model", "cloud", "segmentation")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--objects", default="mustard,jello,mug")
    parser.add_argument("--poses", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()

    samples: dict[str, list[float]] = {k: [] for k in (*STAGES, "total")}
    # Each view is settled once; its world renders the same state again below.
    for view in benchmark_views(args.objects, range(args.poses), seed=0):
        world = view.world
        for repeat in range(args.repeats):
            rng = np.random.default_rng([view.pose_index, repeat])
            obs = world.camera.observe(world.scene.data, world.scene.object_geom_ids, rng)
            perception = perceive(obs, world.config.segmentation, rng)
            timings = {**obs.timings_s, **perception.timings_s}
            for k in STAGES:
                samples[k].append(timings[k])
            samples["total"].append(sum(timings[k] for k in STAGES))
    print(f"{platform.processor() or platform.machine()}, {len(samples['total'])} frames, 848x480")
    for k, values in samples.items():
        print(f"{k:14s} median {1000 * statistics.median(values):7.1f} ms")


if __name__ == "__main__":
    main()
