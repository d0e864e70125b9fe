"""Variants of the detector's hand search on YCB objects outside the benchmark's ten
(results/hand_search_variants/): finger clearance, the table in the search, GPD's hand axes.

Every variant is the benchmark's detector with GPD's search (benchmark.methods.registry
.detector_config("gpd")) with DetectorConfig.finger_clearance_m, table_in_search and hand_axes
replaced, run as one `bench run` (run_benchmark: the trial code of every table) of the built-in
methods gpd, gpd+completion and gpd+oracle sharing it, on the same settled scenes: the objects
below (flat tools, low blocks, small balls, short open containers, boxes, bottles; none of the
ten, none of KEPT_OUT), at a pose seed that no committed table uses (0 and 1 are refused). The
grid is every combination of --clearances-mm, --tables, --axes and --orientations (default
2 x 2 x 2 x 1 = 8 variants; --only picks some), with the first LeNet (GPD's search's) or
--classifier's.
Writes <out>/<variant>/ (a run folder each; rerunning resumes it) and <out>/variants.md: per
finished variant and method, success, `infeasible` trials, the median detection seconds and the
score AUC, with this command line.

    MENAGERIE_ROOT=../shared/menagerie YCB_ROOT=../shared/ycb MUJOCO_GL=egl \
        python -m scripts.experiments.hand_search_variants --out results/hand_search_variants

A smoke test of the script (one object, one pose, two variants, into a scratch folder):

    python -m scripts.experiments.hand_search_variants --out /tmp/hsv --objects \
        042_adjustable_wrench --poses 1 --clearances-mm 0 --tables after --axes 2 012
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import shlex
import sys
from pathlib import Path

from benchmark.execution.executor import ExecutionConfig
from benchmark.methods.registry import detector_config
from benchmark.report.tables import score_auc
from benchmark.results.trials import read_trials
from benchmark.run.config import RunConfig
from benchmark.run.runner import run_benchmark
from benchmark.sim.objects import resolve_objects
from grasping.detector import DetectorConfig

OBJECTS = (
    "044_flat_screwdriver,042_adjustable_wrench,030_fork,033_spatula,050_medium_clamp,"
    "051_large_clamp,073-a_lego_duplo,073-e_lego_duplo,070-a_colored_wood_blocks,026_sponge,"
    "058_golf_ball,057_racquetball,014_lemon,018_plum,065-a_cups,065-d_cups,065-g_cups,"
    "007_tuna_fish_can,004_sugar_box,008_pudding_box,022_windex_bottle,005_tomato_soup_can,"
    "040_large_marker,072-a_toy_airplane,013_apple,011_banana"
)
# Never tuned on: YCB objects outside the ten that are neither above nor in the LeNet's training
# data (benchmark/data/grasps.py and grasping/weights/README.md); the all-YCB tables report them
# apart (issue #26: the same signs must hold on objects kept out of the tuning).
KEPT_OUT = (
    "003_cracker_box,012_strawberry,015_peach,028_skillet_lid,029_plate,031_spoon,032_knife,"
    "053_mini_soccer_ball,054_softball,059_chain,062_dice,063-a_marbles,063-b_marbles,065-c_cups,"
    "065-e_cups,065-i_cups,070-b_colored_wood_blocks,071_nine_hole_peg_test,072-b_toy_airplane,"
    "072-c_toy_airplane,072-d_toy_airplane,072-e_toy_airplane,073-b_lego_duplo,073-c_lego_duplo,"
    "073-d_lego_duplo,073-f_lego_duplo,073-g_lego_duplo"
)
METHODS = ("gpd", "gpd+completion", "gpd+oracle")
COMMITTED_SEEDS = (0, 1)
# Hand axes by name on the command line: the digits of GPD's hand_axes.
AXES = {"2": (2,), "12": (1, 2), "02": (0, 2), "012": (0, 1, 2)}


def add_tuning_arguments(parser: argparse.ArgumentParser, seed: int, poses: int) -> None:
    """--out, --objects, --seed, --poses and --workers of an experiment on the tuning objects."""
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--objects", default=OBJECTS, help="comma-separated YCB ids")
    parser.add_argument("--seed", type=int, default=seed, help="pose seed (not 0 or 1)")
    parser.add_argument("--poses", type=int, default=poses)
    parser.add_argument("--workers", type=int, default=2)


def check_tuning_data(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse a committed table's seed, the benchmark's ten and the objects kept out."""
    if args.seed in COMMITTED_SEEDS:
        parser.error(f"seed {args.seed} is a committed table's: choose values on other seeds")
    chosen = resolve_objects(args.objects)
    inside = [s.id for s in chosen if s.in_benchmark]
    if inside:
        parser.error(f"{', '.join(inside)} are among the benchmark's ten: leave them out")
    kept_out = sorted({s.id for s in chosen} & set(KEPT_OUT.split(",")))
    if kept_out:
        parser.error(f"{', '.join(kept_out)} are kept out of the tuning (KEPT_OUT): leave them out")


