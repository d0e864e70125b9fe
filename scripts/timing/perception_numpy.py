"""Time depth -> cloud -> segmentation on a synthetic 848x480 D430 frame (no MuJoCo needed).

The scene is ray-cast in numpy: a 0.8 m x 1.0 m table (top at z = 0) over a floor at z = -0.75 m, a
box of mustard-bottle size on it and a small distractor box, seen by a camera 0.5 m above the table
looking down at about 50 degrees. Prints the median of ``--runs`` timings per stage and the mask IoU
against the ray-cast object mask.

    OMP_NUM_THREADS=2 python scripts/timing/perception_numpy.py --runs 20
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchmark.perception.segmentation import (
    SegmentationConfig,
    mask_from_indices,
    mask_iou,
    segment_object,
)
from benchmark.perception.sensor import (
    D430Config,
    PointCloud,
    apply_d430_noise,
    depth_to_points,
    look_at,
    pixels_to_camera,
)


def ray_box_depth(
    origin: np.ndarray, rays: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """Depth Z of the first hit of ``origin + Z * rays`` with an axis-aligned box (inf if none)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (lo - origin) / rays
        t1 = (hi - origin) / rays
    t_near = np.nanmax(np.minimum(t0, t1), axis=1)
    t_far = np.nanmin(np.maximum(t0, t1), axis=1)
    return np.where((t_near <= t_far) & (t_near > 0), t_near, np.inf)


def synthetic_frame(cfg: D430Config) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ideal depth H x W, T_world_cam, ground-truth object mask H x W)."""
    K = cfg.intrinsics
    T = look_at(np.array([0.30, 0.05, 0.45]), np.array([0.60, 0.0, 0.05]))
    v, u = np.divmod(np.arange(K.width * K.height), K.width)
    rays = pixels_to_camera(u, v, np.ones(len(u)), K) @ T[:3, :3].T
    origin = T[:3, 3]
    table = ray_box_depth(origin, rays, np.array([0.2, -0.5, -0.05]), np.array([1.0, 0.5, 0.0]))
    with np.errstate(divide="ignore"):
        floor = np.where(rays[:, 2] < 0, (-0.75 - origin[2]) / rays[:, 2], np.inf)
    obj = ray_box_depth(origin, rays, np.array([0.56, -0.04, 0.0]), np.array([0.64, 0.02, 0.19]))
    distractor = ray_box_depth(
        origin, rays, np.array([0.45, 0.20, 0.0]), np.array([0.49, 0.24, 0.04])
    )
    depth = np.minimum.reduce([table, floor, obj, distractor])
    gt = (obj == depth) & np.isfinite(obj)
    return depth.reshape(K.shape), T, gt.reshape(K.shape)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    sensor = D430Config()
    seg_cfg = SegmentationConfig(table_top_z=0.0)
    K = sensor.intrinsics
    ideal, T_world_cam, gt_mask = synthetic_frame(sensor)
    rng = np.random.default_rng(args.seed)
    times: dict[str, list[float]] = {"noise": [], "depth_to_points": [], "segment": []}
    for _ in range(args.runs):
        t0 = time.perf_counter()
        depth = apply_d430_noise(ideal, sensor, rng)
        t1 = time.perf_counter()
        points, pix = depth_to_points(depth, K, T_world_cam)
        t2 = time.perf_counter()
        result = segment_object(PointCloud(points, T_world_cam[:3, 3], pix, K.shape), seg_cfg, rng)
        t3 = time.perf_counter()
        for key, dt in zip(times, (t1 - t0, t2 - t1, t3 - t2), strict=True):
            times[key].append(dt * 1e3)

    obj = result.object_cloud
    iou = mask_iou(mask_from_indices(obj.pixel_index, K.shape), gt_mask & (depth > 0))
    print(f"valid pixels {len(points)}, object pixels (ground truth) {gt_mask.sum()}")
    print(
        f"cropped {result.n_cropped}, plane inliers {result.n_plane_inliers}, above plane "
        f"{result.n_above_plane}, clusters {result.n_clusters}, chosen {result.n_chosen_cluster}, "
        f"outliers removed {result.n_outliers_removed}, object {len(obj)}, IoU {iou:.3f}"
    )
    for key, values in times.items():
        print(f"{key:>16}: median {np.median(values):6.1f} ms over {args.runs} runs")
    total = np.median(np.add(times["depth_to_points"], times["segment"]))
    print(f"{'cloud + segment':>16}: median {total:6.1f} ms")


if __name__ == "__main__":
    main()
