"""Jobs, and the driver's book of who runs what: the rule that no trial is lost to a dead worker.

A job is the trials of one object that one worker runs with one World, in job order, sending each
trial's row as soon as it finishes. So when a worker dies (a segfaulting plug-in, SIGKILL from
outside, the OOM killer, a lost cluster node) the trial it was running is the first of its job
without a row: that trial gets an `error` row saying why, the rest of the job goes back to the
front of the queue for another worker, and every death costs exactly one trial, so a run always
finishes. A worker that dies before it is ready (its imports failed) is no trial's fault: its job
is requeued, and the run stops after `STARTUP_FAILURES` such deaths in a row. A trial that runs
past the run's time limit (a hung plug-in, a deadlocked native library) is handled the same way: the
backend kills its worker and the trial gets an `error` row saying so (`Scheduler.timed_out`).

Backends (benchmark.run.local_workers: local processes; benchmark.run.ray_backend: a Ray cluster)
move jobs and rows; this module decides what each event means.
"""

from __future__ import annotations

import collections
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import TypeVar

from assets.errors import UserError
from benchmark.results.trials import TrialRow

STARTUP_FAILURES = 3

Row = TrialRow


class WorkerStartupError(UserError, RuntimeError):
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


# The stages of a trial, in the order they run, as a worker reports them (StageHook) so that a
# trial past the time limit says where it hung. "setup" is the World of the job's object, made
# before its first trial.
TRIAL_STAGES = ("setup", "perception", "completion", "detection", "execution")
StageHook = Callable[[str], None]


def no_stage(stage: str) -> None:
    """The stage hook where nothing watches the stages (a run in its own process: no limit)."""


# (job, the worker's stage hook) -> the job's rows, one per trial, in job order.
JobRows = Callable[[Job, StageHook], Iterator[Row]]
# (job, pose, method, message) -> the `error` row of a trial whose worker died.
LostRow = Callable[[Job, int, str, str], Row]


@dataclass
class Assignment:
    """What one worker is doing: starting (not ready), running `job`, or stopped (job None)."""

    ready: bool = False
    job: Job | None = None
    pending: list[tuple[int, str]] = field(default_factory=list)
    # When the running trial began (time.monotonic(): the job's start or the previous row), and
    # the stage its worker last reported.
    trial_started: float = 0.0
    stage: str = ""


# A backend's own worker record (an Assignment with its process or actor), so that `overdue`
# hands back the backend's type.
AssignmentT = TypeVar("AssignmentT", bound=Assignment)


def poll_interval_s(limit_s: float) -> float:
    """How often a backend looks for overdue trials (s): a tenth of the limit, at most 1 s (rows
    wake it at once)."""
    return min(1.0, limit_s / 10) if limit_s else 1.0


def timeout_message(limit_s: float, stage: str) -> str:
    """The `error` message of a trial that ran past the time limit in `stage` ('' = unknown)."""
    where = f" in {stage}" if stage else ""
    return (
        f"timed out after {limit_s:g} s{where}: its worker was killed and replaced, the run went "
        "on (bench run --trial-timeout)"
    )


class Scheduler:
    """The queue of jobs and the rule for rows and deaths (see the module docstring)."""

    def __init__(self, jobs: list[Job], emit: Callable[[Row], None], lost_row: LostRow) -> None:
        self.todo = collections.deque(jobs)
        self.emit, self.lost_row = emit, lost_row
        self.deaths = 0
        self._startup_failures = 0

    def unfinished(self, workers: Sequence[Assignment]) -> bool:
        return bool(self.todo) or any(w.job is not None for w in workers)

    def to_start(self, workers: Sequence[Assignment], size: int) -> int:
        """How many workers to start now: up to `size`, not more than queued jobs need."""
        starting = sum(not w.ready for w in workers)
        return max(0, min(size - len(workers), len(self.todo) - starting))

    def ready(self, worker: Assignment) -> Job | None:
        worker.ready, self._startup_failures = True, 0
        return self.give(worker)

    def give(self, worker: Assignment) -> Job | None:
        """The next job for an idle worker (None: none left, the worker should stop)."""
        worker.job = self.todo.popleft() if self.todo else None
        worker.pending = worker.job.trials() if worker.job else []
        worker.trial_started, worker.stage = time.monotonic(), ""
        return worker.job

    def row(self, worker: Assignment, row: Row) -> None:
        key = (row.pose_index, row.method)
        if key in worker.pending:
            worker.pending.remove(key)
        worker.trial_started, worker.stage = time.monotonic(), ""
        self.emit(row)

    def overdue(self, workers: Sequence[AssignmentT], limit_s: float) -> list[AssignmentT]:
        """The workers whose running trial has taken longer than limit_s (0: no limit)."""
        if not limit_s:
            return []
        now = time.monotonic()
        return [w for w in workers if w.pending and now - w.trial_started > limit_s]

    def timed_out(self, worker: Assignment, limit_s: float) -> None:
        """The backend killed `worker`, whose trial ran past limit_s: that trial's `error` row,
        the rest of its job requeued."""
        self.deaths += 1
        self._lose_trial(worker, timeout_message(limit_s, worker.stage))

    def lost(self, worker: Assignment, why: str) -> None:
        """The worker is gone (`why`: what killed it); record and requeue as the rule says."""
        if not worker.ready:
            self.deaths += 1
            self._startup_failures += 1
            if self._startup_failures >= STARTUP_FAILURES:
                raise WorkerStartupError(
                    f"{STARTUP_FAILURES} workers died before running a trial ({why}); "
                    "run `bench run --workers 0` (in this process) to see the error"
                )
            return
        if worker.job is None:
            return  # it was told to stop
        self.deaths += 1
        self._lose_trial(worker, f"the worker running this trial died ({why}); the run went on")

    def _lose_trial(self, worker: Assignment, message: str) -> None:
        """The running trial of a gone worker gets an `error` row, the rest of its job goes back
        to the front of the queue."""
        if worker.job is not None and worker.pending:  # else nothing of its job was lost
            (pose, name), rest = worker.pending[0], worker.pending[1:]
            self.emit(self.lost_row(worker.job, pose, name, message))
            if rest:
                self.todo.appendleft(job_of(worker.job.object_id, rest))
        worker.job, worker.pending = None, []
