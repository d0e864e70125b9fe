"""Grasp success vs completion error (benchmark/report/noise_curve.py) from finished `bench run`
folders.

Usage (the runs hold gpd, gpd+oracle, gpd+oracle@{1,2,3,4,6}mm and the completion methods):

    python scripts/experiments/noise_curve.py --runs results/benchmark results/benchmark_seed1 \
        --out results/noise_curve

Writes curve.csv, curve.md and curve.png into --out, pooling the runs' trials (different seeds).
--extra-runs adds the completion methods of other runs on the same scenes (e.g. an older
checkpoint), their names suffixed with --extra-suffix; their `gpd` trials are left out.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

import pandas as pd

from benchmark.report.noise_curve import curve_markdown, curve_table, plot_curve
from benchmark.results.trials import read_trials


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, nargs="+", required=True, help="bench run folders")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--extra-runs", type=Path, nargs="*", default=[])
    parser.add_argument("--extra-suffix", default=" (other runs)")
    args = parser.parse_args()
    seeds = [json.loads((run / "run.json").read_text())["seed"] for run in args.runs]
    if len(set(seeds)) != len(seeds):
        raise SystemExit(f"two runs share a seed ({seeds}): their trials would be counted twice")
    trials = pd.concat([read_trials(run / "trials.csv") for run in args.runs], ignore_index=True)
    for run in args.extra_runs:
        extra = read_trials(run / "trials.csv")
        extra = extra[extra["method"] != "gpd"]
        trials = pd.concat([trials, extra.assign(method=extra["method"] + args.extra_suffix)])
    table = curve_table(trials)
    args.out.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out / "curve.csv", index=False, float_format="%.6g")
    command = shlex.join(["python", "scripts/experiments/noise_curve.py", *sys.argv[1:]])
    n_pairs = trials.groupby(["object_id", "pose_index", "seed"]).ngroups
    title = f"Grasp success vs completion error ({n_pairs} scenes, seeds {seeds})"
    plot_curve(table, args.out / "curve.png", title)
    text = f"# {title}\n\nCommand: `{command}`\n\n" + curve_markdown(table)
    (args.out / "curve.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
