"""A plug-in detector: one top-down grasp across the cloud's narrowest horizontal extent.

A detector is `(points_world (N, 3), camera_pos_world (3,)) -> list[Grasp]`, best first
(grasping.detector.Detector); it may also say why it found nothing (`no_grasp_reason`), which
`bench run` writes into the trial's message. This one is a classic baseline: approach straight
down at the centroid of the cloud's top, close along its minor principal axis in the table plane,
with a second candidate turned by 90 degrees. Run it from the repository root (a few seconds;
MENAGERIE_ROOT, YCB_ROOT and MUJOCO_GL=egl set):

    python -m examples.plug_in_detector --out /tmp/example_detector

which is `PYTHONPATH=. bench run --objects jello --trials 1 --methods
gpd,topdown=examples.plug_in_detector:make_method` (completer None: the detector gets the partial
cloud), and prints the two rows.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from benchmark.results.trials import read_trials
from benchmark.run.config import RunConfig
from benchmark.run.runner import run_benchmark
from grasping.grasp import Grasp

MAX_OPENING_M = 0.085  # the Robotiq 2F-85's stroke
GRASP_DEPTH_M = 0.02  # pinch point this far below the top of the cloud


class TopDownDetector:
    """Top-down grasps from the cloud's horizontal principal axes (world frame, z up, m)."""

    def __init__(self) -> None:
        self.no_grasp_reason = ""

    def __call__(self, points_world: np.ndarray, camera_pos_world: np.ndarray) -> list[Grasp]:
        points = np.asarray(points_world, dtype=float)
        if len(points) < 10:
            self.no_grasp_reason = f"{len(points)} points: too few for principal axes"
            return []
        xy = points[:, :2] - points[:, :2].mean(axis=0)
        _, axes = np.linalg.eigh(np.cov(xy.T))  # columns: minor, major axis
        top = points[:, 2].max()
        pinch = np.array([*points[:, :2].mean(axis=0), top - GRASP_DEPTH_M])
        grasps = []
        for score, axis in ((1.0, axes[:, 0]), (0.5, axes[:, 1])):
            width = float(np.ptp(xy @ axis))
            if width >= MAX_OPENING_M:
                continue
            approach = np.array([0.0, 0.0, -1.0])
            closing = np.array([axis[0], axis[1], 0.0])
            rotation = np.column_stack([approach, closing, np.cross(approach, closing)])
            grasps.append(Grasp(pinch, rotation, width, score, source="topdown"))
        self.no_grasp_reason = "" if grasps else "wider than the gripper opening both ways"
        return grasps


def make_method() -> tuple[None, TopDownDetector]:
    """The factory `bench run --methods NAME=examples.plug_in_detector:make_method` calls: a
    (completer, detector) pair, completer None = detect on the partial cloud."""
    return None, TopDownDetector()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="a run folder")
    args = parser.parse_args()
    methods = ("gpd", "topdown=examples.plug_in_detector:make_method")
    config = RunConfig(objects="jello", trials=1, methods=methods, workers=0, save_artifacts=False)
    run_benchmark(args.out, config, progress=False)
    rows = read_trials(args.out / "trials.csv")
    print(rows[["object", "pose_index", "method", "success", "reason", "grasp_score", "message"]])


if __name__ == "__main__":
    main()
