"""The Ray backend of `bench run` (`--backend ray [--address ADDR]`): the same jobs, on Ray actors.

The driver (the `bench run` process) stays the only writer of trials.csv and of the artifacts: an
actor runs one job at a time into a temporary folder of its own node and returns, with each
trial's row, the artifact files that trial wrote, so a cluster needs no shared filesystem. One call
per row: `begin(job)` returns the job's first row, `next_row()` each further one, None at the end.
A dead actor (a segfaulting trial, a killed process, a lost node) surfaces as a Ray error on the
call that was running, and benchmark.run.scheduling decides what it costs, exactly as for the local
processes (benchmark.run.local_workers); an actor whose trial runs past the time limit is asked for
killed, with the stage it last posted to the run's StageBoard actor. Every node needs
the package, the same YCB / Menagerie folders (YCB_ROOT, MENAGERIE_ROOT) and MUJOCO_GL in the
environment of its `ray start`, and the build cache at the same path: the driver builds every
object once and the actors get the built objects.
"""

from __future__ import annotations

import itertools
import os
import re
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from assets.errors import UserError
from benchmark.run.scheduling import (
    Assignment,
    Job,
    JobRows,
    LostRow,
    Row,
    Scheduler,
    poll_interval_s,
)

INSTALL_HINT = "the Ray backend needs Ray: pip install 'sim3dsgrasp[ray]'"
# A row and the artifact files (path relative to the run folder -> bytes) its trial wrote.
RowWithFiles = tuple[Row, dict[str, bytes]]
# How long the driver waits for the StageBoard's answer about a timed-out actor (s).
BOARD_TIMEOUT_S = 5.0


class RayUnavailableError(UserError, RuntimeError):
    """Ray is not installed, or the cluster at --address cannot be reached."""


class StageBoard:
    """One small Ray actor per run: each TrialActor posts the stage of its trial here, so the
    driver can say where a trial hung after the actor stopped answering."""

    def __init__(self) -> None:
        self._stages: dict[int, str] = {}

    def enter(self, actor_key: int, stage: str) -> None:
        self._stages[actor_key] = stage

    def stage(self, actor_key: int) -> str:
        return self._stages.get(actor_key, "")


class TrialActor:
    """One Ray actor: a worker that runs jobs into its own temporary artifact folder, posting
    each trial stage to `board` (a StageBoard handle) under `key`."""

    def __init__(
        self,
        make_job_rows: Callable[[Path], JobRows],
        setup: Callable[[], None],
        board: Any,
        key: int,
    ):
        setup()
        self._board, self._key = board, key
        self._dir = Path(tempfile.mkdtemp(prefix="sim3dsgrasp-ray-"))
        self._job_rows = make_job_rows(self._dir)
        self._rows: Iterator[Row] = iter(())

    def ready(self) -> int:
        return os.getpid()

    def begin(self, job: Job) -> RowWithFiles | None:
        self._rows = iter(self._job_rows(job, self._enter))
        return self.next_row()

    def _enter(self, stage: str) -> None:
        self._board.enter.remote(self._key, stage)  # in order, after the actor's earlier posts

    def next_row(self) -> RowWithFiles | None:
        row = next(self._rows, None)
        return None if row is None else (row, self._take_files())

    def _take_files(self) -> dict[str, bytes]:
        """The files written since the last call, removed from the actor's folder."""
        files = {}
        for path in sorted(p for p in self._dir.rglob("*") if p.is_file()):
            files[str(path.relative_to(self._dir))] = path.read_bytes()
            path.unlink()
        return files

    def __del__(self) -> None:
        shutil.rmtree(getattr(self, "_dir", ""), ignore_errors=True)


@dataclass
class _Actor(Assignment):
    handle: Any = None
    call: Any = None  # the ObjectRef of the call in flight
    key: int = 0  # its StageBoard key


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise RayUnavailableError(INSTALL_HINT) from None
    return ray


