"""`bench pool` on the committed seed-0 and seed-1 tables: every trial counted once, and runs
that are not one table under different seeds refused with a one-line error."""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmark.cli.main import main
from benchmark.report.pooling import PoolError, pool_runs, write_pooled
from benchmark.results.trials import read_trials

REPO = Path(__file__).resolve().parents[1]
SEED0, SEED1 = REPO / "results/benchmark", REPO / "results/benchmark_seed1"


def test_pooling_two_seeds_keeps_every_trial(tmp_path: Path) -> None:
    pooled = pool_runs([SEED0, SEED1])
    n0, n1 = (len(read_trials(run / "trials.csv")) for run in (SEED0, SEED1))
    assert len(pooled.trials) == n0 + n1 and pooled.seeds == [0, 1]
    assert not pooled.trials.duplicated(["object_id", "pose_index", "seed", "method"]).any()
    text = write_pooled([SEED0, SEED1], tmp_path, "bench pool ...")
    assert text.startswith("Pooled runs") and "McNemar" in text
    assert (tmp_path / "summary.csv").stat().st_size > 0
    # report.html of the pooled trials (tests/test_report_html.py drives such pages in Chromium).
    assert f"<p>{n0 + n1} trials," in (tmp_path / "report.html").read_text()


def test_runs_that_cannot_be_pooled_are_refused(tmp_path: Path, capsys) -> None:
    with pytest.raises(PoolError, match="share a seed"):
        pool_runs([SEED0, SEED0])
    with pytest.raises(PoolError, match="different methods or objects"):
        pool_runs([SEED0, REPO / "results/completion/benchmark_free36_seed1"])
    assert main(["pool", "--runs", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "not a `bench run` folder" in capsys.readouterr().err
