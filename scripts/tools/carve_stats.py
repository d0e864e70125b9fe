"""How much of a completion lies where the depth image saw empty space: per object, the share of a
method's predicted points that free-space carving (completion.visibility) removes.

Usage: python scripts/tools/carve_stats.py --run results/benchmark [--method gpd+completion]

Reads the artifacts `bench run` saves per pose (trials/<object>/<pose>/depth.png, pose.json and
<method>.predicted.ply; the camera intrinsics are the D430 model's), and applies the carving of
`gpd+completion+carve` (1 cm tolerance, table plane z = 0) to the method's predicted points.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from PIL import Image

from benchmark.perception.sensor import CameraIntrinsics, D430Config
from benchmark.results.files import read_ply
from benchmark.sim.scene import SceneConfig
from completion.visibility import CarveSettings, DepthView, carve_masks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True)
    parser.add_argument("--method", default="gpd+completion")
    args = parser.parse_args()
    cfg = D430Config()
    K = CameraIntrinsics.from_fov(cfg.width, cfg.height, cfg.hfov_deg, cfg.vfov_deg)
    settings = CarveSettings(plane_z=SceneConfig().table_top_z)
    print("| object | poses | free space | below table | removed |")
    print("|---|---|---|---|---|")
    shares = []
    for obj_dir in sorted((args.run / "trials").iterdir()):
        free, below, total, poses = 0, 0, 0, 0
        for pose_dir in sorted(p for p in obj_dir.iterdir() if p.is_dir()):
            ply = pose_dir / f"{args.method}.predicted.ply"
            if not ply.is_file():
                continue
            predicted = read_ply(ply)
            depth_m = np.asarray(Image.open(pose_dir / "depth.png"), dtype=np.float64) / 1000.0
            T = np.asarray(json.loads((pose_dir / "pose.json").read_text())["T_world_cam"])
            view = DepthView(depth_m, K.fx, K.fy, K.cx, K.cy, T)
            is_free, is_below = carve_masks(predicted, view, settings)
            free += int(is_free.sum())
            below += int((is_below & ~is_free).sum())
            total, poses = total + len(predicted), poses + 1
        if total:
            shares.append((free + below) / total)
            print(
                f"| {obj_dir.name} | {poses} | {100 * free / total:.0f}% | "
                f"{100 * below / total:.0f}% | {100 * (free + below) / total:.0f}% |"
            )
    print(f"\nmedian over objects of the removed share: {100 * np.median(shares):.0f}%")


if __name__ == "__main__":
    main()
