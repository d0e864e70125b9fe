"""Wall time of the default benchmark table with N workers, and where the time goes.

Usage: python scripts/timing/run.py --out DIR [--objects all] [--trials 10]
           [--methods gpd,gpd+completion] [--workers 2] [--report results/benchmark/timing.md]

Runs `bench run` (the library call behind it) into a FRESH folder DIR, so the measured wall time
is a whole run: worker start, imports, World compiles and every trial. The defaults are the full
default table, 10 objects x 10 poses x 2 methods = 200 trials (target <= 10 minutes on 2 cores).
Per-stage times are the trials' own wall clocks (t_* columns of trials.csv): medians per trial
(completion: over the trials of methods with a completer) and the sum over the run; settle +
perception run once per pose and are shared by its methods.
The load average before and after is printed with the numbers: the machine may be shared.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from benchmark.report.timing import stage_table
from benchmark.results.files import markdown_table
from benchmark.results.trials import read_trials
from benchmark.run.config import RunConfig
from benchmark.run.runner import run_benchmark


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="a fresh run folder")
    parser.add_argument("--objects", default="all")
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--methods", default="gpd,gpd+completion")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--report", type=Path, default=None, help="write the numbers as markdown")
    args = parser.parse_args()
    if (args.out / "trials.csv").exists():
        raise SystemExit(f"{args.out} already has trials: give a fresh --out to time a whole run")
    config = RunConfig(
        objects=args.objects,
        trials=args.trials,
        methods=tuple(args.methods.split(",")),
        workers=args.workers,
        save_artifacts=True,
    )
    load_before = os.getloadavg()[0]
    t0 = time.perf_counter()
    run_benchmark(args.out, config, progress=True)
    wall = time.perf_counter() - t0
    load_after = os.getloadavg()[0]
    trials = read_trials(args.out / "trials.csv")
    n_err = int((trials["reason"] == "error").sum())
    command = "python scripts/timing/run.py " + " ".join(sys.argv[1:])
    lines = [
        "# Wall time of `bench run`",
        "",
        f"Command: `{command}`",
        "",
        f"**{len(trials)} trials ({args.objects} x {args.trials} poses x {args.methods}) with "
        f"{args.workers} workers: {wall:.0f} s wall ({wall / 60:.1f} min)**, {n_err} errors; "
        f"load average {load_before:.1f} before, {load_after:.1f} after, {os.cpu_count()} cores.",
        "",
        "Share = the stage's summed wall time over (run wall time x workers); the rest is worker "
        "start, imports, World compiles, restoring states and writing artifacts.",
        "",
        markdown_table(stage_table(trials, wall * args.workers), index=False),
        "",
    ]
    text = "\n".join(lines)
    print(text)
    if args.report is not None:
        args.report.parent.mkdir(parents=True, exist_ok=True)
        args.report.write_text(text)


if __name__ == "__main__":
    main()
