"""`bench run`: every (object, pose, method) trial of a benchmark, in worker processes, resumable.

Outputs in the run folder: trials.csv (one row per trial, appended and fsync'ed as each finishes,
one write call per full line), summary.csv / summary.md / summary.png (benchmark.report.tables),
timing.md (where the time went, benchmark.report.timing),
run.json (versions, seed, command line, artefact hashes, configs, wall time) and, with
save_artifacts, trials/<object_id>/<pose>/ for `bench show`.

Resuming: a trial is identified by (object_id, pose_index, seed, method); rerunning into the same
folder skips every trial already in trials.csv, so an interrupted run (Ctrl-C, SIGTERM, a killed
worker) continues where it stopped and never duplicates a row. A folder made with another world,
detector or execution configuration, seed or weights is refused: its rows would not be comparable.

Workers: `workers` spawned processes (benchmark.run.local_workers; 0 = in this process, where a
trial that
kills the process stops the run), each building one World per object and reusing it across that
object's poses and methods, with torch limited to one thread. A worker that dies costs the trial it
was running (an `error` row naming the signal) and is replaced.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import functools
import io
import json
import math
import os
import platform
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from assets.errors import UserError
from benchmark.execution.executor import ExecutionConfig
from benchmark.methods.names import DEFAULT_METHODS
from benchmark.methods.registry import (
    artefact_hashes,
    detector_config,
    method_name,
    resolve_method,
)
from benchmark.run.local_workers import run_in_workers
from benchmark.run.scheduling import Job
from benchmark.run.trial import (
    COLUMNS,
    VIDEO_CHOICES,
    TrialKey,
    TrialRunner,
    VideoChoice,
    blank_row,
    trial_key,
)
from benchmark.sim.seeding import check_benchmark_seed
from benchmark.sim.world import WorldConfig, resolve_objects

TRIALS_CSV = "trials.csv"
BACKENDS = ("local", "ray")
RUN_JSON = "run.json"


class RunError(UserError, ValueError):
    """A run that cannot start as asked (bad arguments, an incompatible run folder)."""


class RunInterrupted(Exception):
    """Ctrl-C / SIGTERM: finished rows are safe in trials.csv; rerun to continue."""


@dataclass(frozen=True)
class RunConfig:
    """What `bench run` runs. objects: a selector ("all", "ycb", "user" or comma-separated
    names); trials: poses per object (pose indices 0..trials-1); methods: method specs
    (benchmark.methods.registry.resolve_method); objects_dir: the folder of the user's objects.csv
    (default $SIM3DSGRASP_OBJECTS_DIR, see assets.ycb.user_table). backend: "local" (worker
    processes; workers 0 = in this process) or "ray" (benchmark.run.ray_backend: workers = Ray
    actors,
    0 = one per CPU of the cluster at ray_address, a new local one when None). videos: "all" /
    "failures" films those trials into their artefact folders (needs save_artifacts; changes no
    outcome, so it is not part of the fingerprint). retry_errors: the trials whose rows are
    `error` are run again and their rows replaced (every other finished trial is kept)."""

    objects: str = "all"
    trials: int = 10
    methods: tuple[str, ...] = DEFAULT_METHODS
    seed: int = 0
    workers: int = 1
    save_artifacts: bool = True
    world: WorldConfig = field(default_factory=WorldConfig)
    ycb_root: Path | None = None
    cache_dir: Path | None = None
    objects_dir: Path | None = None
    backend: str = "local"
    ray_address: str | None = None
    videos: VideoChoice | None = None
    retry_errors: bool = False

    def __post_init__(self) -> None:
        if self.videos is not None and self.videos not in VIDEO_CHOICES:
            raise RunError(
                f"--videos must be one of {', '.join(VIDEO_CHOICES)}, got {self.videos!r}"
            )
        if self.videos is not None and not self.save_artifacts:
            raise RunError(
                "--videos go into the trials' artefact folders: drop --no-save-artifacts"
            )
        if self.backend not in BACKENDS:
            raise RunError(f"--backend must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
        if self.ray_address is not None and self.backend != "ray":
            raise RunError("--address is the Ray cluster's: give it with --backend ray")
        if self.trials < 1:
            raise RunError(f"--trials must be at least 1, got {self.trials}")
        if self.workers < 0:
            raise RunError(f"--workers must be 0 (in this process) or more, got {self.workers}")
        if not self.methods:
            raise RunError("no methods given: e.g. --methods gpd,gpd+completion")
        try:
            check_benchmark_seed(self.seed)
        except ValueError as exc:
            raise RunError(f"--seed: {exc}") from None


@dataclass
class RunOutcome:
    out_dir: Path
    n_trials: int
    n_run: int  # rows written by this invocation
    n_skipped: int  # trials already in trials.csv
    n_missing: int
    wall_s: float
    summary: pd.DataFrame | None


# --- trials.csv ------------------------------------------------------------------------------


class TrialLog:
    """Append-only trials.csv: each row is one os.write of a complete line, then fsync."""

    def __init__(self, path: Path) -> None:
        self.path = path
        header = ",".join(COLUMNS) + "\n"
        if path.exists() and path.stat().st_size > 0:
            self._drop_partial_tail()
            first = path.read_text().split("\n", 1)[0] + "\n"
            if first != header:
                raise RunError(
                    f"{path} has other columns than this version writes: use a new --out folder"
                )
        self._fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        if os.fstat(self._fd).st_size == 0:
            self._write(header)
        self.done: set[TrialKey] = {trial_key(r) for r in read_rows(path)}

    def _drop_partial_tail(self) -> None:
        data = self.path.read_bytes()
        if not data.endswith(b"\n"):
            # A line cut by a crash mid-write is not a trial; it is redone.
            with open(self.path, "r+b") as f:
                f.truncate(data.rfind(b"\n") + 1)

    def _write(self, text: str) -> None:
        os.write(self._fd, text.encode("utf-8"))
        os.fsync(self._fd)

    def append(self, row: dict[str, Any]) -> bool:
        """Write a row unless its trial is already there; True when written."""
        key = trial_key(row)
        if key in self.done:
            return False
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerow([_cell(row.get(c, "")) for c in COLUMNS])
        self._write(buffer.getvalue())
        self.done.add(key)
        return True

    def close(self) -> None:
        os.close(self._fd)


def drop_trials(path: Path, keys: set[TrialKey]) -> int:
    """Remove the rows of `keys` from trials.csv so that a run redoes those trials (--retry-errors);
    every other line is kept byte for byte. The file is replaced atomically (a crash leaves the
    old or the new one, and a dropped trial is missing, which a rerun redoes). Returns the number
    of rows removed."""
    if not keys or not path.is_file():
        return 0
    lines = path.read_bytes().decode("utf-8").splitlines(keepends=True)
    header, body = lines[:1], [line for line in lines[1:] if line.endswith("\n")]
    names = next(csv.reader(header))
    kept = [
        line
        for line in body
        if trial_key(dict(zip(names, next(csv.reader([line])), strict=True))) not in keys
    ]
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8", newline="") as f:
        f.writelines(header + kept)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return len(body) - len(kept)


def error_trials(path: Path) -> set[TrialKey]:
    """The trials whose rows in trials.csv are `error` (none when there is no file)."""
    if not path.is_file():
        return set()
    return {trial_key(r) for r in read_rows(path) if r["reason"] == "error"}


def _cell(value: Any) -> str:
    if isinstance(value, float | np.floating):
        return repr(float(value))
    return str(value)


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def read_trials(path: Path) -> pd.DataFrame:
    """trials.csv as a DataFrame (strings kept as strings, empty cells as "")."""
    frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    for column in ("pose_index", "seed", "success"):
        frame[column] = frame[column].astype(int)
    return frame


# --- run.json --------------------------------------------------------------------------------


def _jsonable(value: Any) -> Any:
    return json.loads(json.dumps(value, default=str))


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in ("mujoco", "torch", "numpy", "sim3dsgrasp", "mink", "scipy", "numba"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def version_changes(before: dict[str, str]) -> list[str]:
    """'name old -> new' for each package whose version differs from run.json's `before`."""
    now = _versions()
    return [f"{k} {before[k]} -> {now.get(k)}" for k in sorted(before) if before[k] != now.get(k)]


