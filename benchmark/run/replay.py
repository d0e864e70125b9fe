"""`bench replay`: one trial of a finished run simulated again, filmed, and checked against its row.

The trial is rerun by the run's own code path (benchmark.run.trial.TrialRunner: prepare the pose,
then
run_method with a TrialVideo watching), from the seed, methods and configuration in run.json, in
one torch thread as `bench run`'s workers do. Outcomes depend on package versions (a mujoco minor
release flips ~1% of the trials), so a run made with other versions is refused rather than
replayed into a different story.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from assets.errors import UserError
from benchmark.run.runner import (
    RUN_JSON,
    TRIALS_CSV,
    RunConfig,
    _cell,
    _check_compatible,
    _fingerprint,
    _limit_threads,
    read_rows,
    resume_arguments,
    version_changes,
)
from benchmark.run.trial import TrialRunner
from benchmark.viz.video import VideoConfig, check_video_path

# The columns a replay must reproduce: the outcome and the executed grasp (not the timings).
COMPARED_COLUMNS = (
    "success",
    "reason",
    "executed_rank",
    "n_grasps",
    "n_infeasible",
    "grasp_x_m",
    "grasp_y_m",
    "grasp_z_m",
    "grasp_qw",
    "grasp_qx",
    "grasp_qy",
    "grasp_qz",
    "grasp_width_m",
    "grasp_score",
    "lift_height_m",
)


class ReplayError(UserError, ValueError):
    """A trial that cannot be replayed as asked (no such run, trial or method; other versions)."""


@dataclass(frozen=True)
class Replay:
    """recorded: the trial's row in trials.csv; row: the replayed one; mismatches: 'column:
    recorded -> replayed' for each COMPARED_COLUMNS cell that differs; video: the file written
    (None when the trial never reached detection); n_frames; seconds: wall time of the replay."""

    recorded: dict[str, str]
    row: dict[str, Any]
    mismatches: list[str]
    video: Path | None
    n_frames: int
    seconds: float


def _recorded_row(run_dir: Path, key: tuple[str, int, int, str]) -> dict[str, str]:
    for row in read_rows(run_dir / TRIALS_CSV):
        if (row["object_id"], int(row["pose_index"]), int(row["seed"]), row["method"]) == key:
            return row
    raise ReplayError(
        f"{run_dir / TRIALS_CSV} has no trial of {key[0]} pose {key[1]} seed {key[2]} method "
        f"{key[3]}: pick one of its rows"
    )


def replay_trial(
    run_dir: Path,
    object_name: str,
    pose_index: int,
    method: str,
    out: Path,
    video_config: VideoConfig | None = None,
    ycb_root: Path | None = None,
    cache_dir: Path | None = None,
) -> Replay:
    """Re-simulate (object, pose, method) of the run in run_dir into the video `out` (.mp4, .gif,
    .webp) and compare the outcome with the trial's row. ReplayError for bad input."""
    from assets.ycb.build import build_object
    from assets.ycb.catalog import load_catalog
    from benchmark.methods.registry import artefact_hashes, resolve_method

    t0 = time.perf_counter()
    run_dir, out = Path(run_dir), check_video_path(out)
    if not (run_dir / RUN_JSON).is_file() or not (run_dir / TRIALS_CSV).is_file():
        raise ReplayError(f"{run_dir}: not a `bench run` folder (no {RUN_JSON} / {TRIALS_CSV})")
    meta = json.loads((run_dir / RUN_JSON).read_text())
    changed = version_changes(meta.get("versions", {}))
    if changed:
        raise ReplayError(
            f"{run_dir} was made with other versions ({', '.join(changed)}): install those "
            "(constraints.txt pins the committed results') to replay its trials"
        )
    specs = {m["name"]: m["spec"] for m in meta["methods"]}
    if method not in specs:
        raise ReplayError(f"the run has no method {method!r}; it has {', '.join(specs)}")
    arguments = resume_arguments(run_dir)
    config = RunConfig(**arguments, ycb_root=ycb_root, cache_dir=cache_dir)
    resolved = resolve_method(specs[method])
    # The fingerprint includes what the machine decides too (the detector's bfloat16 path).
    fix = "it cannot be replayed here: that needs the same configuration and CPU features"
    _check_compatible(meta, _fingerprint(config), {method: artefact_hashes(resolved)}, fix)
    spec = load_catalog(ycb_root, config.objects_dir).resolve(object_name)
    recorded = _recorded_row(run_dir, (spec.id, pose_index, config.seed, method))

    _limit_threads()  # the arithmetic of `bench run`'s workers, so the same bits
    built = build_object(spec, cache_dir, config.world.build)
    runner = TrialRunner(built, [resolved], config.world, video_config=video_config)
    try:
        prepared = runner.prepare(pose_index, config.seed)
        with runner.filming(prepared, method, out) as video:
            row = runner.run_method(prepared, method, video)
        n_frames = video.n_frames
    finally:
        runner.close()
    mismatches = [
        f"{c}: {recorded[c]!r} -> {_cell(row.get(c, ''))!r}"
        for c in COMPARED_COLUMNS
        if recorded[c] != _cell(row.get(c, ""))
    ]
    video_path = out if out.is_file() else None
    return Replay(recorded, row, mismatches, video_path, n_frames, time.perf_counter() - t0)
