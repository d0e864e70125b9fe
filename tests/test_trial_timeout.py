"""`bench run --trial-timeout`: a plug-in whose completer never returns (a deadlocked native
library, here a sleeping loop) costs exactly that trial, an `error` row naming the stage; its
worker is killed and replaced, the run finishes, every other row equals a run without the
plug-in, and `--retry-errors` reruns the trial into a folder that `bench check` accepts. Real
physics and worker processes; the Ray backend's case is in test_ray_backend.py."""

from __future__ import annotations

import contextlib
import os
import time
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest

from benchmark.methods.registry import Method, default_detector
from benchmark.results.check import run_folder_problems
from benchmark.results.trials import TIMING_COLUMNS, read_trials
from benchmark.run.config import RunConfig
from benchmark.run.runner import run_benchmark
from completion.completer import CompletionResult

HANG = f"hang={__name__}:hanging_method"
MARKER_ENV = "SIM3DSGRASP_TEST_HANG_MARKER"
# Seconds: 5-10x a jello trial on 2 busy cores (its job's first trial compiles the World).
LIMIT_S = 12.0
KEY = ["object_id", "pose_index", "seed", "method"]


class _HangsOnce:
    """The first call of the run (the one that creates the marker file) never returns; later
    calls predict the observed points again, as a completer that adds nothing would."""

    def __call__(self, points_world):
        with contextlib.suppress(FileExistsError):
            os.close(os.open(os.environ[MARKER_ENV], os.O_CREAT | os.O_EXCL))
            while True:
                time.sleep(1.0)
        return CompletionResult(
            merged_world=points_world,
            predicted_world=points_world[:1],
            observed_world=points_world[1:],
        )


def hanging_method() -> Method:
    return Method("ignored", default_detector, lambda context: _HangsOnce())


def stable(frame: pd.DataFrame) -> pd.DataFrame:
    """The rows without their timings, in key order."""
    return frame.drop(columns=list(TIMING_COLUMNS)).sort_values(KEY).reset_index(drop=True)


@pytest.fixture(scope="module")
def without_plugin(tmp_path_factory) -> pd.DataFrame:
    out = tmp_path_factory.mktemp("plain")
    config = RunConfig(objects="jello", trials=2, methods=("gpd",), workers=0)
    run_benchmark(out, config, progress=False)
    return stable(read_trials(out / "trials.csv"))


def check_hanging_run(out: Path, trials: int, without_plugin: pd.DataFrame) -> None:
    """The folder of a `gpd,hang` run: every trial once, one hang row timed out in completion,
    the gpd rows those of the run without the plug-in."""
    rows = read_trials(out / "trials.csv")
    assert len(rows) == 2 * trials and not rows.duplicated(KEY).any()
    errors = rows[rows.reason == "error"]
    assert list(errors.method) == ["hang"], errors.message.tolist()
    assert errors.message.iloc[0].startswith(f"timed out after {LIMIT_S:g} s in completion")
    gpd = stable(rows[rows.method == "gpd"])
    pd.testing.assert_frame_equal(gpd, without_plugin[without_plugin.pose_index < trials])


@pytest.mark.parametrize("workers,trials", [(1, 1), (2, 2)])
def test_a_hanging_trial_costs_itself_only(
    tmp_path, monkeypatch, without_plugin, workers, trials
) -> None:
    monkeypatch.setenv(MARKER_ENV, str(tmp_path / "hung"))  # spawned workers inherit it
    out = tmp_path / "run"
    config = RunConfig(
        objects="jello",
        trials=trials,
        methods=("gpd", HANG),
        workers=workers,
        trial_timeout_s=LIMIT_S,
    )
    outcome = run_benchmark(out, config, progress=False)
    assert outcome.n_missing == 0
    check_hanging_run(out, trials, without_plugin)
    assert run_benchmark(out, replace(config, retry_errors=True), progress=False).n_run == 1
    assert run_folder_problems(out) == []


def test_a_hanging_trial_on_ray(tmp_path, monkeypatch, without_plugin) -> None:
    ray = pytest.importorskip("ray")
    monkeypatch.setenv(MARKER_ENV, str(tmp_path / "hung"))  # the new local cluster inherits it
    out = tmp_path / "run"
    config = RunConfig(
        objects="jello",
        trials=2,
        methods=("gpd", HANG),
        workers=2,
        backend="ray",
        trial_timeout_s=LIMIT_S,
    )
    try:
        assert run_benchmark(out, config, progress=False).n_missing == 0
    finally:
        ray.shutdown()
    check_hanging_run(out, 2, without_plugin)
