"""The scripted grasp's one-trial job (`bench grasp`, the physics sanity suite): an object at a
pose, settled, grasped by the scripted planner or a given list, judged, and written out.

The scripted planner (benchmark.execution.scripted_grasps) plans on the settled object's visual
mesh; the execution and its verdict are the benchmark's own (benchmark.execution.executor).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw

from assets.kinova_gen3.robot import PAD_CONDIM
from assets.ycb.catalog import ObjectSpec
from benchmark.execution.executor import (
    SUCCESS_CRITERION,
    ExecutionConfig,
    FrameRecorder,
    GraspExecutor,
)
from benchmark.execution.names import SCRIPTED_GRASP_NAMES
from benchmark.execution.scripted_grasps import SCRIPTED_GRASP_POINTS, scripted_grasps
from benchmark.results.files import PNG_COMPRESS_LEVEL, write_json
from benchmark.sim.ground_truth import Surface, object_surface_points, surface_geoms
from benchmark.sim.scene import Scene, SceneConfig, object_pose
from benchmark.sim.seeding import Stage, trial_rng
from grasping.grasp import Grasp


def save_frame_strip(frames: Sequence[np.ndarray], labels: Sequence[str], path: Path) -> None:
    """The frames side by side with their labels, as one PNG."""
    strip = Image.fromarray(np.concatenate(list(frames), axis=1))
    draw = ImageDraw.Draw(strip)
    width = frames[0].shape[1]
    for i, label in enumerate(labels):
        draw.text((i * width + 6, 6), label, fill=(255, 255, 255))
    strip.save(path, compress_level=PNG_COMPRESS_LEVEL)


def _object_mjcf(obj: Any) -> tuple[Path, str, str]:
    """(MJCF path, name, id) of an object given as a path, a BuiltObject or an ObjectSpec."""
    if isinstance(obj, (str, Path)):
        return Path(obj), Path(obj).stem, Path(obj).stem
    if hasattr(obj, "mjcf_path"):
        return Path(obj.mjcf_path), obj.spec.name, obj.spec.id
    if isinstance(obj, ObjectSpec):
        from assets.ycb.build import build_object

        return build_object(obj, progress=True).mjcf_path, obj.name, obj.id
    raise TypeError(f"expected an MJCF path, a BuiltObject or an ObjectSpec, got {type(obj)!r}")


def plan_scripted_grasps(scene: Scene, object_id: str, pose_index: int, seed: int) -> list[Grasp]:
    """The scripted grasps of the settled object in `scene` (benchmark.execution.scripted_grasps),
    planned on its visual mesh where it has one (SCRIPTED_GRASP_POINTS says why), else on its
    collision geoms, sampled from the trial's own detection stream (benchmark.sim.seeding)."""
    rng = trial_rng(seed, object_id, pose_index, Stage.DETECTION)
    surface: Surface = "visual" if surface_geoms(scene, "visual") else "hulls"
    points, normals = object_surface_points(scene, SCRIPTED_GRASP_POINTS, rng, surface)
    return scripted_grasps(points, normals, scene.config.table_top_z)


def run_scripted_grasp(
    obj: Path | str | Any,
    pose_index: int,
    seed: int,
    grasp: str | Sequence[Grasp] = "scripted",
    out_dir: Path | None = None,
    scene_config: SceneConfig | None = None,
    config: ExecutionConfig | None = None,
    frames: bool = True,
) -> dict[str, Any]:
    """One trial: object at pose `pose_index` (seed `seed`), settled, grasped, judged.

    obj: an object MJCF path, a BuiltObject or an ObjectSpec (built through the cache).
    grasp: "scripted" (or its old name "oracle": benchmark.execution.scripted_grasps on the
    settled object's visual mesh) or a ranked list of Grasps.
    out_dir: when given, receives result.json and (with `frames`) frames.png, six RGB snapshots
    from a fixed camera (start, pre-grasp, grasp, closed, lifted, held). Needs MUJOCO_GL=egl.
    Returns the dict written to result.json.
    """
    mjcf, name, object_id = _object_mjcf(obj)
    scene = Scene(mjcf, scene_config)
    executor = GraspExecutor(scene, config)
    pose = object_pose(pose_index, seed, scene.config.workspace)
    scene.reset(pose)
    settle = scene.settle()
    if isinstance(grasp, str):
        if grasp not in SCRIPTED_GRASP_NAMES:
            raise ValueError(f"grasp must be 'scripted' or a list of Grasps, got {grasp!r}")
        grasps = plan_scripted_grasps(scene, object_id, pose_index, seed)
    else:
        grasps = list(grasp)
    recorder = None
    if frames and out_dir is not None:
        recorder = FrameRecorder(scene.model, scene.object_position + np.array([0.0, 0.0, 0.15]))
    try:
        result = executor.execute(grasps, recorder)
    finally:
        if recorder is not None:
            recorder.close()
    summary = {
        "object": name,
        "object_mjcf": str(mjcf),
        "pose": asdict(pose),
        "settle": asdict(settle),
        "n_candidates": len(grasps),
        **result.to_dict(),
        "physics": {
            "timestep_s": scene.model.opt.timestep,
            "noslip_iterations": int(scene.model.opt.noslip_iterations),
            "cone": "elliptic",
            "impratio": float(scene.model.opt.impratio),
            "pad_condim": PAD_CONDIM,
        },
        "success_criterion": SUCCESS_CRITERION,
    }
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / "result.json", summary)
        if result.frames:
            save_frame_strip(result.frames, result.frame_labels, out / "frames.png")
    return summary
