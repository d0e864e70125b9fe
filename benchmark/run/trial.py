"""One trial: settled scene -> observation -> segmentation -> [completion] -> detection (top 5)
-> execution of the first feasible grasp -> one CSV row (and, optionally, artifacts for `show`).

All methods of one (object, pose, seed) start from the SAME settled state: the scene is settled
and observed once, its MjData is saved with mj_copyData and restored before each method, so a
method's result never depends on which methods ran before it (restoring copies every field of
MjData, warm-start included, which continues bit-identically).
"""

from __future__ import annotations

import contextlib
import time
import traceback
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from assets.ycb.build import BuiltObject
from benchmark.execution.executor import ExecutionConfig, ExecutionResult, GraspExecutor
from benchmark.methods.pipeline import (
    GroundTruth,
    complete_and_detect,
    completion_context,
    ground_truth_sampler,
    snapshot_cloud,
)
from benchmark.methods.registry import CompletionContext, Method
from benchmark.results.files import write_depth_png, write_json, write_ply
from benchmark.results.run_folder import artifact_dir, safe_name
from benchmark.results.trials import TrialRow, one_line
from benchmark.run.options import VIDEO_CHOICES, VideoChoice
from benchmark.run.scheduling import StageHook, no_stage
from benchmark.sim.world import Snapshot, World, WorldConfig
from completion.metrics import surface_accuracy
from grasping.grasp import Grasp

if TYPE_CHECKING:  # the video module (and its renderer) is loaded only by runs that film
    from benchmark.viz.video import TrialFilm, TrialVideo, VideoConfig


# Samples of the visual surface that completions are scored against (completion.metrics).
ACCURACY_SURFACE_POINTS = 20_000


@dataclass
class Prepared:
    """A settled, observed pose and the MjData to restore before each method."""

    pose_index: int
    seed: int
    snapshot: Snapshot
    state: mujoco.MjData
    ground_truth: GroundTruth


def _error_message(exc: BaseException) -> str:
    frame = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    where = f" (at {Path(frame.filename).name}:{frame.lineno})" if frame else ""
    return one_line(f"{type(exc).__name__}: {exc}{where}")


def _grasp_columns(grasp: Grasp | None) -> dict[str, Any]:
    if grasp is None:
        return {}
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(grasp.rotation_world).reshape(-1))
    x, y, z = (float(v) for v in grasp.position_world)
    qw, qx, qy, qz = (float(v) for v in quat)
    return {
        "grasp_x_m": x,
        "grasp_y_m": y,
        "grasp_z_m": z,
        "grasp_qw": qw,
        "grasp_qx": qx,
        "grasp_qy": qy,
        "grasp_qz": qz,
        "grasp_width_m": grasp.width_m,
        "grasp_score": grasp.score,
    }