def run_variant(
    out: Path,
    args: argparse.Namespace,
    detector: DetectorConfig,
    execution: ExecutionConfig | None = None,
) -> None:
    """One variant's `bench run` (run_benchmark) of METHODS into out, resumable."""
    config = RunConfig(
        objects=args.objects,
        trials=args.poses,
        methods=METHODS,
        seed=args.seed,
        workers=args.workers,
        save_artifacts=False,
        detector=detector,
        execution=execution or ExecutionConfig(),
    )
    run_benchmark(out, config, progress=True)


def variant_name(clearance_mm: float, table: str, axes: str, orientations: int = 8) -> str:
    """The variant's folder name; the orientations per axis are named when not GPD's 8."""
    name = f"clear{clearance_mm:g}mm-table_{table}-axes{axes}"
    return name if orientations == 8 else f"{name}-orient{orientations}"


def variants(
    clearances_mm: list[float],
    tables: list[str],
    axes: list[str],
    orientations: tuple[int, ...] = (8,),
    classifier: Path | None = None,
) -> dict:
    """Variant name -> DetectorConfig: the benchmark's detector with the search options set (and
    the LeNet file `classifier` instead of the shipped one)."""
    base = detector_config("gpd")  # the search the variants start from, and the first LeNet
    if classifier is not None:
        base = dataclasses.replace(base, classifier_weights=str(classifier))
    out: dict[str, DetectorConfig] = {}
    grid = itertools.product(clearances_mm, tables, axes, orientations)
    for clearance, table, axis, n_orient in grid:
        out[variant_name(clearance, table, axis, n_orient)] = dataclasses.replace(
            base,
            finger_clearance_m=clearance / 1000.0,
            table_in_search=table == "search",
            hand_axes=AXES[axis],
            num_orientations=n_orient,
        )
    return out


def _table(out: Path, names: list[str], command: str, args: argparse.Namespace) -> str:
    lines = [
        "# Hand search variants, outside the benchmark",
        "",
        f"Command: `{command}`",
        "",
        f"Objects: {args.objects.replace(',', ', ')}; seed {args.seed}, poses 0-{args.poses - 1};"
        " every variant on the same settled scenes with the benchmark's detector otherwise "
        "(benchmark.methods.registry.detector_config) and the LeNet "
        f"{args.classifier or 'shipped (grasping/weights)'}. Variant: finger "
        "clearance, the table as a filter after the search or an obstacle in it, the hand axes "
        "(GPD's hand_axes digits). Success in % of the trials (errors left out), trials whose "
        "grasps all failed the IK check or that had none (`infeasible`), median detection s, "
        "and the ROC AUC of the executed grasp's score for success (score AUC).",
        "",
        "| variant | method | trials | success | infeasible | detection s | score AUC |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in names:
        rows = read_trials(out / name / "trials.csv")
        rows = rows[rows["reason"] != "error"]
        auc = score_auc(rows, METHODS).set_index("method")["auc"]
        for method in METHODS:
            m = rows[rows["method"] == method]
            if m.empty:
                continue
            detection_s = m["t_detection_s"].astype(float).median()
            lines.append(
                f"| {name} | {method} | {len(m)} | {100 * m['success'].mean():.0f}% | "
                f"{(m['reason'] == 'infeasible').sum()} | {detection_s:.2f} | {auc[method]:.2f} |"
            )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_tuning_arguments(parser, seed=7, poses=5)
    parser.add_argument("--clearances-mm", type=float, nargs="+", default=[0.0, 3.0])
    parser.add_argument(
        "--tables", nargs="+", choices=("after", "search"), default=["after", "search"]
    )
    parser.add_argument("--axes", nargs="+", choices=sorted(AXES), default=["2", "012"])
    parser.add_argument(
        "--orientations", type=int, nargs="+", default=[8], help="angles per hand axis (GPD: 8)"
    )
    parser.add_argument(
        "--classifier", type=Path, default=None, help="LeNet file (default: the shipped one)"
    )
    parser.add_argument(
        "--only",
        nargs="+",
        default=None,
        help="run only these variant names of the grid (the table lists every finished one)",
    )
    args = parser.parse_args()
    check_tuning_data(parser, args)
    grid = variants(
        args.clearances_mm, args.tables, args.axes, tuple(args.orientations), args.classifier
    )
    if args.only:
        unknown = sorted(set(args.only) - set(grid))
        if unknown:
            parser.error(f"not in the grid: {', '.join(unknown)}; it has {', '.join(grid)}")
        grid = {name: grid[name] for name in args.only}
    for name, detector in grid.items():
        print(f"--- {name}", flush=True)
        run_variant(args.out / name, args, detector)
    command = shlex.join(
        ["python", "-m", "scripts.experiments.hand_search_variants", *sys.argv[1:]]
    )
    finished = sorted(p.parent.name for p in args.out.glob("*/trials.csv"))
    text = _table(args.out, finished, command, args)
    (args.out / "variants.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
