"""`bench run`: every (object, pose, method) trial of a benchmark, in worker processes, resumable.

Outputs in the run folder: trials.csv (one row per trial, appended and fsync'ed as each finishes,
one write call per full line), summary.csv / summary.md / summary.png (benchmark.report.tables),
timing.md (where the time went, benchmark.report.timing),
run.json (benchmark.results.run_json: versions, seed, command line, method file hashes,
configs, wall time) and, with
save_artifacts, trials/<object_id>/<pose>/ for `bench show`.

Resuming: a trial is identified by (object_id, pose_index, seed, method); rerunning into the same
folder skips every trial already in trials.csv, so an interrupted run (Ctrl-C, SIGTERM, a killed
worker) continues where it stopped and never duplicates a row. A folder made with another world,
detector or execution configuration, seed or weights is refused: its rows would not be comparable.

Objects are resolved and built (or loaded from the cache) once, up front, and the jobs get the
built objects. Workers: `workers` spawned processes (benchmark.run.local_workers; 0 = in this
process, where a trial that kills the process stops the run), each making one World per object
and reusing it across that object's poses and methods, with torch limited to one thread. A worker
that dies costs the trial it was running (an `error` row naming the signal) and is replaced.
"""

from __future__ import annotations

import contextlib
import functools
import math
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from assets.ycb.build import BuiltObject
from assets.ycb.catalog import ObjectSpec
from benchmark.methods.registry import (
    Method,
    file_hashes,
    method_identity,
    method_name,
    resolve_method,
)
from benchmark.results.files import FolderBusy, folder_lock, write_json
from benchmark.results.run_folder import RUN_JSON, RUN_LOCK, TRIALS_CSV, RunError, io_error
from benchmark.results.run_json import (
    check_compatible,
    check_identities,
    command_as_typed,
    merged_plan,
    planned_trials,
    read_run_json,
    versions,
    warn_other_versions,
)
from benchmark.results.trials import (
    TrialKey,
    TrialLog,
    TrialRow,
    open_trial_log,
    read_trials,
)
from benchmark.run.config import RunConfig
from benchmark.run.local_workers import run_in_workers
from benchmark.run.options import warn_many_workers
from benchmark.run.record import conditions, fingerprint, recorded_identities
from benchmark.run.scheduling import Job, JobRows, StageHook, no_stage
from benchmark.run.signals import sigterm_interrupts
from benchmark.run.trial import TrialRunner
from benchmark.sim.objects import resolve_objects


class RunInterrupted(Exception):
    """Ctrl-C / SIGTERM: finished rows are safe in trials.csv; rerun to continue."""


@dataclass
class RunOutcome:
    out_dir: Path
    n_trials: int
    n_run: int  # rows written by this invocation
    n_skipped: int  # trials already in trials.csv
    n_missing: int
    wall_s: float
    summary: pd.DataFrame | None
    n_plan_missing: int = 0  # trials of the folder's plan (run.json) not in trials.csv


# --- planning --------------------------------------------------------------------------------


def plan_jobs(
    object_ids: Sequence[str],
    trials: int,
    methods: Sequence[str],
    seed: int,
    done: set[TrialKey],
    workers: int,
) -> list[Job]:
    """Jobs of the trials not yet done, in object order: one per object (a job makes its
    object's World once), split into pose chunks so that every worker has work and the workers
    run out of it together. With more than one worker, each of the last `workers` objects is
    dealt out in 2 x workers chunks: the last jobs in the queue are short, so no worker finishes
    the last object alone while the others wait (each extra chunk costs one World, ~0.3 s).
    A trial's row does not depend on its job (tests/test_runner.py)."""
    chunks = max(1, math.ceil(workers / max(1, len(object_ids))))
    jobs = []
    for k, object_id in enumerate(object_ids):
        todo = []
        for pose in range(trials):
            names = tuple(m for m in methods if (object_id, pose, seed, m) not in done)
            if names:
                todo.append((pose, names))
        pieces = 2 * workers if workers > 1 and k >= len(object_ids) - workers else chunks
        size = max(1, math.ceil(len(todo) / pieces))
        jobs += [Job(object_id, tuple(todo[i : i + size])) for i in range(0, len(todo), size)]
    return jobs


