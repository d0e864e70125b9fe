"""The worker pool of `bench run` (benchmark.run.local_workers) with trials that are plain
functions: a trial that kills its process, or never returns, costs exactly that trial, the rest of
the run finishes, and workers that cannot start stop the run with a message instead of looping."""

from __future__ import annotations

import os
import signal
import time

import pytest
from conftest import FakeRow

from benchmark.run.local_workers import describe_exit, run_in_workers
from benchmark.run.scheduling import Job, WorkerStartupError

DEADLY = {(0, "segv"): signal.SIGSEGV, (1, "kill"): signal.SIGKILL}


def fake_rows(job: Job, on_stage):
    """Rows of a fake trial: (pose, method) in DEADLY kills the worker with that signal; method
    "hang" at pose 0 never returns (from its completion stage on)."""
    for pose, name in job.trials():
        on_stage("perception")
        if (pose, name) in DEADLY:
            os.kill(os.getpid(), DEADLY[(pose, name)])
        on_stage("completion")
        while (pose, name) == (0, "hang"):
            time.sleep(1.0)
        yield FakeRow(object_id=job.object_id, pose_index=pose, method=name, pid=os.getpid())


def lost(job: Job, pose: int, name: str, message: str) -> dict:
    return FakeRow(object_id=job.object_id, pose_index=pose, method=name, lost=message)


def failing_setup() -> None:
    raise ImportError("no such library")


def _jobs() -> list[Job]:
    methods = ("gpd", "segv", "kill", "oracle")
    return [Job(o, tuple((pose, methods) for pose in range(2))) for o in ("a", "b")]


@pytest.mark.parametrize("workers", [1, 2])
def test_a_dying_worker_costs_one_trial_and_is_replaced(workers: int) -> None:
    rows: list[dict] = []
    deaths = run_in_workers(_jobs(), workers, fake_rows, rows.append, lost)
    keys = [(r["object_id"], r["pose_index"], r["method"]) for r in rows]
    assert len(keys) == len(set(keys)) == 16  # every trial once, none lost
    errors = {k: r["lost"] for k, r in zip(keys, rows, strict=True) if "lost" in r}
    assert set(errors) == {(o, 0, "segv") for o in "ab"} | {(o, 1, "kill") for o in "ab"}
    assert deaths == 4
    assert "killed by SIGSEGV" in errors[("a", 0, "segv")]
    assert "SIGKILL (out of memory" in errors[("b", 1, "kill")]
    # The trials after a death ran in a new process.
    pids = {k: r["pid"] for k, r in zip(keys, rows, strict=True) if "pid" in r}
    assert pids[("a", 0, "gpd")] != pids[("a", 0, "kill")]


@pytest.mark.parametrize("workers", [1, 2])
def test_a_trial_past_the_time_limit_costs_that_trial_and_its_worker(workers: int) -> None:
    jobs = [Job(o, tuple((pose, ("gpd", "hang", "oracle")) for pose in range(2))) for o in "ab"]
    rows: list[dict] = []
    t0 = time.monotonic()
    deaths = run_in_workers(jobs, workers, fake_rows, rows.append, lost, trial_timeout_s=1.5)
    assert time.monotonic() - t0 < 60
    keys = [(r["object_id"], r["pose_index"], r["method"]) for r in rows]
    assert len(keys) == len(set(keys)) == 12 and deaths == 2
    errors = {k: r["lost"] for k, r in zip(keys, rows, strict=True) if "lost" in r}
    assert set(errors) == {("a", 0, "hang"), ("b", 0, "hang")}
    assert errors[("a", 0, "hang")].startswith("timed out after 1.5 s in completion: its worker")
    pids = {k: r["pid"] for k, r in zip(keys, rows, strict=True) if "pid" in r}
    assert pids[("a", 0, "gpd")] != pids[("a", 0, "oracle")]  # a new worker after the kill


def test_no_time_limit_by_zero() -> None:
    rows: list[dict] = []
    jobs = [Job("a", ((0, ("gpd", "oracle")),))]
    assert run_in_workers(jobs, 1, fake_rows, rows.append, lost, trial_timeout_s=0) == 0
    assert [r["method"] for r in rows] == ["gpd", "oracle"]


def test_workers_that_cannot_start_stop_the_run() -> None:
    with pytest.raises(WorkerStartupError, match="ImportError: no such library.*--workers 0"):
        run_in_workers(_jobs(), 1, fake_rows, lambda row: None, lost, setup=failing_setup)


def test_exit_codes_are_named() -> None:
    assert describe_exit(-11) == "killed by SIGSEGV"
    assert describe_exit(3) == "exit code 3"
