"""Check that a `bench run` folder is complete and parses (for CI; success rates are not checked).

Usage: python scripts/tools/check_run_outputs.py RUN_DIR [--trials N]
Checks: trials.csv has the expected columns, one row per (object, pose, seed, method) of run.json
(N trials per object when given, else run.json's), no `error` rows; summary.csv has an Avg row per
method; summary.md has the Table IV header; summary.png is a PNG; report.html has the grid and
its data; run.json says "complete"; each
trial's artefacts (grasps .json, partial.ply, depth.png) exist and parse. Exit 1 with the list of
problems otherwise.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd
from PIL import Image

from benchmark.results.files import read_ply
from benchmark.run.runner import read_trials
from benchmark.run.trial import COLUMNS, artifact_dir, safe_name


def problems(run: Path, trials_per_object: int | None) -> list[str]:
    found = []
    meta = json.loads((run / "run.json").read_text())
    if meta.get("status") != "complete":
        found.append(f"run.json status is {meta.get('status')!r}, not 'complete'")
    trials = read_trials(run / "trials.csv")
    if list(trials.columns) != list(COLUMNS):
        found.append("trials.csv columns differ from benchmark.run.trial.COLUMNS")
    methods = [m["name"] for m in meta["methods"]]
    objects = [o["id"] for o in meta["objects"]]
    poses = trials_per_object or meta["trials_per_object"]
    expected = {(o, p, meta["seed"], m) for o in objects for p in range(poses) for m in methods}
    keys = list(trials[["object_id", "pose_index", "seed", "method"]].itertuples(index=False))
    if len(keys) != len(set(keys)):
        found.append("trials.csv has duplicate trials")
    if {tuple(k) for k in keys} != expected:
        found.append(f"trials.csv has {len(set(keys))} trials, expected {len(expected)}")
    errors = trials[trials["reason"] == "error"]
    found += [
        f"error trial {tuple(r[:4])}: {r[-1]}"
        for r in errors[["object_id", "pose_index", "seed", "method", "message"]].itertuples(
            index=False
        )
    ]
    summary = pd.read_csv(run / "summary.csv")
    if set(summary.loc[summary["object"] == "Avg", "method"]) != set(methods):
        found.append("summary.csv lacks an Avg row per method")
    if "| Method | Avg |" not in (run / "summary.md").read_text():
        found.append("summary.md lacks the Table IV header")
    if Image.open(run / "summary.png").format != "PNG":
        found.append("summary.png is not a PNG")
    page = (run / "report.html").read_text() if (run / "report.html").is_file() else ""
    if "id='grid'" not in page or 'id="data"' not in page:
        found.append("report.html is missing or lacks the grid and its data")
    for o, p, _, m in sorted(expected):
        pose_dir = artifact_dir(run, o, p)
        try:
            json.loads((pose_dir / f"{safe_name(m)}.json").read_text())
            read_ply(pose_dir / "partial.ply")
            Image.open(pose_dir / "depth.png").load()
        except (OSError, ValueError) as exc:
            found.append(f"artefacts of {o} pose {p} {m}: {exc}")
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--trials", type=int, default=None)
    args = parser.parse_args()
    found = problems(args.run, args.trials)
    for line in found:
        print(f"check_run_outputs: {line}", file=sys.stderr)
    if found:
        sys.exit(1)
    print(f"{args.run}: all outputs present and parsed")


if __name__ == "__main__":
    main()