class TrialRunner:
    """One object's World (compiled once) and executor, reused across poses and methods."""

    def __init__(
        self,
        built: BuiltObject,
        methods: Sequence[Method],
        world_config: WorldConfig | None = None,
        run_dir: Path | None = None,
        *,
        videos: VideoChoice | None = None,
        video_config: VideoConfig | None = None,
        execution: ExecutionConfig | None = None,
        on_stage: StageHook | None = None,
    ) -> None:
        """run_dir: where per-trial artifacts go (run_dir/trials/...); None = none saved.
        videos: with run_dir, film every trial ("all") or keep the failures' videos only
        ("failures") as <method>.mp4 beside the artifacts; None = no renderer is ever made.
        on_stage: told each stage of a trial as it begins (scheduling.TRIAL_STAGES)."""
        if videos is not None and videos not in VIDEO_CHOICES:
            raise ValueError(f"videos must be one of {VIDEO_CHOICES} or None, got {videos!r}")
        self.spec = built.spec
        self.world = World(built, world_config)
        self.executor = GraspExecutor(self.world.scene, execution)
        self.methods = {m.name: m for m in methods}
        self.detectors = {m.name: m.detector_factory() for m in methods}
        self.run_dir = run_dir
        self.videos = videos if run_dir is not None else None
        self.video_config = video_config
        self._film: TrialFilm | None = None
        self.on_stage: StageHook = on_stage or no_stage

    def close(self) -> None:
        if self._film is not None:
            self._film.close()
        self.world.close()

    def film(self) -> TrialFilm:
        """The video renderers of this World, made on first use."""
        if self._film is None:
            from benchmark.viz.video import TrialFilm

            scene = self.world.scene
            self._film = TrialFilm(
                scene.model, self.world.camera.camera_id, self.video_config, scene.object_body_id
            )
        return self._film

    @contextlib.contextmanager
    def filming(self, prepared: Prepared, name: str, path: Path) -> Iterator[TrialVideo]:
        """A TrialVideo of method `name` at the prepared pose into path (run_method's recorder)."""
        lookat = prepared.snapshot.pose
        target = np.array([lookat.x_m - 0.08, lookat.y_m, 0.16])  # the object and the arm over it
        title = f"{self.spec.name} pose {prepared.pose_index} {name}"
        with self.film().recording(path, target, title) as video:
            yield video

    def prepare(self, pose_index: int, seed: int) -> Prepared:
        """Reset, settle, observe and segment pose `pose_index`; keep the settled state."""
        snapshot = self.world.snapshot(pose_index, seed)
        scene = self.world.scene
        state = mujoco.MjData(scene.model)
        mujoco.mj_copyData(state, scene.model, scene.data)
        if self.run_dir is not None:
            self._save_pose(snapshot)
        truth = ground_truth_sampler(self.world, snapshot, seed)
        return Prepared(pose_index, seed, snapshot, state, truth)

    def run_pose(self, pose_index: int, seed: int, methods: Sequence[str]) -> Iterator[TrialRow]:
        """Rows of `methods` at one pose; an exception becomes that trial's `error` row."""
        self.on_stage("perception")
        try:
            prepared = self.prepare(pose_index, seed)
        except Exception as exc:  # recorded in every row of this pose
            message = _error_message(exc)
            for name in methods:
                yield self._row(pose_index, seed, name, reason="error", message=message)
            return
        for name in methods:
            try:
                yield (
                    self._run_filmed(prepared, name)
                    if self.videos
                    else self.run_method(prepared, name)
                )
            except Exception as exc:  # recorded, and the run goes on
                yield self._row(pose_index, seed, name, reason="error", message=_error_message(exc))

    def _run_filmed(self, prepared: Prepared, name: str) -> TrialRow:
        """run_method with a video into the trial's artifact folder (kept per self.videos)."""
        assert self.run_dir is not None
        out = artifact_dir(self.run_dir, self.spec.id, prepared.pose_index)
        path = out / f"{safe_name(name)}.mp4"
        with self.filming(prepared, name, path) as video:
            row = self.run_method(prepared, name, video)
        if self.videos == "failures" and row.success:
            path.unlink(missing_ok=True)
        return row

    def run_method(
        self, prepared: Prepared, name: str, video: TrialVideo | None = None
    ) -> TrialRow:
        """One trial of method `name` from the prepared (settled) state; `video` (a TrialVideo
        of self.filming) watches it without changing it."""
        scene = self.world.scene
        mujoco.mj_copyData(scene.data, scene.model, prepared.state)
        snap, method, detector = prepared.snapshot, self.methods[name], self.detectors[name]
        partial, camera = snapshot_cloud(snap)
        base = self._row(prepared.pose_index, prepared.seed, name).replace(
            n_points_partial=len(partial),
            segmentation_iou=float(snap.perception.segmentation_iou),
            t_settle_s=snap.timings_s["settle"],
            t_perception_s=snap.timings_s["perception_total"],
        )
        if snap.message or len(partial) == 0:
            return base.replace(reason="perception", message=snap.message or "empty object cloud")

        context = self._context(prepared, camera)
        found = complete_and_detect(method, detector, partial, context, self.on_stage)
        grasps, predicted = found.grasps, found.predicted_world
        accuracy = {}
        if predicted is not None:
            truth = context.ground_truth(ACCURACY_SURFACE_POINTS, "visual")
            accuracy = surface_accuracy(predicted, partial, truth).columns()
        if video is not None:
            video.detected(scene.data, grasps, snap.observation.depth_m)
        self.on_stage("execution")
        t2 = time.perf_counter()
        result = self.executor.execute(grasps, video)
        t3 = time.perf_counter()

        timings = {
            "t_completion_s": found.t_completion_s,
            "t_detection_s": found.t_detection_s,
            "t_execution_s": t3 - t2,
        }
        t_total = (
            snap.timings_s["settle"] + snap.timings_s["perception_total"] + sum(timings.values())
        )
        message = result.detail if not result.success else ""
        if not grasps and found.no_grasp_reason:
            message = f"no grasp detected: {found.no_grasp_reason}"
        row = base.replace(
            **timings,
            t_total_s=t_total,
            **_grasp_columns(result.grasp),
            success=int(result.success),
            reason=result.reason or "",
            executed_rank=result.executed_rank,
            n_grasps=len(grasps),
            n_infeasible=result.n_infeasible,
            lift_height_m=result.lift_height_m,
            n_points_completed=None if predicted is None else len(found.points_world),
            **accuracy,
            message=message,
        )
        if video is not None:
            video.finish(scene.data, row)
        if self.run_dir is not None:
            self._save_method(prepared, name, grasps, result, predicted, row)
        return row

    def _context(self, prepared: Prepared, camera: np.ndarray) -> CompletionContext:
        return completion_context(
            self.world, prepared.snapshot, prepared.seed, camera, prepared.ground_truth
        )

    def _row(
        self, pose_index: int, seed: int, method: str, reason: str = "", message: str = ""
    ) -> TrialRow:
        """The trial's identity, every measurement empty (failed unless filled in)."""
        spec = self.spec
        return TrialRow(
            object=spec.name,
            object_id=spec.id,
            pose_index=pose_index,
            seed=seed,
            method=method,
            reason=reason,
            message=message,
        )

    # --- artifacts for `bench show` ------------------------------------------------------------

    def _save_pose(self, snap: Snapshot) -> None:
        assert self.run_dir is not None
        out = artifact_dir(self.run_dir, self.spec.id, snap.pose.index)
        out.mkdir(parents=True, exist_ok=True)
        write_depth_png(out / "depth.png", snap.observation.depth_m)
        write_ply(out / "partial.ply", snap.perception.object_cloud.points_world)
        write_json(
            out / "pose.json",
            {
                "object": self.spec.name,
                "object_id": self.spec.id,
                "pose_index": snap.pose.index,
                "camera_pos_world": snap.observation.camera_pos_world,
                "T_world_cam": snap.observation.T_world_cam,
                "message": snap.message,
            },
        )

    def _save_method(
        self,
        prepared: Prepared,
        name: str,
        grasps: list[Grasp],
        result: ExecutionResult,
        predicted: np.ndarray | None,
        row: TrialRow,
    ) -> None:
        assert self.run_dir is not None
        out = artifact_dir(self.run_dir, self.spec.id, prepared.pose_index)
        stem = safe_name(name)
        if predicted is not None:
            write_ply(out / f"{stem}.predicted.ply", predicted)
        write_json(
            out / f"{stem}.json",
            {
                "row": row.to_dict(),
                "grasps": [g.to_dict() for g in grasps],
                "execution": result.to_dict(),
            },
        )
