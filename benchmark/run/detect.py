"""`bench detect`: one method of `bench run`, up to and including detection -> its ranked grasps.

On a simulated view (detect_on_view): the object is settled, observed and segmented as a trial
does it, then benchmark.run.trial.complete_and_detect runs the method's completer (the same
CompletionContext and seeds) and the detector the method builds (the same DetectorConfig, the
table-plane filter included): the grasps are the ones the trial tries to execute, best first.

On a user's cloud (detect_on_cloud, read_cloud): a segmented object cloud in the robot's
world (base) frame, in metres, and the camera position in that frame; no simulator. GPD's table
filter needs the table-top height: table_z replaces the simulated table's; without it the filter
is off (a warning says so). Completers that need the simulator (the oracles' true surface,
carving's depth image) raise SimulatorOnlyError.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import asdict
from pathlib import Path
from typing import Any, Literal, NoReturn, cast

import numpy as np

from assets.errors import UserError
from assets.ycb.build import BuiltObject
from assets.ycb.user_table import not_in_meters
from benchmark.methods.pipeline import (
    MethodDetection,
    complete_and_detect,
    completion_context,
    ground_truth_sampler,
    snapshot_cloud,
)
from benchmark.methods.registry import CompletionContext, Method, MethodError, resolve_method
from benchmark.results.files import write_json
from benchmark.sim.world import World, WorldConfig
from benchmark.viz.grasp_figure import save_grasps_figure
from completion.completer import TooFewPointsError
from completion.visibility import DepthView
from grasping.detector import Detector, GPDDetector
from grasping.hand import HandGeometry

Scorer = Literal["cnn", "antipodal"]
CLOUD_SUFFIXES: tuple[str, ...] = (".ply", ".npy", ".xyz", ".txt")


class CloudFileError(UserError, ValueError):
    """A point-cloud file that cannot be read as (N, 3) points."""


class SimulatorOnlyError(UserError, RuntimeError):
    """The method needs something only the simulator has (the true surface, the depth image)."""


class NoObjectCloudError(RuntimeError):
    """The simulated view has no object cloud (the trial counts it as a perception failure)."""


def load_method(spec: str | Method) -> Method:
    """The Method of a `bench run --methods` spec (NAME or NAME=module:factory; a Method as is),
    its artifacts checked (MethodError naming the command that makes a missing one)."""
    method = spec if isinstance(spec, Method) else resolve_method(spec)
    method.check_files()
    return method


def read_cloud(path: Path) -> np.ndarray:
    """(N, 3) float64 points of a .ply (ascii or binary; a mesh's vertices), .npy ((N, 3) or
    (N, >3) array: x, y, z first) or .xyz / .txt file (whitespace columns x y z ...); rows with
    NaN or inf (no return) are dropped. CloudFileError when it cannot be read or has no point."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in CLOUD_SUFFIXES:
        known = ", ".join(CLOUD_SUFFIXES)
        raise CloudFileError(f"{path}: unknown cloud format; use one of {known}")
    if not path.is_file():
        raise CloudFileError(f"{path}: no such file")
    try:
        if suffix == ".ply":
            import trimesh

            loaded = trimesh.load(path, file_type="ply")
            points = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=np.float64)
        elif suffix == ".npy":
            points = np.asarray(np.load(path, allow_pickle=False), dtype=np.float64)
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "no data": reported below
                points = np.loadtxt(path, dtype=np.float64, ndmin=2)
    except Exception as exc:  # any parse failure means the same to the user
        raise CloudFileError(f"{path}: cannot read it as a point cloud ({exc})") from None
    if points.size == 0:
        raise CloudFileError(f"{path}: the cloud has no points")
    if points.ndim != 2 or points.shape[1] < 3:
        raise CloudFileError(f"{path}: expected N rows of x y z, got an array of {points.shape}")
    points = points[:, :3]
    points = points[np.isfinite(points).all(axis=1)]
    if len(points) == 0:
        raise CloudFileError(f"{path}: the cloud has no (finite) points")
    # A cloud in mm ran the detector for a minute on a 3 m "object" and returned grasps.
    problem = not_in_meters(float(np.ptp(points, axis=0).max()))
    if problem:
        raise CloudFileError(f"{path}: the cloud {problem}")
    return points


