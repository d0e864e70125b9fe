"""A plug-in completer: extrude the seen surface down to the table, and benchmark it against GPD.

Upright objects stand on the table, so whatever the camera sees continues down to it. This
completer predicts the hidden part as points on the convex hull of the observed points and their
shadow on the table plane: a crude prior, written only with the public API, to show the shapes
a completer works with. Run it from the repository root (a few seconds; MENAGERIE_ROOT,
YCB_ROOT and MUJOCO_GL=egl set):

    python -m examples.plug_in_completer --out /tmp/example_completer

which is `PYTHONPATH=. bench run --objects jello --trials 1 --methods
gpd,extrude=examples.plug_in_completer:make_method`, and prints the two rows. The same factory
works in any `bench run --methods`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import trimesh

from benchmark.methods import CompletionContext, Method, default_detector
from benchmark.results.trials import read_trials
from benchmark.run.config import RunConfig
from benchmark.run.runner import run_benchmark
from benchmark.sim.scene import SceneConfig
from completion.completer import CompletionResult, validate_points

PREDICTED_POINTS = 4096


class ExtrudeToTable:
    """points_world (N, 3) -> the convex hull of the points and their projection on z = table_z,
    sampled with PREDICTED_POINTS points (world frame, m)."""

    def __init__(self, table_z: float, rng: np.random.Generator) -> None:
        self.table_z, self.rng = table_z, rng

    def __call__(self, points_world: np.ndarray) -> CompletionResult:
        observed = validate_points(points_world, min_points=4)
        shadow = observed.copy()
        shadow[:, 2] = self.table_z
        hull = trimesh.convex.convex_hull(np.vstack([observed, shadow]))
        # A seeded area-uniform sample: the benchmark's determinism rule for every stage.
        face = self.rng.choice(len(hull.faces), PREDICTED_POINTS, p=hull.area_faces / hull.area)
        u, v = self.rng.random((2, PREDICTED_POINTS))
        flip = u + v > 1
        u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
        tri = hull.triangles[face]
        predicted = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0])
        predicted += v[:, None] * (tri[:, 2] - tri[:, 0])
        return CompletionResult(np.vstack([predicted, observed]), predicted, observed)


def make_method() -> Method:
    """The factory `bench run --methods NAME=examples.plug_in_completer:make_method` calls."""
    table_z = SceneConfig().table_top_z  # the benchmark's table plane (world frame, m)

    def completer(context: CompletionContext) -> ExtrudeToTable:
        return ExtrudeToTable(table_z, rng=context.rng)

    return Method("extrude", default_detector, completer, "GPD on the cloud extruded to the table")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="a run folder")
    args = parser.parse_args()
    methods = ("gpd", "extrude=examples.plug_in_completer:make_method")
    config = RunConfig(objects="jello", trials=1, methods=methods, workers=0, save_artifacts=False)
    run_benchmark(args.out, config, progress=False)
    rows = read_trials(args.out / "trials.csv")
    print(rows[["object", "pose_index", "method", "success", "reason", "n_points_completed"]])


if __name__ == "__main__":
    main()