def _job_rows(
    job: Job,
    on_stage: StageHook,
    *,
    config: RunConfig,
    built: dict[str, BuiltObject],
    out_dir: Path,
) -> Iterator[TrialRow]:
    """Run one job on its object (built up front by run_benchmark), telling on_stage each trial
    stage as it begins; a World that cannot be made turns into `error` rows of all its trials."""
    names = list(dict.fromkeys(n for _, ms in job.poses for n in ms))
    specs = {method_name(s): s for s in config.methods}
    on_stage("setup")
    try:
        methods = [resolve_method(specs[n], config.detector) for n in names]
        artifacts = out_dir if config.save_artifacts else None
        runner = TrialRunner(
            built[job.object_id],
            methods,
            config.world,
            artifacts,
            videos=config.videos,
            execution=config.execution,
            on_stage=on_stage,
        )
    except Exception as exc:  # recorded per trial, the run goes on
        message = f"{type(exc).__name__}: {exc}"
        for pose, name in job.trials():
            yield error_row(job, pose, name, message, config.seed)
        return
    try:
        for pose, methods_at_pose in job.poses:
            yield from runner.run_pose(pose, config.seed, methods_at_pose)
    finally:
        runner.close()


def error_row(job: Job, pose: int, method: str, message: str, seed: int) -> TrialRow:
    """The `error` row of one of job's trials (its World failed, or its worker died)."""
    return TrialRow(
        object=job.object_id,
        object_id=job.object_id,
        pose_index=pose,
        seed=seed,
        method=method,
        reason="error",
        message=message,
    )


# --- backends --------------------------------------------------------------------------------


def limit_threads() -> None:
    """One torch thread, as in every worker: results do not depend on --workers."""
    import torch

    torch.set_num_threads(1)


Emit = Callable[[TrialRow], None]


def _run_in_process(jobs: list[Job], job_rows: JobRows, emit: Emit) -> int:
    import torch

    threads = torch.get_num_threads()
    limit_threads()
    try:
        for job in jobs:
            for row in job_rows(job, no_stage):
                emit(row)
    finally:
        torch.set_num_threads(threads)
    return 0


def _dispatch(
    jobs: list[Job],
    config: RunConfig,
    built: dict[str, BuiltObject],
    out_dir: Path,
    ray: Any,
    workers: int,
    emit: Emit,
) -> int:
    """Run the jobs on the configured backend; returns the number of workers that died (each cost
    one trial, recorded as `error`)."""
    job_rows = _job_rows_into(out_dir, config, built)
    lost_row = functools.partial(error_row, seed=config.seed)
    if not jobs:
        return 0
    if ray is not None:
        from benchmark.run.ray_backend import run_on_ray

        artifacts = out_dir if config.save_artifacts else None
        rows_into = functools.partial(_job_rows_into, config=config, built=built)
        return run_on_ray(
            ray,
            jobs,
            workers,
            rows_into,
            emit,
            lost_row,
            artifacts,
            setup=limit_threads,
            trial_timeout_s=config.trial_timeout_s,
        )
    if config.workers == 0:
        return _run_in_process(jobs, job_rows, emit)
    return run_in_workers(
        jobs,
        config.workers,
        job_rows,
        emit,
        lost_row,
        setup=limit_threads,
        trial_timeout_s=config.trial_timeout_s,
    )


def _job_rows_into(out_dir: Path, config: RunConfig, built: dict[str, BuiltObject]) -> JobRows:
    """The job runner that writes its trials' artifacts into out_dir (this run's folder; a Ray
    actor passes its own temporary one)."""
    return functools.partial(_job_rows, config=config, built=built, out_dir=out_dir)


@contextlib.contextmanager
def _folder_lock(out_dir: Path) -> Iterator[None]:
    """An exclusive lock on out_dir/RUN_LOCK: two runs appending to one trials.csv could each
    write the same trial."""
    try:
        with folder_lock(out_dir, RUN_LOCK):
            yield
    except FolderBusy as exc:
        raise RunError(
            f"another `bench run` is writing into {out_dir}: wait for it or stop it"
        ) from exc


# --- the run ---------------------------------------------------------------------------------