def connect(address: str | None) -> Any:
    """The ray module, initialised: the cluster at `address` ("auto": the one `ray start` made on
    this machine), or a new local one with this machine's CPUs when None."""
    ray = _import_ray()
    if ray.is_initialized():
        return ray
    # A new local cluster's workers see this process's sys.path, as spawned local workers do
    # (plug-ins from the current folder); on a cluster of its own, plug-ins must be installed.
    env = None if address else {"env_vars": {"PYTHONPATH": os.pathsep.join(sys.path)}}
    try:
        ray.init(address=address, include_dashboard=False, log_to_driver=False, runtime_env=env)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise RayUnavailableError(
            f"--address {address}: cannot connect to a Ray cluster ({exc}); start one with "
            "`ray start --head` or leave --address out for a local one"
        ) from None
    return ray


def cluster_cpus(ray: Any) -> int:
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def _describe(exc: Exception) -> str:
    """One line for a Ray error: its class, the first line of its message and, when the message
    is a traceback, its last line (the exception that killed the actor)."""
    lines = [ln.strip() for ln in re.sub(r"\x1b\[[0-9;]*m", "", str(exc)).splitlines()]
    lines = [ln for ln in lines if ln]
    text = " ... ".join(dict.fromkeys(lines[:1] + lines[-1:]))
    return f"Ray {type(exc).__name__}{': ' + text if text else ''}"


def run_on_ray(
    ray: Any,
    jobs: list[Job],
    actors: int,
    make_job_rows: Callable[[Path], JobRows],
    emit: Callable[[Row], None],
    lost_row: LostRow,
    out_dir: Path | None,
    setup: Callable[[], None],
    trial_timeout_s: float = 0.0,
) -> int:
    """Run `jobs` on `actors` Ray actors; `emit` gets every row in this process and the artifact
    files are written under out_dir (None: dropped). An actor whose trial runs longer than
    trial_timeout_s (0: no limit) is killed and its trial recorded as `error`. Returns the number
    of actors that died or were killed."""
    remote = ray.remote(num_cpus=1, max_restarts=0)(TrialActor)
    board = ray.remote(num_cpus=0)(StageBoard).remote()
    keys = itertools.count()
    book = Scheduler(jobs, emit, lost_row)
    size = min(actors, len(jobs))
    pool: list[_Actor] = []

    def start() -> None:
        key = next(keys)
        handle = remote.remote(make_job_rows, setup, board, key)
        pool.append(_Actor(handle=handle, call=handle.ready.remote(), key=key))

    def stop(actor: _Actor) -> None:
        pool.remove(actor)
        ray.kill(actor.handle)

    def write(files: dict[str, bytes]) -> None:
        for name, data in files.items():
            if out_dir is not None:
                path = out_dir / name
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(data)

    def stage_of(actor: _Actor) -> str:
        try:
            return str(ray.get(board.stage.remote(actor.key), timeout=BOARD_TIMEOUT_S))
        except ray.exceptions.RayError:  # GetTimeoutError too
            return ""  # the message then gives no stage

    poll_s = poll_interval_s(trial_timeout_s)
    try:
        while book.unfinished(pool):
            for actor in book.overdue(pool, trial_timeout_s):
                actor.stage = stage_of(actor)
                stop(actor)
                book.timed_out(actor, trial_timeout_s)
            for _ in range(book.to_start(pool, size)):
                start()
            done, _ = ray.wait([a.call for a in pool], num_returns=1, timeout=poll_s)
            for ref in done:
                actor = next(a for a in pool if a.call == ref)
                try:
                    value = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    stop(actor)
                    book.lost(actor, _describe(exc))
                    continue
                if actor.ready and value is not None:
                    row, files = value
                    write(files)
                    book.row(actor, row)
                    actor.call = actor.handle.next_row.remote()
                    continue
                job = book.ready(actor) if not actor.ready else book.give(actor)
                if job is None:
                    stop(actor)
                else:
                    actor.call = actor.handle.begin.remote(job)
    finally:
        for actor in list(pool):
            stop(actor)
        ray.kill(board)
    return book.deaths
