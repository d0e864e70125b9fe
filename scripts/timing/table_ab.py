"""Whole-table A/B: the default `bench run` table with an older revision and with this checkout,
interleaved (old, new, old, new, ...), each into a fresh folder; per-trial ratios new/old.

    python scripts/timing/table_ab.py --baseline-rev d15134f --rounds 2 \
        --report results/benchmark/timing_ab.md

The baseline runs from --baseline-rev's files in a temporary folder (_revision.tree_at; same venv,
its own code on PYTHONPATH), so both sides build the same hull cache and load the same weights.
Reports each run's wall time; over every (trial, round), the median ratio new/old of
t_detection_s, t_execution_s and t_total_s and the median seconds of each side; whether the rows
(every column but the timings) are identical, and how many trials' outcomes (success, reason)
differ, with the run folders kept for a closer look (scripts/tools/same_trials.py).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from _revision import REPO, tree_at  # (this script's folder is on sys.path)

KEY = ["object_id", "pose_index", "seed", "method"]
RATIOS = ("t_detection_s", "t_execution_s", "t_total_s")


def _run(tree: Path, out: Path, args: argparse.Namespace) -> float:
    cmd = [sys.executable, "-m", "benchmark.cli.main", "run", "--objects", args.objects]
    cmd += ["--trials", str(args.trials), "--methods", args.methods, "--workers", "2"]
    cmd += ["--out", str(out), "--quiet", "--no-save-artifacts"]
    env = {**os.environ, "PYTHONPATH": str(tree)}
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=tree, env=env, check=True, capture_output=True)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-rev", required=True, help="git revision of the old side")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--objects", default="all")
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--methods", default="gpd,gpd+completion")
    parser.add_argument("--report", type=Path, default=None)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="table_ab-"))
    walls: dict[str, list[float]] = {"old": [], "new": []}
    ratios: dict[str, list[float]] = {c: [] for c in RATIOS}
    seconds: dict[str, dict[str, list[float]]] = {s: {c: [] for c in RATIOS} for s in walls}
    identical, flips = [], []
    with tree_at(args.baseline_rev) as old_tree:
        for i in range(args.rounds):
            runs = {}
            for side, tree in (("old", old_tree), ("new", REPO)):
                runs[side] = work / f"{side}_{i}"
                walls[side].append(_run(tree, runs[side], args))
            old, new = (
                pd.read_csv(runs[s] / "trials.csv", dtype=str, keep_default_na=False)
                for s in ("old", "new")
            )
            cols = [c for c in old.columns if not c.endswith("_s")]
            identical.append(
                old[cols]
                .sort_values(KEY)
                .reset_index(drop=True)
                .equals(new[cols].sort_values(KEY).reset_index(drop=True))
            )
            o, n = (f.set_index(KEY) for f in (old, new))
            for c in RATIOS:
                ratios[c] += list((n[c].astype(float) / o[c].astype(float)).dropna())
                for side, frame in (("old", o), ("new", n)):
                    seconds[side][c] += list(frame[c].replace("", np.nan).astype(float).dropna())
            outcome = ["success", "reason"]
            flips.append(int((o[outcome] != n.loc[o.index, outcome]).any(axis=1).sum()))
    command = "python scripts/timing/table_ab.py " + " ".join(sys.argv[1:])
    lines = [
        f"# Whole-table A/B: {args.baseline_rev} vs this checkout",
        "",
        f"Command: `{command}`; {args.objects} x {args.trials} poses x {args.methods}, 2 workers, "
        f"{args.rounds} interleaved rounds, {os.cpu_count()} cores, load average at the end "
        f"{os.getloadavg()[0]:.1f}.",
        "",
        f"Wall s per run: old {', '.join(f'{w:.0f}' for w in walls['old'])}; new "
        f"{', '.join(f'{w:.0f}' for w in walls['new'])}. Rows identical (all but timings): "
        f"{sum(identical)}/{len(identical)} rounds. Trials whose outcome (success, reason) "
        f"differs, per round: {', '.join(map(str, flips))} of {len(old)} (folders: {work}).",
        "",
        "| per-trial time | median ratio new/old | median s old | median s new |",
        "|---|---|---|---|",
        *(
            f"| {c} | {np.median(ratios[c]):.3f} | {np.median(seconds['old'][c]):.3f} | "
            f"{np.median(seconds['new'][c]):.3f} |"
            for c in RATIOS
        ),
        "",
    ]
    text = "\n".join(lines)
    print(text)
    if args.report is not None:
        args.report.write_text(text)


if __name__ == "__main__":
    main()