def _warn_other_versions(out_dir: Path, before: dict[str, str]) -> None:
    """Tell the user when a resumed folder was made with other package versions: outcomes depend
    on them (a mujoco minor release flips ~1% of the trials), so the table would mix two."""
    changed = version_changes(before)
    if changed:
        print(
            f"bench: warning: {out_dir} was made with other versions ({', '.join(changed)}); "
            "its trials and the new ones may not be comparable (constraints.txt pins the "
            "versions of the committed results)",
            file=sys.stderr,
        )


def _fingerprint(config: RunConfig) -> dict[str, Any]:
    """What must be equal for rows of two invocations to share one table."""
    from assets.paths import objects_dir
    from assets.ycb.user_table import read_user_table

    table_dir = objects_dir(config.objects_dir)
    return _jsonable(
        {
            "seed": config.seed,
            "world": asdict(config.world),
            "execution": asdict(ExecutionConfig()),
            "detector": detector_config().to_dict(),
            # The user's table and meshes decide the masses, frictions and shapes of its objects
            # (and of the YCB objects it overrides); the path is what a resume reuses.
            "objects_dir": None
            if table_dir is None
            else {"path": str(table_dir), "sha256": read_user_table(table_dir).sha256()},
        }
    )


def _check_compatible(
    previous: dict[str, Any],
    fingerprint: dict[str, Any],
    hashes: dict[str, dict[str, str]],
    fix: str = "use a new --out folder",
) -> None:
    """Refuse to resume when the configuration changed, or a method's files did (hashes: method
    name -> its artefact hashes; a method new to the folder brings its own); `fix` ends the
    message (`bench replay` has its own)."""
    for key, value in fingerprint.items():
        if previous.get("fingerprint", {}).get(key) != value:
            raise RunError(
                f"the run folder was made with another {key} configuration "
                f"({previous.get('fingerprint', {}).get(key)!r} vs now {value!r}): its trials "
                f"would not be comparable; {fix}"
            )
    for name, before in previous.get("artefacts_sha256", {}).items():
        if not isinstance(before, dict):
            raise RunError(f"the run folder was made by an older version: {fix}")
        now = hashes.get(name, {})
        for path, digest in before.items():
            if path in now and now[path] != digest:
                raise RunError(
                    f"{path} (used by {name}) changed since the run folder was made (sha256 "
                    f"{digest[:12]} -> {now[path][:12]}): {fix}"
                )
            if now and path not in now:
                raise RunError(
                    f"method {name} now loads {sorted(now)} instead of {path}: its trials would "
                    f"not be comparable; {fix}"
                )