def detect_on_view(
    built: BuiltObject,
    pose_index: int,
    seed: int = 0,
    method: str | Method = "gpd",
    scorer: Scorer | None = None,
    out_dir: Path | None = None,
    world_config: WorldConfig | None = None,
) -> dict[str, Any]:
    """`method`'s grasps on pose `pose_index` of `seed`, exactly as `bench run` ranks them.

    scorer: replaces the scorer of the method's (GPD) detector; None keeps it (as `bench run`).
    Returns the summary (grasps best first, at most trial.TOP_K, diagnostics, timings in s); with
    out_dir, also writes it as grasps.json and grasps.png (the cloud and the hands, green =
    best). Raises MethodError for a method that cannot be resolved or lacks a file (before any
    simulation), NoObjectCloudError when the view has no object cloud.
    """
    method = load_method(method)
    detector = _configured(method, method.detector_factory(), _scorer_change(scorer))
    with World(built, world_config or WorldConfig()) as world:
        snap = world.snapshot(pose_index, seed)
        partial, camera = snapshot_cloud(snap)
        if snap.message or len(partial) == 0:
            raise NoObjectCloudError(
                f"{built.spec.name} pose {pose_index} seed {seed}: "
                f"{snap.message or 'empty object cloud'} (a perception failure in bench run)"
            )
        truth = ground_truth_sampler(world, snap, seed)
        context = completion_context(world, snap, seed, camera, truth)
        found = complete_and_detect(method, detector, partial, context)
    identity = {
        "object": built.spec.name,
        "object_id": built.spec.id,
        "pose_index": pose_index,
        "seed": seed,
    }
    timings = {"perception": snap.timings_s["perception_total"]}
    summary = _summary(identity, method, detector, found, partial, camera, timings, [])
    if out_dir is not None:
        title = f"{built.spec.name} pose {pose_index}, {method.name}"
        _write(Path(out_dir), summary, found, _hand(detector), title)
    return summary


