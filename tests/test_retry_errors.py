"""`bench run --retry-errors`: the trials whose rows are `error` are redone and their rows replaced;
nothing else is rerun and no trial gets two rows. The error comes from a plug-in whose detector
kills its worker process the first time it runs (a segfaulting library, the OOM killer), as a
transient fault would; real physics and worker processes throughout."""

from __future__ import annotations

import os
import signal
from dataclasses import replace
from pathlib import Path

from benchmark.methods.registry import Method, default_detector
from benchmark.results.trials import COLUMNS, TrialLog, TrialRow, drop_trials, read_rows
from benchmark.run.config import RunConfig
from benchmark.run.runner import run_benchmark

MARKER_ENV = "SIM3DSGRASP_TEST_CRASH_MARKER"
FLAKY = f"flaky={__name__}:crash_once_method"
KEY = ("object_id", "pose_index", "seed", "method")


class _CrashOnceDetector:
    """The default detector, after killing its process once (a marker file remembers it)."""

    def __init__(self) -> None:
        self._detector = default_detector()

    def __call__(self, points_world, camera_pos_world):
        marker = Path(os.environ[MARKER_ENV])
        if not marker.exists():
            marker.write_text("crashed once\n")
            os.kill(os.getpid(), signal.SIGKILL)  # as the OOM killer does
        return self._detector(points_world, camera_pos_world)


def crash_once_method() -> Method:
    return Method("ignored", _CrashOnceDetector)


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


def test_retry_errors_redoes_exactly_the_error_rows(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv(MARKER_ENV, str(tmp_path / "crashed"))  # spawned workers inherit it
    out = tmp_path / "run"
    config = RunConfig(
        objects="jello", trials=1, methods=("gpd", FLAKY), workers=1, save_artifacts=False
    )
    first = run_benchmark(out, config, progress=False)
    assert first.n_run == 2
    rows = {r["method"]: r for r in read_rows(out / "trials.csv")}
    assert rows["flaky"]["reason"] == "error" and "SIGKILL" in rows["flaky"]["message"]
    assert rows["gpd"]["reason"] != "error"
    gpd_line = next(line for line in _lines(out / "trials.csv") if ",gpd," in line)

    # A plain rerun counts the error row as done.
    assert run_benchmark(out, config, progress=False).n_run == 0

    retried = run_benchmark(out, replace(config, retry_errors=True), progress=False)
    assert (retried.n_run, retried.n_skipped, retried.n_missing) == (1, 1, 0)
    lines = _lines(out / "trials.csv")
    assert lines[0] == ",".join(COLUMNS) and len(lines) == 3
    assert gpd_line in lines  # the finished trial is kept byte for byte
    rows = {r["method"]: r for r in read_rows(out / "trials.csv")}
    assert rows["flaky"]["reason"] != "error", rows["flaky"]["message"]
    # With the crash gone the plug-in is the default detector: gpd's grasp and outcome.
    for column in ("success", "reason", "executed_rank", "grasp_x_m", "grasp_score"):
        assert rows["flaky"][column] == rows["gpd"][column]

    # Nothing left to retry: nothing is rerun.
    again = run_benchmark(out, replace(config, retry_errors=True), progress=False)
    assert again.n_run == 0 and len(_lines(out / "trials.csv")) == 3


def test_drop_trials_keeps_every_other_line(tmp_path) -> None:
    path = tmp_path / "trials.csv"
    log = TrialLog(path)
    for pose, reason in enumerate(["", "error", "missed"]):
        message = 'a, quoted "message"' if pose == 2 else ""
        row = TrialRow(object="x", object_id="x", pose_index=pose, seed=0, method="gpd")
        log.append(row.replace(reason=reason, message=message))
    log.close()
    before = _lines(path)
    assert drop_trials(path, {("x", 1, 0, "gpd"), ("x", 9, 0, "gpd")}) == 1
    assert _lines(path) == [before[0], before[1], before[3]]
    assert not path.with_name("trials.csv.tmp").exists()


def test_drop_trials_without_a_trials_csv_drops_nothing(tmp_path) -> None:
    assert drop_trials(tmp_path / "none.csv", {("x", 0, 0, "gpd")}) == 0
