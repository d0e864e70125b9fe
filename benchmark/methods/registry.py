"""Methods of `bench run`: named pipelines = an optional completer + a grasp detector.

Built-in methods share ONE detector (GPDDetector with DetectorConfig's defaults; scorer "cnn"
when the shipped classifier weights grasping.classifier.DEFAULT_WEIGHTS exist, else
"antipodal"), so they differ only in the cloud the detector sees:

- `gpd`: the partial (segmented) cloud;
- `gpd+completion`: the 3DSGrasp network's merged cloud (completion/checkpoints/small_bench/
  model.pt: the small network fine-tuned on views taken as the benchmark takes them);
- `gpd+oracle`: a perfect completion, the object's true surface in its settled pose (6144 points
  on the visual mesh, the shape the network is trained to predict, as its PM) merged with the
  observed points (2048, its PP): the upper bound of completion;
- `gpd+oracle@Xmm` (any X, e.g. `gpd+oracle@3mm`): the oracle's points with Gaussian noise of
  sigma X mm per axis, the yardstick of how much completion error GPD tolerates;
- `gpd+oracle-hulls`: the oracle on the union of the collision hulls instead (what the physics
  touches: within 2.9 mm (p99, both ways) of the visual mesh on the ten benchmark objects,
  assets/ycb/BUILD_REPORT.md; faces buried inside other hulls);
- `gpd+mirror`: the geometric baseline (completion.mirror.MirrorCompleter);
- `+aware` (`gpd+completion+aware`, `gpd+oracle+aware`, also after `@Xmm`): the same cloud, but
  the detector is told which points the camera saw (grasping.detector.detect's `seen`): the
  added points' normals face outward instead of towards the camera, and the grasp images'
  occlusion comes from the observed points only (not in the paper, which ran GPD unchanged);
- `gpd+completion+carve`: the network's completion with the predicted points that the depth image
  shows to be empty space, or that lie below the table, removed (completion.visibility; not in
  the paper).

Plug-ins. A method spec is `NAME` (built-in or entry point) or `NAME=module:factory`; `factory()`
returns a `Method` or a `(completer, detector)` pair (completer None = no completion). Packages can
also register factories in the entry-point group "sim3dsgrasp.methods":

    [project.entry-points."sim3dsgrasp.methods"]
    my-method = "my_pkg.bench:make_method"

A completer factory gets the trial's `CompletionContext` (camera position, seeded generator, the
depth image, and the ground-truth surface for oracles) and returns a
`completion.completer.Completer`.
Your own completion checkpoint (e.g. the paper config trained on a GPU) is one line:

    def make_method():  # my_pkg/bench.py; run with --methods gpd,paper=my_pkg.bench:make_method
        return network_method("paper", "runs/paper_d/export/model.pt")
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib
import importlib.metadata
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.methods.hand_search import DEFAULT_HAND_SEARCH, HAND_SEARCHES
from benchmark.methods.names import (
    BUILTIN_METHODS,
    ORACLE_NAME,
    MethodError,
    check_plugin_name,
    spec_source,
)
from benchmark.sim.ground_truth import Surface
from benchmark.sim.scene import SceneConfig
from completion.completer import CHECKPOINTS_DIR, Completer, CompletionResult, sample_input
from completion.leaderboard import load_plan
from completion.visibility import CarvedCompleter, CarveSettings, DepthView
from grasping.detector import Detector, DetectorConfig, GPDDetector
from grasping.hand import ArmBody

# The folder holding the project's packages (the checkout, or site-packages for a wheel): paths
# in run.json are relative to it.
PACKAGES_ROOT = Path(__file__).resolve().parents[2]
COMPLETION_CHECKPOINT = CHECKPOINTS_DIR / "small_bench" / "model.pt"
COMPLETION_COMMAND = (
    "bench completion train ... --export completion/checkpoints/small_bench "
    "(the full command is in completion/checkpoints/small_bench/README.md)"
)
ENTRY_POINT_GROUP = "sim3dsgrasp.methods"
# The paper's sizes: PP = 2048 observed points, PM = 6144 predicted ones.
ORACLE_OBSERVED = 2048
ORACLE_PREDICTED = 6144


@dataclass(frozen=True)
class CompletionContext:
    """What a completer may know about a trial besides the partial cloud.

    camera_pos_world: (3,) camera centre in the world frame (m).
    rng: the trial's completion stream (benchmark.sim.seeding.Stage.COMPLETION).
    ground_truth: (n, surface) -> (n, 3) points on the object's true surface ("visual" mesh or
        collision "hulls", benchmark.sim.ground_truth) in its settled pose (world, m); for oracles
        only: a real robot has no such thing.
    view: the depth image the partial cloud came from, with its camera (for visibility checks).
    """

    camera_pos_world: np.ndarray
    rng: np.random.Generator
    ground_truth: Callable[[int, Surface], np.ndarray]
    view: DepthView


CompleterFactory = Callable[[CompletionContext], Completer]
DetectorFactory = Callable[[], Detector]


@dataclass(frozen=True)
class Method:
    """A named pipeline: completer_factory (None: detect on the partial cloud) + detector.

    detector_factory() is called once per worker process; completer_factory(context) once per
    trial. files: the files the method needs -> the command that makes them (checked up front).
    """

    name: str
    detector_factory: Callable[[], Detector]
    completer_factory: CompleterFactory | None = None
    description: str = ""
    files: dict[str, str] = field(default_factory=dict)

    def check_files(self) -> None:
        """Raise MethodError naming each missing file and the command that makes it, or a torch
        file (.pt) that does not load (truncated, or not a checkpoint), before any trial runs."""
        missing = [
            f"{path} (make it with: {cmd})"
            for path, cmd in self.files.items()
            if not Path(path).is_file()
        ]
        if missing:
            raise MethodError(f"method {self.name!r} needs missing files: " + "; ".join(missing))
        for path, cmd in self.files.items():
            if Path(path).suffix == ".pt":
                _check_loads(self.name, Path(path), cmd)


def _check_loads(method: str, path: Path, command: str) -> None:
    import torch

    try:
        torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # any failure to unpickle means the same to the user
        raise MethodError(
            f"method {method!r}: {path} does not load ({type(exc).__name__}: {exc}); it is "
            f"truncated or not a checkpoint: make it again with: {command}"
        ) from None


# --- the shared detector ---------------------------------------------------------------------


def classifier_weights() -> Path | None:
    """The shipped LeNet weights (grasping.classifier.DEFAULT_WEIGHTS) if they exist, else None."""
    from grasping.classifier import DEFAULT_WEIGHTS

    return DEFAULT_WEIGHTS if DEFAULT_WEIGHTS.is_file() else None


# GPD set up for this arm on this table, with GPD's own means (docs/benchmark-design.md, "Grasp
# detection"): approaches within 55 deg of forward-and-down from the robot base (the far side and
# from below are out of the Gen3's reach), the 2F-85 body and the wrist above the table, and five
# grasps 2 cm or 30 deg apart.
# Chosen on eight objects outside the benchmark at seed 7 among 0 / 55 / 70 / 85 deg, with and
# without the body rule and the separation (scripts/experiments/detector_tuning.py,
# results/detector_tuning/tuning.md), then frozen before the benchmark tables were run.
ARM_APPROACH_DIRECTION = (1.0, 0.0, -1.0)
ARM_APPROACH_THRESH_RAD = math.radians(55.0)
MIN_SEPARATION_M = 0.02
MIN_SEPARATION_RAD = math.radians(30.0)


def detector_config(
    hand_search: str = DEFAULT_HAND_SEARCH, samples: int | None = None
) -> DetectorConfig:
    """The detector of every built-in method: GPD's defaults with scorer "cnn" (when the shipped
    weights exist), the table plane of the world (its top is z = table_top_z, as a calibrated
    robot knows it), the arm rules above, and the hand search of HAND_SEARCHES[hand_search];
    samples: GPD's num_samples instead of the search's own (None: the search's)."""
    if hand_search not in HAND_SEARCHES:
        raise MethodError(
            f"unknown hand search {hand_search!r}: choose one of {', '.join(HAND_SEARCHES)}"
        )
    if samples is not None and samples < 1:
        raise MethodError(f"--samples must be at least 1, got {samples}")
    config = _detector_config(hand_search)
    return config if samples is None else dataclasses.replace(config, num_samples=samples)


def _detector_config(hand_search: str) -> DetectorConfig:
    return DetectorConfig(
        scorer="cnn" if classifier_weights() is not None else "antipodal",
        table_z=SceneConfig().table_top_z,
        approach_direction=ARM_APPROACH_DIRECTION,
        approach_thresh_rad=ARM_APPROACH_THRESH_RAD,
        arm_body=ArmBody.kinova_gen3_2f85(),
        min_separation_m=MIN_SEPARATION_M,
        min_separation_rad=MIN_SEPARATION_RAD,
        **HAND_SEARCHES[hand_search],
    )


def hand_search_of(detector: DetectorConfig) -> tuple[str, int | None] | None:
    """(hand search, samples) whose detector_config() `detector` is, samples None where it is
    the search's own count (a search named for its count first); None: none of them."""
    exact = next((n for n in HAND_SEARCHES if detector_config(n) == detector), None)
    if exact is not None:
        return exact, None
    samples = detector.num_samples
    named = (n for n in HAND_SEARCHES if detector_config(n, samples) == detector)
    return next(((n, samples) for n in named), None)


@functools.cache
def gpd_detector(config: DetectorConfig, use_seen: bool = False) -> GPDDetector:
    """GPD with `config` and, for the "cnn" scorer, its LeNet (config.classifier_weights, else the
    shipped one when its weights exist), one per process and config; use_seen=True: told which
    points of a completed cloud the camera saw."""
    if use_seen:
        return dataclasses.replace(gpd_detector(config), use_seen=True)
    from grasping.detector import configured_classifier

    weights = config.classifier_weights
    classifier = None
    if config.scorer == "cnn" and (weights is not None or classifier_weights() is not None):
        classifier = configured_classifier(weights)
    return GPDDetector(config, classifier)


def default_detector() -> GPDDetector:
    """The detector of every built-in method at its default config (detector_config())."""
    return gpd_detector(detector_config())


def aware_detector() -> GPDDetector:
    """The default detector, told which points of a completed cloud the camera saw."""
    return gpd_detector(detector_config(), True)


def _detectors(config: DetectorConfig | None) -> tuple[DetectorFactory, DetectorFactory]:
    """The (plain, seen-aware) detector factories of the built-in methods under `config`."""
    config = config or detector_config()
    return functools.partial(gpd_detector, config), functools.partial(gpd_detector, config, True)


# --- built-in completers ---------------------------------------------------------------------


@functools.cache
def _network_model(checkpoint: Path) -> Any:
    from completion.completer import NetworkCompleter

    return NetworkCompleter.from_checkpoint(checkpoint).model


def network_completer_factory(
    checkpoint: Path = COMPLETION_CHECKPOINT, carve: bool = False
) -> CompleterFactory:
    """Completer factory of a completion checkpoint (completion.training format; the model is loaded
    once per process, the trial's seed drives resampling); carve=True adds free-space carving
    against the trial's depth image and the table plane (completion.visibility)."""

    def factory(context: CompletionContext) -> Completer:
        from completion.completer import NetworkCompleter

        model = _network_model(Path(checkpoint))
        completer = NetworkCompleter(model, seed=int(context.rng.integers(2**31)))
        if not carve:
            return completer
        settings = CarveSettings(plane_z=SceneConfig().table_top_z)
        return CarvedCompleter(completer, context.view, settings)

    return factory


def network_method(name: str, checkpoint: str | Path, carve: bool = False) -> Method:
    """A method running the built-in detector on the completion of your own checkpoint, e.g. the
    paper config trained on a GPU: return it from a plug-in factory (see the module docstring)."""
    return Method(
        name,
        default_detector,
        network_completer_factory(Path(checkpoint), carve),
        f"GPD on the completion of {checkpoint}" + (", carved" if carve else ""),
        {str(checkpoint): "bench completion train ... --export DIR"},
    )


def mirror_completer(context: CompletionContext) -> Completer:
    from completion.mirror import MirrorCompleter

    return MirrorCompleter(context.camera_pos_world)


@dataclass(frozen=True)
class OracleCompleter:
    """Perfect completion: true surface points (PM) merged with the observed ones (PP);
    noise_m > 0 adds Gaussian noise of that sigma per axis to the true points (the trial's
    completion stream draws it)."""

    context: CompletionContext
    surface: Surface = "visual"
    noise_m: float = 0.0

    def __call__(self, points_world: np.ndarray) -> CompletionResult:
        observed = sample_input(points_world, ORACLE_OBSERVED, 16, self.context.rng)
        truth = self.context.ground_truth(ORACLE_PREDICTED, self.surface)
        predicted = np.asarray(truth, dtype=np.float64)
        if self.noise_m > 0.0:
            predicted = predicted + self.context.rng.normal(0.0, self.noise_m, predicted.shape)
        return CompletionResult(np.concatenate([predicted, observed]), predicted, observed)


def oracle_method(name: str, detector: DetectorConfig | None = None) -> Method | None:
    """The oracle method called `name` (gpd+oracle, gpd+oracle-hulls, gpd+oracle@3mm, ...) with
    the built-in detector under `detector` (None: detector_config()), or None when `name` is not
    an oracle's."""
    match = ORACLE_NAME.match(name)
    if match is None:
        return None
    surface: Surface = "hulls" if match["hulls"] else "visual"
    noise_mm = float(match["mm"] or 0.0)
    what = "collision hulls" if surface == "hulls" else "visual mesh"
    noise = f", Gaussian noise sigma {noise_mm:g} mm per axis" if noise_mm else ""
    aware = ", detector told which points were seen" if match["aware"] else ""
    plain, aware_of_seen = _detectors(detector)
    return Method(
        name,
        aware_of_seen if match["aware"] else plain,
        functools.partial(OracleCompleter, surface=surface, noise_m=noise_mm / 1000.0),
        f"GPD on the true surface ({what}{noise}) + observed points{aware}",
    )


def _builtin(detector: DetectorConfig | None = None) -> dict[str, Method]:
    """The registry, with the shared detector under `detector` (None: detector_config()); its
    keys are benchmark.methods.names.BUILTIN_METHODS, in that order (checked)."""
    default_detector, aware_detector = _detectors(detector)

    def oracle(name: str) -> Method:
        method = oracle_method(name, detector)
        assert method is not None  # an oracle's name
        return method

    registry = {
        "gpd": Method("gpd", default_detector, None, "GPD on the partial cloud"),
        "gpd+completion": Method(
            "gpd+completion",
            default_detector,
            network_completer_factory(),
            "GPD on the 3DSGrasp network's merged cloud",
            {str(COMPLETION_CHECKPOINT): COMPLETION_COMMAND},
        ),
        "gpd+completion+aware": Method(
            "gpd+completion+aware",
            aware_detector,
            network_completer_factory(),
            "GPD on the network's merged cloud, told which points the camera saw",
            {str(COMPLETION_CHECKPOINT): COMPLETION_COMMAND},
        ),
        "gpd+oracle": oracle("gpd+oracle"),
        "gpd+oracle-hulls": oracle("gpd+oracle-hulls"),
        "gpd+oracle+aware": oracle("gpd+oracle+aware"),
        "gpd+mirror": Method(
            "gpd+mirror", default_detector, mirror_completer, "GPD on the mirror completion"
        ),
        "gpd+completion+carve": Method(
            "gpd+completion+carve",
            default_detector,
            network_completer_factory(carve=True),
            "GPD on the network's completion, carved by the depth image's free space",
            {str(COMPLETION_CHECKPOINT): COMPLETION_COMMAND},
        ),
    }
    for network in load_plan().networks:
        registry[network.method] = Method(
            network.method,
            default_detector,
            network_completer_factory(network.checkpoint()),
            f"GPD on the merged cloud of the leaderboard's {network.name} ({network.arch}"
            + (f" {network.variant}" if network.variant else "")
            + f", {network.norm_mode} normalisation)",
            {str(network.checkpoint()): "bench leaderboard commands (its train line)"},
        )
    if tuple(registry) != BUILTIN_METHODS:
        raise RuntimeError("benchmark.methods.names.BUILTIN_METHODS must list the registry's keys")
    return registry


# --- resolving specs -------------------------------------------------------------------------

_NAME = re.compile(r"^[A-Za-z0-9_.+@-]+$")


def _load_factory(target: str, name: str) -> Callable[[], Any]:
    module_name, sep, attr = target.partition(":")
    if not sep or not module_name or not attr:
        raise MethodError(f"method {name!r}: expected module:factory, got {target!r}")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise MethodError(f"method {name!r}: cannot import {module_name!r}: {exc}") from exc
    try:
        return getattr(module, attr)
    except AttributeError as exc:
        raise MethodError(f"method {name!r}: {module_name} has no {attr!r}") from exc


def _from_factory(name: str, factory: Callable[[], Any]) -> Method:
    if not callable(factory):
        raise MethodError(
            f"method {name!r}: {factory!r} is not callable: point NAME=module:factory at a "
            "function that returns a Method or a (completer, detector) pair"
        )
    try:
        made = factory()
    except Exception as exc:
        raise MethodError(
            f"method {name!r}: its factory raised {type(exc).__name__}: {exc}"
        ) from exc
    if isinstance(made, Method):
        return dataclasses.replace(made, name=name)
    if isinstance(made, tuple) and len(made) == 2:
        completer, detector = made
        completer_factory = None if completer is None else (lambda _ctx: completer)
        return Method(name, lambda: detector, completer_factory, f"plug-in {factory!r}")
    raise MethodError(
        f"method {name!r}: the factory returned {type(made).__name__}; return a "
        "benchmark.methods.registry.Method or a (completer, detector) pair"
    )


def _entry_points() -> dict[str, importlib.metadata.EntryPoint]:
    return {ep.name: ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


def resolve_method(spec: str, detector: DetectorConfig | None = None) -> Method:
    """A Method from `NAME` (built-in or entry point) or `NAME=module:factory`; the built-in
    methods share the detector of `detector` (None: detector_config())."""
    name, sep, target = spec.strip().partition("=")
    name = name.strip()
    if not _NAME.match(name):
        raise MethodError(f"method name {name!r}: use letters, digits and _ . + - @ only")
    if sep:
        check_plugin_name(name, target.strip())
        return _from_factory(name, _load_factory(target.strip(), name))
    builtin = _builtin(detector)
    method = builtin.get(name) or oracle_method(name, detector)
    if method is not None:
        return _with_classifier_file(method, detector)
    entry_points = _entry_points()
    if name in entry_points:
        return _from_factory(name, entry_points[name].load())
    known = sorted(builtin) + sorted(entry_points)
    raise MethodError(
        f"unknown method {name!r}; known: {', '.join(known)}, gpd+oracle@<sigma>mm, or "
        "NAME=module:factory"
    )


def method_name(spec: str) -> str:
    return spec.partition("=")[0].strip()


def method_identity(spec: str) -> dict[str, str]:
    """What the method of a (resolved) spec is, as run.json records it and a resume compares: its
    source (benchmark.methods.names.spec_source) and, for a plug-in, the sha256 of its module's
    file (its code; the files it loads are in file_hashes)."""
    source = spec_source(spec)
    if source == "built-in":
        return {"source": source}
    module_name = source.partition(":")[0]
    if source.startswith("entry point"):
        module_name = _entry_points()[method_name(spec)].module
    module = importlib.import_module(module_name)
    path = getattr(module, "__file__", None)
    return {"source": source, **({"code_sha256": sha256(Path(path))} if path else {})}


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _with_classifier_file(method: Method, detector: DetectorConfig | None) -> Method:
    """A built-in method whose detector loads its own LeNet file lists it with its files (checked
    up front, hashed into run.json)."""
    from grasping.classifier import weights_path

    weights = detector.classifier_weights if detector is not None else None
    if weights is None:
        return method
    command = "bench classifier train ... --out FILE (docs/training.md)"
    files = {**method.files, str(weights_path(weights)): command}
    return dataclasses.replace(method, files=files)


def file_hashes(method: Method) -> dict[str, str]:
    """sha256 of the files `method` loads (its artifacts and the shipped classifier weights of
    the shared detector): path (relative to the repo when inside it) -> hash."""
    paths = [classifier_weights(), *map(Path, method.files)]
    present = [p for p in paths if p is not None and p.is_file()]
    return {
        str(p.relative_to(PACKAGES_ROOT) if p.is_relative_to(PACKAGES_ROOT) else p): sha256(p)
        for p in present
    }
