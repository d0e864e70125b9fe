"""`bench scene`: one object, one pose -> settled scene, wrist depth image, segmented object cloud.

Stages: ObjectSpec -> built asset -> World snapshot (settled Scene -> Observation -> Perception),
each timed; the files are the snapshot's images and clouds.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path
from typing import Any, Literal

from assets.paths import DataPaths
from assets.ycb.catalog import ObjectSpec
from benchmark.results.files import write_depth_png, write_json, write_ply, write_rgb_png
from benchmark.sim.objects import resolve_and_build
from benchmark.sim.world import Snapshot, World, WorldConfig


def capture_scene(
    object_name: str,
    pose_index: int,
    seed: int = 0,
    noise: Literal["d430", "none"] = "d430",
    out_dir: Path | None = None,
    paths: DataPaths = DataPaths(),  # noqa: B008 (frozen dataclass: immutable default)
) -> dict[str, Any]:
    """Run `bench scene` and return its summary; with `out_dir`, also write the files:

    depth.png (16-bit mm), rgb.png, scene_cloud.ply, object_cloud.ply (world frame, m),
    perception.png (depth with the segmented object) and summary.json.
    """
    config = WorldConfig(noise=noise)
    t0 = time.perf_counter()
    spec, built = resolve_and_build(object_name, paths, config.build)
    t1 = time.perf_counter()
    with World(built, config) as world:
        t2 = time.perf_counter()
        snap = world.snapshot(pose_index, seed, with_rgb=out_dir is not None)
    timings = {"asset_build": t1 - t0, "compile": t2 - t1, **snap.timings_s}
    summary = _summary(spec, snap, seed, noise, timings)
    if out_dir is not None:
        write_outputs(Path(out_dir), snap, summary)
    return summary


def _summary(
    spec: ObjectSpec, snap: Snapshot, seed: int, noise: str, timings: dict[str, float]
) -> dict[str, Any]:
    seg = snap.perception.segmentation
    return {
        "object": spec.name,
        "object_id": spec.id,
        "pose_index": snap.pose.index,
        "seed": seed,
        "noise": noise,
        "object_pose": {"x_m": snap.pose.x_m, "y_m": snap.pose.y_m, "yaw_rad": snap.pose.yaw_rad},
        "settle": asdict(snap.settle),
        "num_scene_points": len(snap.perception.scene_cloud),
        "num_object_points": len(snap.perception.object_cloud),
        "num_gt_object_pixels": int(snap.observation.gt_object_mask.sum()),
        "segmentation_iou": snap.perception.segmentation_iou,
        "segmentation": {
            "reason": seg.reason,
            "plane": seg.plane,
            "n_cropped": seg.n_cropped,
            "n_plane_inliers": seg.n_plane_inliers,
            "n_above_plane": seg.n_above_plane,
            "n_clusters": seg.n_clusters,
            "n_chosen_cluster": seg.n_chosen_cluster,
            "n_outliers_removed": seg.n_outliers_removed,
        },
        "camera_pos_world": snap.observation.camera_pos_world,
        "T_world_cam": snap.observation.T_world_cam,
        "message": snap.message,
        "timings_s": timings,
    }


def write_outputs(out_dir: Path, snap: Snapshot, summary: dict[str, Any]) -> None:
    """The files of `bench scene` (see `capture_scene`)."""
    from benchmark.viz.perception_figure import save_perception_figure

    out_dir.mkdir(parents=True, exist_ok=True)
    write_depth_png(out_dir / "depth.png", snap.observation.depth_m)
    if snap.observation.rgb is not None:
        write_rgb_png(out_dir / "rgb.png", snap.observation.rgb)
    write_ply(out_dir / "scene_cloud.ply", snap.perception.scene_cloud.points_world)
    write_ply(out_dir / "object_cloud.ply", snap.perception.object_cloud.points_world)
    save_perception_figure(out_dir / "perception.png", snap.observation, snap.perception)
    write_json(out_dir / "summary.json", summary)
