"""Pool finished `bench run` folders (e.g. the same table under seeds 0 and 1) into one summary.

Usage: python scripts/pool_runs.py --runs results/benchmark results/benchmark_seed1 \
           --out results/benchmark_pooled

Concatenates the runs' trials.csv and writes summary.csv, summary.md and summary.png exactly as
`bench run` does (benchmark.report.write_report): Wilson intervals over all pooled trials, and the
exact McNemar test paired by (object, pose, seed), so a pose under seed 0 and the same index under
seed 1 are different pairs. The runs must have the same methods and objects, and different seeds.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd

from benchmark.report import write_report
from benchmark.runner import read_trials


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, nargs="+", required=True, help="bench run folders")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    metas = [json.loads((run / "run.json").read_text()) for run in args.runs]
    seeds = [m["seed"] for m in metas]
    if any(
        (m["methods"], m["objects"]) != (metas[0]["methods"], metas[0]["objects"]) for m in metas
    ):
        raise SystemExit("the runs have different methods or objects: pool runs of one table only")
    if len(set(seeds)) != len(seeds):
        raise SystemExit(f"two runs share a seed ({seeds}): their trials would be counted twice")
    trials = pd.concat([read_trials(run / "trials.csv") for run in args.runs], ignore_index=True)
    methods = [m["name"] for m in metas[0]["methods"]]
    objects = [(o["id"], o["label"]) for o in metas[0]["objects"]]
    args.out.mkdir(parents=True, exist_ok=True)
    write_report(args.out, trials, methods, objects)
    command = "python scripts/pool_runs.py " + " ".join(sys.argv[1:])
    summary = (args.out / "summary.md").read_text()
    header = f"Pooled runs {[str(r) for r in args.runs]} (seeds {seeds}); command: `{command}`\n\n"
    (args.out / "summary.md").write_text(header + summary)
    print(header + summary)


if __name__ == "__main__":
    main()
