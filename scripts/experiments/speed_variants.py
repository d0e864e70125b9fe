"""What a cheaper trial costs in grasps, outside the benchmark (issue #27): fewer detector samples
and a faster free-space move to the pre-grasp, against the benchmark's own settings.

Issue #27's last speed goals (a 60 s default table, execution at 0.57x of 8ca2d6f) cannot be met
without changing outcomes: the LeNet runs near the CPU's float32 limit and the physics step is
most of an execution (docs/performance.md). This script measures the two levers left, on the
tuning objects of scripts/experiments/hand_search_variants.py (none of the ten, none of
KEPT_OUT) at seeds no table uses (never 0 or 1), before any table is rerun. Variants (each
one `bench run`, run_benchmark, of gpd, gpd+completion and gpd+oracle on the same settled
scenes):

- `samples<N>`: benchmark.methods.registry.detector_config() with DetectorConfig.num_samples = N
  (the first of --samples is the reference: 500, GPD's ROS configuration and the default search's
  until issue #27 chose 125 here) and ExecutionConfig();
- `samples<N>-joints<S>`: also ExecutionConfig.joint_speed_rad_s = S (the segments it limits:
  above all the move to the pre-grasp; the approach and the lift are mostly held to their
  Cartesian speeds).

Writes <out>/<variant>/ (a run folder each; rerunning resumes it) and <out>/variants.md: per
variant and method, success, `infeasible` trials, median detection and execution seconds per
trial, and the trials whose outcome (success, reason) differs from the reference's.

    MENAGERIE_ROOT=../shared/menagerie YCB_ROOT=../shared/ycb MUJOCO_GL=egl \\
        python -m scripts.experiments.speed_variants --out results/speed_variants \\
        --samples 500 250 125 --joint-speeds 2
    (and with --seed 7 --out results/speed_variants_seed7 --samples 500 250 125)
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
from pathlib import Path

import pandas as pd

from benchmark.execution.executor import ExecutionConfig
from benchmark.methods.registry import detector_config
from benchmark.results.trials import KEY_COLUMNS, read_trials
from grasping.detector import DetectorConfig
from scripts.experiments.hand_search_variants import (
    METHODS,
    add_tuning_arguments,
    check_tuning_data,
    run_variant,
)


def variants(
    samples: list[int], joint_speeds: list[float]
) -> dict[str, tuple[DetectorConfig, ExecutionConfig]]:
    """Variant name -> (detector, execution): the benchmark's detector at each of `samples`
    (the first one is the reference), alone and with each of `joint_speeds`."""
    base_detector, base_execution = detector_config(), ExecutionConfig()
    out = {}
    for n in samples:
        detector = dataclasses.replace(base_detector, num_samples=n)
        out[f"samples{n}"] = (detector, base_execution)
        for s in joint_speeds:
            execution = dataclasses.replace(base_execution, joint_speed_rad_s=s)
            out[f"samples{n}-joints{s:g}"] = (detector, execution)
    return out


def _table(
    out: Path, names: list[str], reference: str, command: str, args: argparse.Namespace
) -> str:
    lines = [
        "# Cheaper trials, outside the benchmark",
        "",
        f"Command: `{command}`",
        "",
        f"Objects: {args.objects.replace(',', ', ')}; seed {args.seed}, poses 0-{args.poses - 1};"
        " every variant on the same settled scenes. Success in % of the trials (errors left "
        "out), trials that had no IK-feasible grasp (`infeasible`), median seconds per trial of "
        "detection and execution (the variants ran one after the other on a shared machine: "
        "compare seconds loosely), and the trials whose outcome (success, reason) differs from "
        f"`{reference}`'s, with the successes each way.",
        "",
        "| variant | method | trials | success | infeasible | detection s | execution s | "
        f"flips vs {reference} (fail->success / success->fail) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    key = list(KEY_COLUMNS)
    base = read_trials(out / reference / "trials.csv").set_index(key)
    for name in names:
        rows = read_trials(out / name / "trials.csv")
        rows = rows[rows["reason"] != "error"].set_index(key)
        for method in METHODS:
            m = rows[rows.index.get_level_values("method") == method]
            if m.empty:
                continue
            both = m.index.intersection(base.index)
            a, b = base.loc[both], m.loc[both]
            flipped = (a[["success", "reason"]] != b[["success", "reason"]]).any(axis=1)
            sa, sb = a["success"].astype(bool), b["success"].astype(bool)
            lines.append(
                f"| {name} | {method} | {len(m)} | {100 * m['success'].mean():.0f}% | "
                f"{(m['reason'] == 'infeasible').sum()} | "
                f"{pd.to_numeric(m['t_detection_s']).median():.3f} | "
                f"{pd.to_numeric(m['t_execution_s']).median():.3f} | "
                f"{int(flipped.sum())} ({int((~sa & sb).sum())} / {int((sa & ~sb).sum())}) |"
            )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_tuning_arguments(parser, seed=8, poses=3)
    parser.add_argument(
        "--samples", type=int, nargs="+", default=[500, 125], help="the first: the reference"
    )
    parser.add_argument("--joint-speeds", type=float, nargs="*", default=[])
    args = parser.parse_args()
    check_tuning_data(parser, args)
    for name, (detector, execution) in variants(args.samples, args.joint_speeds).items():
        print(f"--- {name}", flush=True)
        run_variant(args.out / name, args, detector, execution)
    command = shlex.join(["python", "-m", "scripts.experiments.speed_variants", *sys.argv[1:]])
    reference = f"samples{args.samples[0]}"
    finished = [reference] + sorted(
        p.parent.name for p in args.out.glob("*/trials.csv") if p.parent.name != reference
    )
    text = _table(args.out, finished, reference, command, args)
    (args.out / "variants.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
