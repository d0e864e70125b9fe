"""Jobs, and the driver's book of who runs what: the rule that no trial is lost to a dead worker.

A job is the trials of one object that one worker runs with one World, in job order, sending each
trial's row as soon as it finishes. So when a worker dies (a segfaulting plug-in, SIGKILL from
outside, the OOM killer, a lost cluster node) the trial it was running is the first of its job
without a row: that trial gets an `error` row saying why, the rest of the job goes back to the
front of the queue for another worker, and every death costs exactly one trial, so a run always
finishes. A worker that dies before it is ready (its imports failed) is no trial's fault: its job
is requeued, and the run stops after `STARTUP_FAILURES` such deaths in a row.

Backends (benchmark.run.local_workers: local processes; benchmark.run.ray_backend: a Ray cluster)
move jobs and rows; this module decides what each event means.
"""

from __future__ import annotations

import collections
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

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


JobRows = Callable[[Job], Iterator[Row]]
# (job, pose, method, message) -> the `error` row of a trial whose worker died.
LostRow = Callable[[Job, int, str, str], Row]


@dataclass
class Assignment:
    """What one worker is doing: starting (not ready), running `job`, or stopped (job None)."""

    ready: bool = False
    job: Job | None = None
    pending: list[tuple[int, str]] = field(default_factory=list)


class Scheduler:
    """The queue of jobs and the rule for rows and deaths (see the module docstring)."""

    def __init__(self, jobs: list[Job], emit: Callable[[Row], None], lost_row: LostRow) -> None:
        self.todo = collections.deque(jobs)
        self.emit, self.lost_row = emit, lost_row
        self.deaths = 0
        self._startup_failures = 0

    def unfinished(self, workers: list[Assignment]) -> bool:
        return bool(self.todo) or any(w.job is not None for w in workers)

    def to_start(self, workers: list[Assignment], size: int) -> int:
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
        return worker.job

    def row(self, worker: Assignment, row: Row) -> None:
        key = (row.pose_index, row.method)
        if key in worker.pending:
            worker.pending.remove(key)
        self.emit(row)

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
        if worker.pending:  # else it died after its job's last row: nothing lost
            (pose, name), rest = worker.pending[0], worker.pending[1:]
            message = f"the worker running this trial died ({why}); the run went on"
            self.emit(self.lost_row(worker.job, pose, name, message))
            if rest:
                self.todo.appendleft(job_of(worker.job.object_id, rest))
        worker.job, worker.pending = None, []