def run_benchmark(
    out_dir: Path,
    config: RunConfig,
    progress: bool = True,
    argv: Sequence[str] | None = None,
) -> RunOutcome:
    """Run (or continue) the benchmark of `config` into out_dir; see the module docstring.

    Raises RunError / MethodError for bad input, RunInterrupted on Ctrl-C or SIGTERM (rows done so
    far stay in trials.csv).
    """
    t_start = time.perf_counter()
    out_dir = Path(out_dir)
    warn_many_workers(config.workers, config.backend)
    specs = resolve_objects(config.objects, config.paths)  # before the methods load their files
    methods = [resolve_method(s, config.detector) for s in config.methods]
    for method in methods:
        method.check_files()
    if config.videos is not None:
        from benchmark.viz.video import check_video_path

        check_video_path(Path("trial.mp4"))  # the encoder is there before any trial runs
    # Every object is built (or loaded from the cache) here, once, with a progress bar; the jobs
    # get the built objects.
    from assets.ycb.build import build_objects

    built = build_objects(specs, config.paths.cache_dir, config.world.build, progress=progress)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunError(
            f"--out {out_dir}: cannot create it ({exc.strerror}): give a writable folder"
        ) from None
    try:
        with _folder_lock(out_dir):
            run = _Run(out_dir, config, specs, methods, argv)
            return run.execute({b.spec.id: b for b in built}, progress, t_start)
    except OSError as exc:  # no space, a read-only folder: finished rows stay in trials.csv
        raise io_error(exc, out_dir) from None


