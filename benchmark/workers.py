"""Worker processes for `bench run`: jobs out, trial rows back, and no trial lost to a dead worker.

Each worker is a spawned process with one duplex pipe to the parent. The parent hands it one job at
a time and the worker sends each trial's row as soon as that trial finishes (a pipe write, with no
feeder thread: a row sent before a crash is never lost). Trials within a job run in job order, so
when a worker dies (a segfaulting plug-in, SIGKILL from outside or the OOM killer) the trial it was
running is the first of its job without a row: that trial gets an `error` row naming the signal or
exit code, the rest of the job goes back to the front of the queue, and a new worker takes over.
Every death costs exactly one trial, so a run always finishes.

A worker that dies before it is ready (its imports failed) is not a trial's fault: its job is
requeued, and the run stops after `STARTUP_FAILURES` such deaths in a row.
"""

from __future__ import annotations

import collections
import multiprocessing as mp
import os
import signal
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import Any

STARTUP_FAILURES = 3


class WorkerStartupError(RuntimeError):
    """Workers die before running anything (e.g. a broken install): the run cannot go on."""


@dataclass(frozen=True)
class Job:
    """Trials one worker runs with one World: poses of one object, each with its methods."""

    object_id: str
    poses: tuple[tuple[int, tuple[str, ...]], ...]

    def trials(self) -> list[tuple[int, str]]:
        """(pose, method) in the order the worker runs them."""
        return [(pose, name) for pose, names in self.poses for name in names]


def job_of(object_id: str, trials: list[tuple[int, str]]) -> Job:
    """The job of `trials` (pose, method) of one object, in their order."""
    poses: dict[int, list[str]] = {}
    for pose, name in trials:
        poses.setdefault(pose, []).append(name)
    return Job(object_id, tuple((pose, tuple(names)) for pose, names in poses.items()))


JobRows = Callable[[Job], Iterator[dict[str, Any]]]
LostRow = Callable[[Job, int, str, str], dict[str, Any]]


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
class _Worker:
    process: Any
    conn: Connection
    ready: bool = False
    job: Job | None = None
    pending: list[tuple[int, str]] = field(default_factory=list)
    crash: str = ""


class _Pool:
    """The parent's side: a queue of jobs, the workers, and what each is running."""

    def __init__(
        self,
        jobs: list[Job],
        workers: int,
        job_rows: JobRows,
        setup: Callable[[], None],
        emit: Callable[[dict[str, Any]], None],
        lost_row: LostRow,
    ) -> None:
        self.ctx = mp.get_context("spawn")
        self.todo = collections.deque(jobs)
        self.size = min(workers, len(jobs))
        self.job_rows, self.setup, self.emit, self.lost_row = job_rows, setup, emit, lost_row
        self.workers: list[_Worker] = []
        self.deaths = 0
        self.startup_failures = 0

    def _start(self) -> None:
        parent, child = self.ctx.Pipe()
        process = self.ctx.Process(
            target=_worker_main, args=(child, self.job_rows, self.setup), daemon=True
        )
        process.start()
        child.close()  # only the worker holds it now: its death is EOF here
        self.workers.append(_Worker(process, parent))

    def _give(self, worker: _Worker) -> None:
        worker.job = self.todo.popleft() if self.todo else None
        worker.pending = worker.job.trials() if worker.job else []
        worker.conn.send(worker.job)  # None: stop

    def _on_message(self, worker: _Worker, kind: str, payload: Any) -> None:
        if kind == "ready":
            worker.ready, self.startup_failures = True, 0
            self._give(worker)
        elif kind == "row":
            key = (int(payload["pose_index"]), payload["method"])
            if key in worker.pending:
                worker.pending.remove(key)
            self.emit(payload)
        elif kind == "idle":
            self._give(worker)
        else:  # "crash": the traceback; the exit follows
            worker.crash = payload

    def _on_exit(self, worker: _Worker) -> None:
        worker.process.join()
        worker.conn.close()
        self.workers.remove(worker)
        why = describe_exit(worker.process.exitcode)
        if worker.crash:
            why += ": " + worker.crash.strip().splitlines()[-1]
        if not worker.ready:  # its imports or setup failed: no trial's fault
            self.deaths += 1
            self.startup_failures += 1
            if self.startup_failures >= STARTUP_FAILURES:
                raise WorkerStartupError(
                    f"{STARTUP_FAILURES} worker processes died before running a trial ({why}); "
                    "run `bench run --workers 0` (in this process) to see the error"
                )
            return
        if worker.job is None:
            return  # it was told to stop
        self.deaths += 1
        (pose, name), rest = worker.pending[0], worker.pending[1:]
        message = f"the worker process running this trial died ({why}); the run went on"
        self.emit(self.lost_row(worker.job, pose, name, message))
        if rest:
            self.todo.appendleft(job_of(worker.job.object_id, rest))

    def run(self) -> int:
        """Run every job; returns the number of workers that died."""
        try:
            while self.todo or any(w.job is not None for w in self.workers):
                starting = sum(not w.ready for w in self.workers)
                while len(self.workers) < self.size and starting < len(self.todo):
                    self._start()
                    starting += 1
                by_conn = {w.conn: w for w in self.workers}
                for conn in wait(list(by_conn), timeout=1.0):
                    worker = by_conn[conn]
                    try:
                        kind, payload = conn.recv()
                    except (EOFError, OSError):
                        self._on_exit(worker)
                        continue
                    self._on_message(worker, kind, payload)
        except BaseException:  # Ctrl-C, SIGTERM, a startup failure: stop now
            for worker in self.workers:
                worker.process.terminate()
            raise
        finally:
            for worker in self.workers:
                if worker.job is not None or not worker.ready:  # the rest were told to stop
                    worker.process.terminate()
                worker.process.join(timeout=10)
        return self.deaths


def _nothing() -> None:
    pass


def run_in_workers(
    jobs: list[Job],
    workers: int,
    job_rows: JobRows,
    emit: Callable[[dict[str, Any]], None],
    lost_row: LostRow,
    setup: Callable[[], None] = _nothing,
) -> int:
    """Run `jobs` in `workers` spawned processes (job_rows and setup must be picklable: module
    functions or functools.partial of them); `emit` gets every row, in the parent, including
    `lost_row(job, pose, method, message)` for a trial whose worker died. Returns the deaths."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")  # inherited by the spawned workers
    return _Pool(jobs, workers, job_rows, setup, emit, lost_row).run()