def detect_on_cloud(
    points_world: np.ndarray,
    camera_pos_world: np.ndarray,
    method: str | Method = "gpd",
    table_z: float | None = None,
    seed: int = 0,
    scorer: Scorer | None = None,
    out_dir: Path | None = None,
    source: str = "",
) -> dict[str, Any]:
    """`method`'s grasps on a user's object cloud, without the simulator.

    points_world: (N, 3) the segmented object, world (robot base) frame, metres;
    camera_pos_world: (3,) the camera centre in that frame. table_z: world z (m) of the table top
    under the object, for the GPD detector's table filter (None: the filter is off, with a
    warning in the summary's "warnings"). seed: the completer's stream (np.random.default_rng).
    source: what the cloud is (a file name), for the summary and the figure title. Raises
    SimulatorOnlyError for a completer that needs the simulator, MethodError as detect_on_view.
    """
    points = np.asarray(points_world, dtype=np.float64)
    camera = np.asarray(camera_pos_world, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(f"points_world must be (N, 3) with N >= 1, got {points.shape}")
    if camera.shape != (3,) or not np.isfinite(camera).all():
        raise ValueError(f"camera_pos_world must be 3 finite numbers (m), got {camera_pos_world}")
    method = load_method(method)
    detector = method.detector_factory()
    changes = _scorer_change(scorer)
    gpd = isinstance(detector, GPDDetector)
    if gpd or table_z is not None:
        # The simulated table's height means nothing here (other detectors refuse table_z).
        changes["table_z"] = table_z
    notes = []
    if gpd and table_z is None:
        notes.append(
            "no table height given (--table-z): the table-plane filter is off, so hands may "
            "reach below the surface the object stands on"
        )
    detector = _configured(method, detector, changes)
    try:
        found = complete_and_detect(
            method, detector, points, _cloud_context(camera, seed, method.name)
        )
    except TooFewPointsError as exc:
        raise CloudFileError(f"{source or 'the cloud'} ({len(points)} points): {exc}") from None
    identity = {"cloud": source, "seed": seed, "table_z": table_z}
    summary = _summary(identity, method, detector, found, points, camera, {}, notes)
    if out_dir is not None:
        _write(Path(out_dir), summary, found, _hand(detector), f"{source}, {method.name}")
    return summary


class _Absent:
    """What a user's cloud does not come with (the object's true surface, the depth image):
    calling it or reading an attribute raises SimulatorOnlyError."""

    def __init__(self, message: str) -> None:
        self._message = message

    def __call__(self, *_args: object) -> NoReturn:
        raise SimulatorOnlyError(self._message)

    def __getattr__(self, name: str) -> NoReturn:
        if name.startswith("_"):
            raise AttributeError(name)  # copy and pickle probe private names: let them see none
        raise SimulatorOnlyError(self._message)


def _cloud_context(camera: np.ndarray, seed: int, method: str) -> CompletionContext:
    """A CompletionContext of a user's cloud: the camera and a seeded stream; the ground truth
    and the depth view raise SimulatorOnlyError when a completer uses them."""

    def absent(what: str) -> _Absent:
        return _Absent(
            f"method {method!r} needs {what}, which only the simulator has: run it on a simulated "
            "view (--object/--pose), or pick a method that needs the cloud alone (e.g. gpd, "
            "gpd+completion, gpd+mirror)"
        )

    truth = absent("the object's true surface")
    view = cast(DepthView, absent("the depth image"))
    return CompletionContext(camera, np.random.default_rng(seed), truth, view)


def _scorer_change(scorer: Scorer | None) -> dict[str, Any]:
    return {} if scorer is None else {"scorer": scorer}


def _configured(method: Method, detector: Detector, changes: dict[str, Any]) -> Detector:
    """The method's detector with DetectorConfig fields replaced (GPDDetector only)."""
    if not changes:
        return detector
    if not isinstance(detector, GPDDetector):
        raise MethodError(
            f"method {method.name!r} detects with a {type(detector).__name__}, not a GPDDetector: "
            f"{', '.join(changes)} cannot be set; leave them out"
        )
    return dataclasses.replace(detector, cfg=dataclasses.replace(detector.cfg, **changes))


def _hand(detector: Detector) -> HandGeometry:
    """The hand to draw: the GPD detector's, else the benchmark's 2F-85."""
    return detector.hand if isinstance(detector, GPDDetector) else HandGeometry.robotiq_2f85()


def _summary(
    identity: dict[str, Any],
    method: Method,
    detector: Detector,
    found: MethodDetection,
    partial: np.ndarray,
    camera: np.ndarray,
    timings: dict[str, float],
    notes: list[str],
) -> dict[str, Any]:
    return {
        **identity,
        "method": method.name,
        # The names of trials.csv: the partial cloud, and the cloud the detector saw (the merged
        # completion, or the partial cloud itself without a completer).
        "n_points_partial": len(partial),
        "n_points_detected": len(found.points_world),
        "camera_pos_world": camera.tolist(),
        "grasps": [g.to_dict() for g in found.grasps],
        "diagnostics": None if found.diagnostics is None else asdict(found.diagnostics),
        "timings": {
            **timings,
            "completion": found.t_completion_s,
            **found.detector_timings_s,
            "detection_total": found.t_detection_s,
        },
        "config": detector.cfg.to_dict() if isinstance(detector, GPDDetector) else None,
        "hand": _hand(detector).to_dict(),
        "warnings": notes,
    }


def _write(
    out: Path, summary: dict[str, Any], found: MethodDetection, hand: HandGeometry, title: str
) -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "grasps.json", summary)
    save_grasps_figure(out / "grasps.png", found.points_world, found.grasps, hand, title)
