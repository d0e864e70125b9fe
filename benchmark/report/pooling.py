"""`bench pool`: finished `bench run` folders of one table (e.g. seeds 0 and 1) as one summary.

The runs' trials.csv are concatenated and reported exactly as `bench run` reports one folder
(benchmark.report.tables.write_report): Wilson intervals over all pooled trials, and the exact
McNemar test paired by (object, pose, seed), so a pose under seed 0 and the same index under seed
1 are different pairs. The runs must have the same methods and objects, and different seeds.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from assets.errors import UserError
from benchmark.report.tables import write_report
from benchmark.results.run_folder import RUN_JSON, TRIALS_CSV
from benchmark.results.trials import read_trials


class PoolError(UserError, ValueError):
    """Runs that cannot be pooled (another table, a shared seed, not a run folder)."""


@dataclass(frozen=True)
class Pooled:
    trials: pd.DataFrame
    methods: list[str]
    objects: list[tuple[str, str]]  # (object id, label)
    seeds: list[int]


def pool_runs(runs: Sequence[Path]) -> Pooled:
    """The trials of `runs` together, with the table's methods and objects (PoolError when the
    runs are not the same table under different seeds)."""
    metas = []
    for run in runs:
        if not (Path(run) / RUN_JSON).is_file() or not (Path(run) / TRIALS_CSV).is_file():
            raise PoolError(f"{run}: not a `bench run` folder (no {RUN_JSON} / {TRIALS_CSV})")
        metas.append(json.loads((Path(run) / RUN_JSON).read_text()))
    first = metas[0]
    if any((m["methods"], m["objects"]) != (first["methods"], first["objects"]) for m in metas):
        raise PoolError("the runs have different methods or objects: pool runs of one table only")
    seeds = [int(m["seed"]) for m in metas]
    if len(set(seeds)) != len(seeds):
        raise PoolError(f"two runs share a seed ({seeds}): their trials would be counted twice")
    frames = [read_trials(Path(run) / TRIALS_CSV) for run in runs]
    return Pooled(
        pd.concat(frames, ignore_index=True),
        [m["name"] for m in first["methods"]],
        [(o["id"], o["label"]) for o in first["objects"]],
        seeds,
    )


def write_pooled(runs: Sequence[Path], out_dir: Path, command: str) -> str:
    """summary.csv / .md / .png of the pooled runs into out_dir; returns summary.md's text, whose
    first line names the runs, their seeds and `command`."""
    pooled = pool_runs(runs)
    out_dir.mkdir(parents=True, exist_ok=True)
    runs_by_seed = {seed: Path(run) for seed, run in zip(pooled.seeds, runs, strict=True)}
    write_report(out_dir, pooled.trials, pooled.methods, pooled.objects, runs_by_seed)
    header = (
        f"Pooled runs {[str(r) for r in runs]} (seeds {pooled.seeds}); command: `{command}`\n\n"
    )
    text = header + (out_dir / "summary.md").read_text()
    (out_dir / "summary.md").write_text(text)
    return text
