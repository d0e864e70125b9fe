"""The local backend of `bench run`: spawned worker processes, one duplex pipe each.

The parent hands a worker one job at a time; the worker sends each trial's row as soon as that
trial finishes, as a pipe write with no feeder thread, so a row sent before a crash is never lost,
and a worker's death is end-of-file on its pipe after its last row. What a death costs is decided
by benchmark.run.scheduling.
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

from benchmark.run.scheduling import Assignment, Job, JobRows, LostRow, Row, Scheduler


def _worker_main(conn: Connection, job_rows: JobRows, setup: Callable[[], None]) -> None:
    """Worker process: ready, then jobs from the pipe until None, one ("row", row) per trial."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops us
    try:
        setup()
        conn.send(("ready", None))
        while (job := conn.recv()) is not None:
            for row in job_rows(job):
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
) -> int:
    """Run `jobs` in `workers` spawned processes (job_rows and setup must be picklable: module
    functions or functools.partial of them); `emit` gets every row, in the parent, including
    `lost_row(job, pose, method, message)` for a trial whose worker died. Returns the deaths."""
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

    def on_exit(worker: _Worker) -> None:
        worker.process.join()
        worker.conn.close()
        pool.remove(worker)
        why = describe_exit(worker.process.exitcode)
        if worker.crash:
            why += ": " + worker.crash.strip().splitlines()[-1]
        book.lost(worker, why)

    try:
        while book.unfinished(pool):
            for _ in range(book.to_start(pool, size)):
                start()
            by_conn = {w.conn: w for w in pool}
            for conn in wait(list(by_conn), timeout=1.0):
                worker = by_conn[conn]
                try:
                    kind, payload = conn.recv()
                except (EOFError, OSError):
                    on_exit(worker)
                    continue
                if kind == "ready":
                    conn.send(book.ready(worker))
                elif kind == "row":
                    book.row(worker, payload)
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