# --- planning --------------------------------------------------------------------------------


def plan_jobs(
    object_ids: Sequence[str],
    trials: int,
    methods: Sequence[str],
    seed: int,
    done: set[TrialKey],
    workers: int,
) -> list[Job]:
    """Jobs of the trials not yet done: one per object, split into pose chunks when there are
    fewer objects than workers (so every worker has work)."""
    chunks = max(1, math.ceil(workers / max(1, len(object_ids))))
    jobs = []
    for object_id in object_ids:
        todo = []
        for pose in range(trials):
            names = tuple(m for m in methods if (object_id, pose, seed, m) not in done)
            if names:
                todo.append((pose, names))
        size = max(1, math.ceil(len(todo) / chunks))
        jobs += [Job(object_id, tuple(todo[i : i + size])) for i in range(0, len(todo), size)]
    return jobs


def _job_rows(job: Job, config: RunConfig, out_dir: Path) -> Iterator[dict[str, Any]]:
    """Run one job; a World that cannot be built turns into `error` rows of all its trials."""
    from assets.ycb.build import build_object
    from assets.ycb.catalog import load_catalog

    names = list(dict.fromkeys(n for _, ms in job.poses for n in ms))
    specs = {method_name(s): s for s in config.methods}
    try:
        spec = load_catalog(config.ycb_root, config.objects_dir).resolve(job.object_id)
        built = build_object(spec, config.cache_dir, config.world.build)
        methods = [resolve_method(specs[n]) for n in names]
        artefacts = out_dir if config.save_artifacts else None
        runner = TrialRunner(built, methods, config.world, artefacts, config.videos)
    except Exception as exc:  # recorded per trial, the run goes on
        message = f"{type(exc).__name__}: {exc}"
        for pose, name in job.trials():
            yield _error_row(job, pose, name, message, config.seed)
        return
    try:
        for pose, methods_at_pose in job.poses:
            yield from runner.run_pose(pose, config.seed, methods_at_pose)
    finally:
        runner.close()


# --- workers ---------------------------------------------------------------------------------


def _limit_threads() -> None:
    import torch

    torch.set_num_threads(1)