class _Run:
    """One invocation into a locked run folder: check it, plan, record run.json, run, report."""

    def __init__(
        self,
        out_dir: Path,
        config: RunConfig,
        specs: list[ObjectSpec],
        methods: list[Method],
        argv: Sequence[str] | None,
    ) -> None:
        self.out_dir, self.config, self.specs = out_dir, config, specs
        self.names = [m.name for m in methods]
        self.previous = read_run_json(out_dir)
        self.fingerprint = fingerprint(config)
        hashes = {m.name: file_hashes(m) for m in methods}
        identities = {
            m.name: method_identity(m_spec)
            for m_spec, m in zip(config.methods, methods, strict=True)
        }
        if self.previous:
            check_compatible(self.previous, self.fingerprint, hashes)
            check_identities(recorded_identities(self.previous), identities)
            warn_other_versions(out_dir, self.previous.get("versions", {}))
        asked = {
            "objects": [{"id": s.id, "label": _label(s)} for s in specs],
            "trials_per_object": config.trials,
            "methods": [
                {"spec": spec, "name": m.name, "description": m.description}
                for spec, m in zip(config.methods, methods, strict=True)
            ],
        }
        self.wanted = planned_trials(asked, config.seed)
        self.meta: dict[str, Any] = {
            "command": command_as_typed(sys.argv if argv is None else argv),
            **asked,  # this invocation's; the plan is every invocation's
            "plan": merged_plan(self.previous, asked),
            "backend": config.backend,
            "trial_timeout_s": config.trial_timeout_s,
            "seed": config.seed,
            **conditions(config),
            "fingerprint": self.fingerprint,
            # The sha256 of each method's files (the key keeps its first spelling: committed run
            # folders and their resumes read it).
            "artefacts_sha256": {**self.previous.get("artefacts_sha256", {}), **hashes},
            "method_identity": {**recorded_identities(self.previous), **identities}
            if self.previous
            else identities,
            "versions": versions(),
            "invocations": self.previous.get("invocations", 0) + 1,
            "status": "running",
        }

    @property
    def trials_csv(self) -> Path:
        return self.out_dir / TRIALS_CSV

    def execute(self, built: dict[str, BuiltObject], progress: bool, t_start: float) -> RunOutcome:
        config = self.config
        log = open_trial_log(self.trials_csv, self.wanted, config.retry_errors)
        ray, workers = None, config.workers
        if config.backend == "ray":
            from benchmark.run.ray_backend import cluster_cpus, connect

            ray = connect(config.ray_address)  # RayUnavailableError is a UserError
            workers = config.workers or cluster_cpus(ray)
        object_ids = [s.id for s in self.specs]
        jobs = plan_jobs(object_ids, config.trials, self.names, config.seed, log.done, workers)
        n_todo = sum(len(ms) for job in jobs for _, ms in job.poses)
        self.meta["workers"] = workers
        write_json(self.out_dir / RUN_JSON, self.meta)
        try:
            counts = self._trials(jobs, built, ray, workers, log, n_todo, progress, t_start)
            return self._report(t_start, workers, *counts, n_todo)
        except OSError:  # a full disk: run.json says the run stopped, if it still can
            with contextlib.suppress(OSError):
                self._stopped("incomplete", t_start)
            raise

    def _trials(
        self,
        jobs: list[Job],
        built: dict[str, BuiltObject],
        ray: Any,
        workers: int,
        log: TrialLog,
        n_todo: int,
        progress: bool,
        t_start: float,
    ) -> tuple[int, int]:
        """Run the jobs, appending each row to trials.csv as it comes; (rows written, workers
        that died)."""
        from tqdm import tqdm

        bar = tqdm(total=n_todo, desc="bench run", unit="trial", disable=not progress)
        written = 0

        def emit(row: TrialRow) -> None:
            nonlocal written
            written += log.append(row)
            bar.update(1)
            bar.set_postfix_str(f"{row.object} {row.pose_index} {row.method}", refresh=False)

        try:
            with sigterm_interrupts():
                crashed = _dispatch(jobs, self.config, built, self.out_dir, ray, workers, emit)
        except KeyboardInterrupt as exc:
            self._stopped("interrupted", t_start)
            raise RunInterrupted(
                f"interrupted: {len(log.done & self.wanted)} of {len(self.wanted)} trials are in "
                f"{self.trials_csv}; rerun the same command to continue"
            ) from exc
        finally:
            bar.close()
            log.close()
        return written, crashed

    def _stopped(self, status: str, t_start: float) -> None:
        self.meta["status"] = status
        write_json(self.out_dir / RUN_JSON, {**self.meta, "wall_s": time.perf_counter() - t_start})

    def _report(
        self, t_start: float, workers: int, written: int, crashed: int, n_todo: int
    ) -> RunOutcome:
        """Reports of every trial the folder holds (this invocation's objects and methods first,
        then the others, so rerunning part of a table never hides the rest), and run.json's last
        word."""
        trials = read_trials(self.trials_csv)
        keys = {tuple(k) for k in trials[["object_id", "pose_index", "seed", "method"]].values}
        missing = len(self.wanted - keys)
        plan = self.meta["plan"]
        plan_missing = len(planned_trials(plan, self.config.seed) - keys)
        names = list(dict.fromkeys([*self.names, *trials["method"]]))
        labels = {o["id"]: o["label"] for o in plan["objects"]}
        labels.update({s.id: _label(s) for s in self.specs})
        others = [o for o in dict.fromkeys(trials["object_id"]) if o not in labels]
        if others:
            from assets.errors import UserError
            from assets.ycb.catalog import load_catalog

            try:
                catalog = load_catalog(self.config.paths.ycb_root, self.config.paths.objects_dir)
                labels.update({o: _label(catalog.resolve(o)) for o in others})
            except UserError:  # the meshes moved since: the id is the label
                labels.update({o: o for o in others})
        summary = None
        wall = time.perf_counter() - t_start
        # Worker-seconds of every invocation into this folder: the denominator of timing.md's
        # shares.
        worker_s = self.previous.get("worker_s", 0.0) + wall * max(1, workers)
        if len(trials):
            from benchmark.report.tables import write_report
            from benchmark.report.timing import write_timing

            # timing.md first: report.html shows it.
            write_timing(self.out_dir, trials, names, wall, worker_s, workers)
            summary = write_report(self.out_dir, trials, names, list(labels.items()))
        # The folder is complete when every trial of its plan is there (bench check's rule).
        self.meta.update(status="complete" if plan_missing == 0 else "incomplete", wall_s=wall)
        self.meta.update(worker_s=worker_s, workers_crashed=crashed)
        write_json(self.out_dir / RUN_JSON, self.meta)
        n_wanted = len(self.wanted)
        return RunOutcome(
            self.out_dir, n_wanted, written, n_wanted - n_todo, missing, wall, summary, plan_missing
        )


def _label(spec: ObjectSpec) -> str:
    """The paper's short name where it has one (first alias), else the catalogue name."""
    from assets.ycb.catalog import BENCHMARK_NAMES

    for alias in (spec.name, *spec.aliases):
        if alias in BENCHMARK_NAMES:
            return alias
    return spec.name
