"""timing.md of a run folder: where `bench run`'s time went, from the trials' own clocks.

Per stage (t_* columns of trials.csv): the median per run of it and the summed seconds. Settle and
perception run once per pose and are shared by its methods (counted once per pose); completion
counts only the trials of methods with a completer. Share = a stage's summed seconds over the
run's worker-seconds (wall time x workers, summed over the invocations that filled the folder);
what is left is worker start, imports, World compiles, restoring states and writing artifacts.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from benchmark.results.files import markdown_table

PER_POSE = ("t_settle_s", "t_perception_s")
PER_TRIAL = ("t_completion_s", "t_detection_s", "t_execution_s")


def _timed(trials: pd.DataFrame) -> pd.DataFrame:
    return trials[trials["reason"] != "error"]


def _completed(trials: pd.DataFrame) -> pd.DataFrame:
    """The trials of methods with a completer (the only ones with a completion time)."""
    return trials[trials["n_points_completed"].astype(str).str.strip() != ""]


def _seconds(frame: pd.DataFrame, column: str) -> pd.Series:
    return pd.to_numeric(frame[column], errors="coerce").dropna()


def stage_table(trials: pd.DataFrame, worker_s: float) -> pd.DataFrame:
    """One row per stage: stage, runs (per pose / per trial), median s, sum s, share of
    `worker_s` (the run's wall time x workers)."""
    ok = _timed(trials)
    poses = ok.drop_duplicates(["object_id", "pose_index", "seed"])
    rows = []
    for column in PER_POSE + PER_TRIAL:
        source = poses if column in PER_POSE else ok
        if column == "t_completion_s":
            source = _completed(ok)
        values = _seconds(source, column)
        total = float(values.sum())
        rows.append(
            [
                column[2:-2],
                "per pose" if column in PER_POSE else "per trial",
                f"{values.median():.3f}" if len(values) else "-",
                f"{total:.1f}",
                f"{100 * total / worker_s:.0f}%" if worker_s > 0 else "-",
            ]
        )
    return pd.DataFrame(rows, columns=["stage", "runs", "median s", "sum s", "share"])


def method_table(trials: pd.DataFrame, methods: Sequence[str]) -> pd.DataFrame:
    """Median seconds per trial of each method's own stages (completion, detection, execution)."""
    ok = _timed(trials)
    rows = []
    for name in methods:
        own = ok[ok["method"] == name]
        cells = [name, str(len(own))]
        for column in PER_TRIAL:
            values = _seconds(_completed(own) if column == "t_completion_s" else own, column)
            cells.append(f"{values.median():.3f}" if len(values) else "-")
        rows.append(cells)
    return pd.DataFrame(
        rows, columns=["method", "trials", "completion s", "detection s", "execution s"]
    )


def timing_markdown(
    trials: pd.DataFrame, methods: Sequence[str], wall_s: float, worker_s: float, workers: int
) -> str:
    """The text of timing.md: the last invocation's wall time and the two tables."""
    n_err = int((trials["reason"] == "error").sum())
    return "\n".join(
        [
            "# Where the time of `bench run` went",
            "",
            f"{len(trials)} trials, {n_err} of them errors (left out here). Last invocation: "
            f"{wall_s:.0f} s wall with {workers} worker(s) on {os.cpu_count()} cores; all "
            f"invocations: {worker_s:.0f} worker-seconds.",
            "",
            "Median s is per run of the stage; share = the stage's summed seconds over the "
            "worker-seconds (the rest: worker start, imports, World compiles, artifacts). Settle "
            "and perception run once per pose, shared by its methods.",
            "",
            markdown_table(stage_table(trials, worker_s), index=False),
            "",
            "Per method (median s per trial):",
            "",
            markdown_table(method_table(trials, methods), index=False),
            "",
        ]
    )


def write_timing(
    out_dir: Path,
    trials: pd.DataFrame,
    methods: Sequence[str],
    wall_s: float,
    worker_s: float,
    workers: int,
) -> Path:
    """Write out_dir/timing.md (see timing_markdown); returns its path."""
    path = Path(out_dir) / "timing.md"
    path.write_text(timing_markdown(trials, methods, wall_s, worker_s, workers))
    return path