def _run_in_process(
    jobs: list[Job], config: RunConfig, out_dir: Path, emit: Callable[[dict], None]
) -> int:
    import torch

    threads = torch.get_num_threads()
    _limit_threads()  # the same arithmetic as in workers: results do not depend on --workers
    try:
        for job in jobs:
            for row in _job_rows(job, config, out_dir):
                emit(row)
    finally:
        torch.set_num_threads(threads)
    return 0


def _error_row(job: Job, pose: int, method: str, message: str, seed: int) -> dict[str, Any]:
    """The `error` row of one of job's trials (its World failed, or its worker died)."""
    return blank_row(job.object_id, job.object_id, pose, seed, method, "error", message)


def _run_in_workers(
    jobs: list[Job], config: RunConfig, out_dir: Path, emit: Callable[[dict], None]
) -> int:
    """Returns the number of workers that died (each cost one trial, recorded as `error`)."""
    return run_in_workers(
        jobs,
        config.workers,
        _job_rows_into(out_dir, config),
        emit,
        functools.partial(_error_row, seed=config.seed),
        setup=_limit_threads,
    )


def _job_rows_into(out_dir: Path, config: RunConfig) -> Callable[[Job], Iterator[dict]]:
    return functools.partial(_job_rows, config=config, out_dir=out_dir)


def _run_on_ray(
    ray: Any,
    jobs: list[Job],
    actors: int,
    config: RunConfig,
    out_dir: Path,
    emit: Callable[[dict], None],
) -> int:
    """Returns the number of Ray actors that died (each cost one trial, recorded as `error`)."""
    from benchmark.run.ray_backend import run_on_ray

    return run_on_ray(
        ray,
        jobs,
        actors,
        functools.partial(_job_rows_into, config=config),
        emit,
        functools.partial(_error_row, seed=config.seed),
        out_dir if config.save_artifacts else None,
        setup=_limit_threads,
    )


