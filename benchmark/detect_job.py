"""`bench detect`: one object, one pose -> the GPD-like detector's grasps on a chosen cloud.

Clouds (all world frame, seen from the wrist camera of the benchmark's observation pose):
  partial:  the segmented object cloud of World.snapshot (what the robot sees);
  complete: the 3DSGrasp network's merged output for that partial cloud (needs the shipped
            checkpoint benchmark.methods.COMPLETION_CHECKPOINT);
  oracle:   the cloud of the benchmark's `gpd+oracle`: the true (visual) surface in the settled
            pose merged with the observed points (benchmark.methods.OracleCompleter).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any, Literal

import numpy as np

from assets.ycb.build import BuiltObject
from benchmark.capture import World, WorldConfig
from benchmark.grasp_figure import save_grasps_figure
from benchmark.methods import COMPLETION_CHECKPOINT, COMPLETION_COMMAND, OracleCompleter
from benchmark.trial import completion_context, ground_truth_sampler
from grasping.classifier import LeNet
from grasping.detector import DetectorConfig, detect
from grasping.hand import HandGeometry

CloudKind = Literal["partial", "complete", "oracle"]
CLOUD_KINDS: tuple[str, ...] = ("partial", "complete", "oracle")


class MissingCheckpointError(FileNotFoundError):
    """The completion network's checkpoint is not there: `--cloud complete` cannot run."""


def require_completion_checkpoint() -> None:
    """Raise MissingCheckpointError (saying how to make it) unless the checkpoint exists."""
    if not COMPLETION_CHECKPOINT.is_file():
        raise MissingCheckpointError(
            f"--cloud complete needs the completion checkpoint {COMPLETION_CHECKPOINT}, which is "
            f"missing: train and export it first ({COMPLETION_COMMAND}), or use --cloud partial "
            "or --cloud oracle"
        )


def _complete(partial_world: np.ndarray, seed: int) -> np.ndarray:
    """The network's merged cloud (world frame, m) for a partial cloud (N, 3)."""
    require_completion_checkpoint()
    from completion.api import NetworkCompleter

    return (
        NetworkCompleter.from_checkpoint(COMPLETION_CHECKPOINT, seed=seed)
        .complete(partial_world)
        .merged_world
    )


def run_detect_job(
    built: BuiltObject,
    pose_index: int,
    seed: int = 0,
    cloud: CloudKind = "partial",
    scorer: Literal["cnn", "antipodal"] = "cnn",
    out_dir: Path | None = None,
    config: DetectorConfig | None = None,
    classifier: LeNet | None = None,
) -> dict[str, Any]:
    """Settle the object at pose `pose_index` of `seed`, observe it, detect grasps on `cloud`.

    config: detector parameters (default DetectorConfig(scorer=scorer, seed=seed)); classifier:
    the LeNet for scorer "cnn" (default: the shipped weights). With out_dir, writes
    grasps.json (the returned dict: grasps best first, diagnostics, timings in s) and grasps.png
    (the cloud with the top 5 hands, green = best). Raises MissingCheckpointError for
    cloud="complete" without the completion checkpoint, before any simulation.
    """
    if cloud not in CLOUD_KINDS:
        raise ValueError(f"cloud must be one of {', '.join(CLOUD_KINDS)}, got {cloud!r}")
    if cloud == "complete":
        require_completion_checkpoint()
    cfg = config or DetectorConfig(scorer=scorer, seed=seed)
    hand = HandGeometry.robotiq_2f85()
    timings: dict[str, float] = {}
    with World(built, WorldConfig()) as world:
        snap = world.snapshot(pose_index, seed)
        timings["perception"] = snap.timings_s["perception_total"]
        partial = snap.perception.object_cloud
        camera = np.asarray(partial.camera_pos_world, dtype=float)
        t0 = time.perf_counter()
        if cloud == "partial":
            points = partial.points_world
        elif cloud == "complete":
            points = _complete(partial.points_world, seed)
        else:
            truth = ground_truth_sampler(world, snap, seed)
            context = completion_context(world, snap, seed, camera, truth)
            points = OracleCompleter(context)(partial.points_world).merged_world
        timings["cloud"] = time.perf_counter() - t0
    if len(points) == 0:
        raise ValueError(f"{built.spec.name} pose {pose_index}: no object cloud ({snap.message})")
    result = detect(points, camera, cfg, classifier, hand)
    timings.update(result.timings)
    timings["detection_total"] = sum(result.timings.values())
    summary = {
        "object": built.spec.name,
        "object_id": built.spec.id,
        "pose_index": pose_index,
        "seed": seed,
        "cloud": cloud,
        "num_points": len(points),
        "camera_pos_world": camera.tolist(),
        "message": snap.message,
        "grasps": [g.to_dict() for g in result.grasps],
        "diagnostics": asdict(result.diagnostics),
        "timings": timings,
        "config": cfg.to_dict(),
        "hand": hand.to_dict(),
    }
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "grasps.json").write_text(json.dumps(summary, indent=2) + "\n")
        title = f"{built.spec.name} pose {pose_index}, {cloud} cloud, {cfg.scorer}"
        save_grasps_figure(out / "grasps.png", points, result.grasps[:5], hand, title)
    return summary
