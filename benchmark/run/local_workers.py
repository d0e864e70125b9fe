"""The local backend of `bench run`: spawned worker processes, one duplex pipe each.

The parent hands a worker one job at a time; the worker sends each trial's row as soon as that
trial finishes, as a pipe write with no feeder thread, so a row sent before a crash is never lost,
and a worker's death is end-of-file on its pipe after its last row. A worker also reports each
stage of its trial as it begins; one whose trial runs past `trial_timeout_s` is killed (SIGKILL:
a hung native library may ignore anything gentler) and replaced. What a death or a timeout costs
is decided by benchmark.run.scheduling.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any

from benchmark.run.scheduling import (
    Assignment,
    Job,
    JobRows,
    LostRow,
    Row,
    Scheduler,
    poll_interval_s,
)


def _worker_main(conn: Connection, job_rows: JobRows, setup: Callable[[], None]) -> None:
    """Worker process: ready, then jobs from the pipe until None, one ("row", row) per trial."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops us
    try:
        setup()
        conn.send(("ready", None))

        def on_stage(stage: str) -> None:
            conn.send(("stage", stage))

        while (job := conn.recv()) is not None:
            for row in job_rows(job, on_stage):
                conn.send(("row", row))
            conn.send(("idle", None))
    except BaseException:  # the parent records it against the running trial
        conn.send(("crash", traceback.format_exc()))
        raise


def describe_exit(exitcode: int | None) -> str:
    """'killed by SIGSEGV' / 'exit code 3' for a process's exit code."""
    if exitcode is None or exitcode >= 0:
        return f"exit code {exitcode}"
    try:
        name = signal.Signals(-exitcode).name
    except ValueError:
        name = f"signal {-exitcode}"
    if name == "SIGKILL":
        return "killed by SIGKILL (out of memory, or killed from outside)"
    return f"killed by {name}"


@dataclass
class _Worker(Assignment):
    process: Any = None
    conn: Any = None
    crash: str = ""


def _nothing() -> None:
    pass


def run_in_workers(
    jobs: list[Job],
    workers: int,
    job_rows: JobRows,
    emit: Callable[[Row], None],
    lost_row: LostRow,
    setup: Callable[[], None] = _nothing,
    trial_timeout_s: float = 0.0,
) -> int:
    """Run `jobs` in `workers` spawned processes (job_rows and setup must be picklable: module
    functions or functools.partial of them); `emit` gets every row, in the parent, including
    `lost_row(job, pose, method, message)` for a trial whose worker died or ran longer than
    trial_timeout_s (0: no limit). Returns the deaths (timeouts included)."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")  # inherited by the spawned workers
    ctx = mp.get_context("spawn")
    book = Scheduler(jobs, emit, lost_row)
    size = min(workers, len(jobs))
    pool: list[_Worker] = []

    def start() -> None:
        parent, child = ctx.Pipe()
        process = ctx.Process(target=_worker_main, args=(child, job_rows, setup), daemon=True)
        process.start()
        child.close()  # only the worker holds it now: its death is EOF here
        pool.append(_Worker(process=process, conn=parent))

    def remove(worker: _Worker) -> None:
        worker.process.join()
        worker.conn.close()
        pool.remove(worker)

    def on_exit(worker: _Worker) -> None:
        remove(worker)
        why = describe_exit(worker.process.exitcode)
        if worker.crash:
            why += ": " + worker.crash.strip().splitlines()[-1]
        book.lost(worker, why)

    def kill(worker: _Worker, limit_s: float) -> None:
        worker.process.kill()
        remove(worker)
        book.timed_out(worker, limit_s)

    poll_s = poll_interval_s(trial_timeout_s)
    try:
        while book.unfinished(pool):
            for worker in book.overdue(pool, trial_timeout_s):
                kill(worker, trial_timeout_s)
            for _ in range(book.to_start(pool, size)):
                start()
            by_conn = {w.conn: w for w in pool}
            for ready_conn in wait(list(by_conn), timeout=poll_s):
                worker = by_conn[ready_conn]
                conn = worker.conn
                try:
                    kind, payload = conn.recv()
                except (EOFError, OSError):
                    on_exit(worker)
                    continue
                if kind == "ready":
                    conn.send(book.ready(worker))
                elif kind == "row":
                    book.row(worker, payload)
                elif kind == "stage":
                    worker.stage = payload
                elif kind == "idle":
                    conn.send(book.give(worker))  # None: stop
                else:  # "crash": the traceback; the exit follows
                    worker.crash = payload
    finally:
        for worker in pool:
            if worker.job is not None or not worker.ready:  # the rest were told to stop
                worker.process.terminate()
            worker.process.join(timeout=10)
    return book.deaths