@contextlib.contextmanager
def _folder_lock(out_dir: Path) -> Iterator[None]:
    """An exclusive lock on out_dir/run.lock (released on exit, or when the process dies): two
    runs appending to one trials.csv could each write the same trial."""
    fd = os.open(out_dir / "run.lock", os.O_WRONLY | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as exc:
            raise RunError(
                f"another `bench run` is writing into {out_dir}: wait for it or stop it"
            ) from exc
        yield
    finally:
        os.close(fd)


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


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
    methods = [resolve_method(s) for s in config.methods]
    for method in methods:
        method.check_artefacts()
    if config.videos is not None:
        from benchmark.viz.video import check_video_path

        check_video_path(Path("trial.mp4"))  # the encoder is there before any trial runs
    specs = resolve_objects(config.objects, config.ycb_root, config.objects_dir)
    # Build missing hulls here, once, with a progress bar: workers then only load the cache.
    from assets.ycb.build import build_objects

    build_objects(specs, config.cache_dir, config.world.build, progress=progress)

    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunError(
            f"--out {out_dir}: cannot create it ({exc.strerror}): give a writable folder"
        ) from None
    with _folder_lock(out_dir):
        return _run_locked(out_dir, config, progress, argv, t_start, specs, methods)


def _run_locked(
    out_dir: Path,
    config: RunConfig,
    progress: bool,
    argv: Sequence[str] | None,
    t_start: float,
    specs: list[Any],
    methods: list[Any],
) -> RunOutcome:
    names = [m.name for m in methods]
    object_ids = [s.id for s in specs]
    labels = [(s.id, _label(s)) for s in specs]
    fingerprint = _fingerprint(config)
    hashes = {m.name: artefact_hashes(m) for m in methods}
    run_json = out_dir / RUN_JSON
    previous = json.loads(run_json.read_text()) if run_json.exists() else {}
    if previous:
        _check_compatible(previous, fingerprint, hashes)
        _warn_other_versions(out_dir, previous.get("versions", {}))
    poses = range(config.trials)
    wanted = {(o, p, config.seed, m) for o in object_ids for p in poses for m in names}
    if config.retry_errors:
        retried = drop_trials(out_dir / TRIALS_CSV, error_trials(out_dir / TRIALS_CSV) & wanted)
        if progress:
            print(f"bench run: retrying {retried} trial(s) that ended in `error`", file=sys.stderr)
    log = TrialLog(out_dir / TRIALS_CSV)
    ray, workers = None, config.workers
    if config.backend == "ray":
        from benchmark.run.ray_backend import cluster_cpus, connect

        ray = connect(config.ray_address)  # RayUnavailableError is a UserError
        workers = config.workers or cluster_cpus(ray)
    jobs = plan_jobs(object_ids, config.trials, names, config.seed, log.done, workers)
    n_todo = sum(len(ms) for job in jobs for _, ms in job.poses)
    meta = {
        "command": list(sys.argv if argv is None else argv),
        "objects": [{"id": oid, "label": label} for oid, label in labels],
        "trials_per_object": config.trials,
        "methods": [
            {"spec": spec, "name": m.name, "description": m.description}
            for spec, m in zip(config.methods, methods, strict=True)
        ],
        "workers": workers,
        "backend": config.backend,
        "seed": config.seed,
        "fingerprint": fingerprint,
        "artefacts_sha256": {**previous.get("artefacts_sha256", {}), **hashes},
        "versions": _versions(),
        "invocations": previous.get("invocations", 0) + 1,
        "status": "running",
    }
    from benchmark.results.files import write_json

    write_json(run_json, meta)

    from tqdm import tqdm

    bar = tqdm(total=n_todo, desc="bench run", unit="trial", disable=not progress)

    written = 0

    def emit(row: dict[str, Any]) -> None:
        nonlocal written
        written += log.append(row)
        bar.update(1)
        bar.set_postfix_str(f"{row['object']} {row['pose_index']} {row['method']}", refresh=False)

    old_term = signal.signal(signal.SIGTERM, _raise_interrupt)
    crashed = 0
    try:
        if not jobs:
            crashed = 0
        elif ray is not None:
            crashed = _run_on_ray(ray, jobs, workers, config, out_dir, emit)
        elif config.workers == 0:
            crashed = _run_in_process(jobs, config, out_dir, emit)
        else:
            crashed = _run_in_workers(jobs, config, out_dir, emit)
    except KeyboardInterrupt as exc:
        meta["status"] = "interrupted"
        write_json(run_json, {**meta, "wall_s": time.perf_counter() - t_start})
        raise RunInterrupted(
            f"interrupted: {len(log.done & wanted)} of {len(wanted)} trials are in "
            f"{out_dir / TRIALS_CSV}; rerun the same command to continue"
        ) from exc
    finally:
        signal.signal(signal.SIGTERM, old_term)
        bar.close()
        log.close()

    trials = read_trials(out_dir / TRIALS_CSV)
    keys = trials[["object_id", "pose_index", "seed", "method"]].itertuples(index=False)
    trials = trials[[tuple(k) in wanted for k in keys]]
    missing = len(wanted) - len(trials)
    summary = None
    wall = time.perf_counter() - t_start
    # Worker-seconds of every invocation into this folder: the denominator of timing.md's shares.
    worker_s = previous.get("worker_s", 0.0) + wall * max(1, workers)
    if len(trials):
        from benchmark.report.tables import write_report
        from benchmark.report.timing import write_timing

        # timing.md first: report.html shows it.
        write_timing(out_dir, trials, names, wall, worker_s, workers)
        summary = write_report(out_dir, trials, names, labels)
    meta.update(status="complete" if missing == 0 else "incomplete", wall_s=wall)
    meta.update(worker_s=worker_s, workers_crashed=crashed)
    write_json(run_json, meta)
    return RunOutcome(out_dir, len(wanted), written, len(wanted) - n_todo, missing, wall, summary)


def _label(spec: Any) -> str:
    """The paper's short name where it has one (first alias), else the catalogue name."""
    from assets.ycb.catalog import BENCHMARK_NAMES

    for alias in (spec.name, *spec.aliases):
        if alias in BENCHMARK_NAMES:
            return alias
    return spec.name


def resume_arguments(out_dir: Path) -> dict[str, Any]:
    """objects, trials, methods, seed and objects_dir of the run in out_dir (for `bench run
    --resume`)."""
    run_json = Path(out_dir) / RUN_JSON
    if not run_json.is_file():
        raise RunError(f"--resume: {run_json} not found; start the run without --resume")
    meta = json.loads(run_json.read_text())
    user_objects = meta["fingerprint"].get("objects_dir")
    return {
        "objects": ",".join(o["id"] for o in meta["objects"]),
        "trials": int(meta["trials_per_object"]),
        "methods": tuple(m["spec"] for m in meta["methods"]),
        "seed": int(meta["seed"]),
        "objects_dir": Path(user_objects["path"]) if user_objects else None,
    }
