"""`bench`: the command line. Thin: it parses arguments and calls library functions.

Exit codes: 0 ok, 1 the job ran but failed, 2 bad input (unknown object, missing data) with a
message that says what to do: every such error is an `assets.errors.UserError`, the only exception
`main` catches.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from assets.errors import UserError
from assets.ycb.cli import add_subcommands as add_asset_subcommands
from benchmark.cli.classifier import add_subcommands as add_classifier_subcommands
from benchmark.cli.completion import add_subcommands as add_completion_subcommands
from benchmark.execution.scripted_grasps import SCRIPTED_GRASP_NAMES
from benchmark.methods.names import BUILTIN_METHODS, DEFAULT_METHODS, ORACLE_PATTERN


class UsageError(UserError):
    """Bad input from the command line (flags that do not fit together); says how to fix it."""


def _pose_index(text: str) -> int:
    """argparse type of --pose: an integer >= 0."""
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {value}")
    return value


def _add_trial_flags(parser: argparse.ArgumentParser, seed: bool = True) -> None:
    """--object and --pose (and --seed): which object, where, under which seed."""
    parser.add_argument("--object", required=True, help="object name, alias or YCB id")
    parser.add_argument("--pose", type=_pose_index, required=True, help="pose index (0, 1, ...)")
    if seed:
        parser.add_argument("--seed", type=int, default=0, help="seed of poses and noise")


def _add_data_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--ycb-root",
        type=Path,
        default=None,
        help="YCB folder in the official layout (default: $YCB_ROOT or ~/.cache/sim3dsgrasp/ycb)",
    )
    parser.add_argument(
        "--cache-dir",
        type=Path,
        default=None,
        help="asset build cache (default: $SIM3DSGRASP_CACHE or ~/.cache/sim3dsgrasp/build)",
    )
    parser.add_argument(
        "--objects-dir",
        type=Path,
        default=None,
        help="folder with your objects.csv (name,mesh,mass_kg,friction): your own meshes as "
        "objects, and mass/friction overrides of YCB objects (default: $SIM3DSGRASP_OBJECTS_DIR)",
    )


def _cmd_objects(args: argparse.Namespace) -> int:
    from assets.ycb.catalog import load_catalog

    catalog = load_catalog(args.ycb_root, args.objects_dir)
    rows = [("id", "name", "aliases", "kind", "mass_kg", "mass_from", "friction", "benchmark")]
    for spec in catalog.objects:
        overridden = spec.kind != "user" and spec.user_table is not None
        rows.append(
            (
                spec.id,
                spec.name,
                ",".join(spec.aliases),
                spec.kind + ("+user" if overridden else ""),
                f"{spec.mass_kg:.4g}",
                spec.mass_source,
                f"{spec.friction[0]:g}",
                "yes" if spec.in_benchmark else "",
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    for row in rows:
        cells = (cell.ljust(width) for cell, width in zip(row, widths, strict=True))
        print("  ".join(cells).rstrip())
    table = f" and {catalog.user_table}" if catalog.user_table else ""
    print(f"\n{len(catalog.objects)} objects from {catalog.root}{table}")
    print(
        "mass_from: ycb = YCB object table (Calli et al. 2015), density = mesh volume x material "
        "density (give the real mass in an objects.csv: --objects-dir), proxy = "
        "assets/ycb/proxies.py, user = your objects.csv (kind ycb+user: it sets mass or friction)"
    )
    return 0


def _cmd_scene(args: argparse.Namespace) -> int:
    from benchmark.viz.scene_capture import capture_scene

    summary = capture_scene(
        args.object,
        args.pose,
        seed=args.seed,
        noise=args.noise,
        out_dir=args.out,
        ycb_root=args.ycb_root,
        cache_dir=args.cache_dir,
        objects_dir=args.objects_dir,
    )
    print(
        f"{summary['object']} pose {summary['pose_index']}: "
        f"{summary['num_object_points']} object points, "
        f"segmentation IoU {summary['segmentation_iou']:.3f}, "
        f"perception {1000 * summary['timings_s']['perception_total']:.0f} ms -> {args.out}"
    )
    if summary["message"]:
        print(summary["message"], file=sys.stderr)
    return 0


def _cmd_grasp(args: argparse.Namespace) -> int:
    from benchmark.execution.executor import run_grasp_job
    from benchmark.sim.world import resolve_and_build

    _, built = resolve_and_build(
        args.object, args.ycb_root, args.cache_dir, objects_dir=args.objects_dir
    )
    result = run_grasp_job(built, args.pose, args.seed, grasp=args.grasp, out_dir=args.out)
    verdict = "success" if result["success"] else f"failure ({result['reason']})"
    print(
        f"{built.spec.name} pose {args.pose}: {verdict}, lifted {result['lift_height_m']:.3f} m, "
        f"{result['timings_s']['total']:.2f} s -> {args.out}"
    )
    return 0


# `bench detect --cloud KIND` before --cloud took a file: the method that makes that cloud.
_OLD_CLOUD_KINDS = {"partial": "gpd", "complete": "gpd+completion", "oracle": "gpd+oracle"}


def _camera_position(text: str) -> tuple[float, float, float]:
    """--camera X,Y,Z (m) -> three floats, or UsageError."""
    try:
        x, y, z = (float(v) for v in text.split(","))
    except ValueError:
        x = y = z = float("nan")
    if not all(math.isfinite(v) for v in (x, y, z)):
        raise UsageError(f"--camera {text!r}: give the camera position as X,Y,Z in m")
    return x, y, z


def _check_detect_flags(args: argparse.Namespace) -> None:
    """A simulated view (--object, --pose) or a cloud file (--cloud, --camera): one, complete."""
    if args.cloud is None:
        if args.object is None or args.pose is None:
            raise UsageError(
                "bench detect needs --object and --pose (a simulated view), or --cloud FILE and "
                "--camera X,Y,Z (your own cloud)"
            )
        if args.camera is not None or args.table_z is not None:
            raise UsageError("--camera and --table-z describe a --cloud file: give --cloud too")
        return
    if args.object is not None or args.pose is not None:
        raise UsageError("give either --object/--pose or --cloud, not both")
    if str(args.cloud) in _OLD_CLOUD_KINDS:
        raise UsageError(
            f"--cloud takes a point-cloud file now; for the simulated {args.cloud} cloud use "
            f"--method {_OLD_CLOUD_KINDS[str(args.cloud)]}"
        )
    if args.camera is None:
        raise UsageError("--cloud needs --camera X,Y,Z: the camera position in the cloud's frame")


def _cmd_detect(args: argparse.Namespace) -> int:
    import numpy as np

    from benchmark.run.detect import (
        NoObjectCloudError,
        load_method,
        read_cloud,
        run_cloud_detect_job,
        run_detect_job,
    )
    from benchmark.sim.world import resolve_and_build

    _check_detect_flags(args)
    try:
        method = load_method(args.method)  # before the asset build and the simulation
        if args.cloud is None:
            _, built = resolve_and_build(
                args.object, args.ycb_root, args.cache_dir, objects_dir=args.objects_dir
            )
            where = f"{built.spec.name} pose {args.pose}"
            result = run_detect_job(
                built, args.pose, args.seed, method, scorer=args.scorer, out_dir=args.out
            )
        else:
            where = str(args.cloud)
            camera = np.array(_camera_position(args.camera))
            result = run_cloud_detect_job(
                read_cloud(args.cloud),
                camera,
                method,
                args.table_z,
                args.seed,
                args.scorer,
                args.out,
                source=args.cloud.name,
            )
    except NoObjectCloudError as exc:
        print(f"bench detect: {exc}", file=sys.stderr)
        return 1
    for warning in result["warnings"]:
        print(f"bench detect: warning: {warning}", file=sys.stderr)
    grasps = result["grasps"]
    reason = (result["diagnostics"] or {}).get("reason", "") or "no grasp"
    verdict = f"best score {grasps[0]['score']:.3f}" if grasps else reason
    print(
        f"{where}: {len(grasps)} grasps of {method.name} ({result['num_points']} points), "
        f"{verdict}, detection {result['timings']['detection_total']:.2f} s -> {args.out}"
    )
    return 0 if grasps else 1


def _run_config_arguments(args: argparse.Namespace) -> dict:
    """objects/trials/methods/seed/objects_dir: given flags, else the resumed run's, else the
    defaults (objects_dir None: $SIM3DSGRASP_OBJECTS_DIR or none)."""
    from benchmark.methods.registry import parse_method_specs
    from benchmark.run.runner import resume_arguments

    chosen = (
        resume_arguments(args.out)
        if args.resume
        else {
            "objects": "all",
            "trials": 10,
            "methods": DEFAULT_METHODS,
            "seed": 0,
            "objects_dir": None,
        }
    )
    for key in ("objects", "trials", "seed", "objects_dir"):
        if getattr(args, key) is not None:
            chosen[key] = getattr(args, key)
    if args.methods is not None or args.method:
        given = parse_method_specs(args.methods) if args.methods is not None else []
        chosen["methods"] = tuple(given + list(args.method))
    return chosen


def _cmd_run(args: argparse.Namespace) -> int:
    from benchmark.run.runner import RunConfig, RunInterrupted, run_benchmark

    try:
        config = RunConfig(
            **_run_config_arguments(args),
            workers=(1 if args.backend == "local" else 0) if args.workers is None else args.workers,
            backend=args.backend,
            ray_address=args.address,
            save_artifacts=args.save_artifacts,
            ycb_root=args.ycb_root,
            cache_dir=args.cache_dir,
            videos=args.videos,
            retry_errors=args.retry_errors,
        )
        outcome = run_benchmark(args.out, config, progress=not args.quiet, argv=sys.argv)
    except RunInterrupted as exc:
        print(f"bench run: {exc}", file=sys.stderr)
        return 130
    print(
        f"{outcome.n_run} trials run, {outcome.n_skipped} already done, {outcome.wall_s:.0f} s "
        f"-> {args.out}/summary.md"
    )
    if outcome.n_missing:
        print(
            f"bench run: {outcome.n_missing} trials missing: rerun the same command to finish",
            file=sys.stderr,
        )
        return 1
    print((args.out / "summary.md").read_text().split("\n\n## ")[0])
    return 0


def _cmd_pool(args: argparse.Namespace) -> int:
    import shlex

    from benchmark.report.pooling import write_pooled

    command = shlex.join(["bench", *sys.argv[1:]]) if sys.argv[1:2] == ["pool"] else "bench pool"
    text = write_pooled(args.runs, args.out, command)
    print(text.split("\n\n## ")[0])
    return 0


def _video_size(text: str) -> tuple[int, int]:
    """argparse type of --size WxH (pixels)."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"give WIDTHxHEIGHT in pixels, got {text!r}") from None
    return width, height


def _cmd_replay(args: argparse.Namespace) -> int:
    from benchmark.run.replay import replay_trial
    from benchmark.viz.video import VideoConfig

    width, height = args.size
    result = replay_trial(
        args.run,
        args.object,
        args.pose,
        args.method,
        args.out,
        VideoConfig(width=width, height=height, fps=args.fps),
        ycb_root=args.ycb_root,
        cache_dir=args.cache_dir,
    )
    row = result.recorded
    outcome = "success" if row["success"] == "1" else f"failure ({row['reason']})"
    where = f"{row['object']} pose {row['pose_index']} {row['method']}"
    if result.video is None:
        print(f"{where}: no video (the trial ended before detection: {row['message']})")
    else:
        size = result.video.stat().st_size / 1e6
        print(
            f"{where}: {result.n_frames} frames, {size:.2f} MB, {result.seconds:.1f} s "
            f"-> {result.video}"
        )
    if result.mismatches:
        print(
            f"bench replay: the replay differs from trials.csv ({outcome} recorded): "
            + "; ".join(result.mismatches),
            file=sys.stderr,
        )
        return 1
    print(
        f"replayed outcome equals trials.csv: {outcome}, executed rank "
        f"{row['executed_rank'] or 'none'}, grasp columns identical"
    )
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    from assets.ycb.catalog import load_catalog
    from benchmark.viz.show import show_trials

    object_id = load_catalog(args.ycb_root, args.objects_dir).resolve(args.object).id
    methods = args.methods.split(",") if args.methods else None
    paths = show_trials(args.run, object_id, args.pose, methods)
    for path in paths:
        print(path)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bench",
        description="3DSGrasp simulation harness: Kinova Gen3 + Robotiq 2F-85 + YCB in MuJoCo.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    objects = sub.add_parser("objects", help="list the object catalogue")
    _add_data_flags(objects)
    objects.set_defaults(func=_cmd_objects)

    assets = sub.add_parser("assets", help="fetch YCB meshes and build collision hulls")
    add_asset_subcommands(assets.add_subparsers(dest="assets_command", required=True))

    scene = sub.add_parser("scene", help="settle one object, take the wrist depth image, segment")
    _add_trial_flags(scene)
    scene.add_argument("--noise", choices=("d430", "none"), default="d430")
    scene.add_argument("--out", type=Path, required=True, help="output folder")
    _add_data_flags(scene)
    scene.set_defaults(func=_cmd_scene)

    grasp = sub.add_parser("grasp", help="execute one grasp with mink IK and physics, and judge it")
    _add_trial_flags(grasp)
    grasp.add_argument(
        "--grasp",
        choices=SCRIPTED_GRASP_NAMES,
        default="scripted",
        help="scripted: planned on the full collision shape (the physics sanity reference); "
        "oracle: its old name",
    )
    grasp.add_argument("--out", type=Path, required=True, help="output folder")
    _add_data_flags(grasp)
    grasp.set_defaults(func=_cmd_grasp)

    det = sub.add_parser(
        "detect",
        help="one method's grasps as `bench run` ranks them, on a simulated view or your cloud",
        description="Run a method of `bench run` up to and including grasp detection (the same "
        "completer, detector, table-plane filter and seeds) and write grasps.json and grasps.png "
        "(top 5, green = best). Either a simulated view (--object, --pose, --seed) or your own "
        "segmented object cloud (--cloud, --camera, --table-z), without the simulator.",
    )
    det.add_argument("--object", default=None, help="object name, alias or YCB id")
    det.add_argument("--pose", type=_pose_index, default=None, help="pose index (0, 1, ...)")
    det.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of poses and noise (with --cloud: of the completer's random stream)",
    )
    det.add_argument(
        "--method",
        default="gpd",
        metavar="NAME",
        help="any method of `bench run --methods` (default gpd): gpd, gpd+completion, "
        "gpd+oracle, ..., an entry point of sim3dsgrasp.methods, or NAME=module:factory",
    )
    det.add_argument(
        "--cloud",
        type=Path,
        default=None,
        metavar="FILE",
        help="your segmented object cloud instead of a simulated view: .ply (ascii or binary), "
        ".npy (N x 3) or .xyz/.txt (columns x y z), in the robot's world/base frame, in m; "
        "methods that need the simulator (oracles, carving) are refused",
    )
    det.add_argument(
        "--camera",
        default=None,
        metavar="X,Y,Z",
        help="with --cloud: the camera position in the cloud's frame, m (write a leading minus "
        "as --camera=-0.4,0,0.6)",
    )
    det.add_argument(
        "--table-z",
        type=float,
        default=None,
        metavar="Z",
        help="with --cloud: world z (m) of the table top under the object, for the detector's "
        "table-plane filter (hands reaching below Z + 5 mm are rejected); without it the filter "
        "is off and a warning says so (simulated views use the simulated table's height)",
    )
    det.add_argument(
        "--scorer",
        choices=("cnn", "antipodal"),
        default=None,
        help="replace the method's GPD scorer (default: the method's, as in `bench run`): "
        "cnn: the shipped LeNet on grasp images; antipodal: geometry only",
    )
    det.add_argument("--out", type=Path, required=True, help="output folder")
    _add_data_flags(det)
    det.set_defaults(func=_cmd_detect)

    run = sub.add_parser("run", help="the benchmark: every object x pose x method, resumable")
    run.add_argument(
        "--objects",
        default=None,
        help="all (default: the paper's ten), ycb, user (those of --objects-dir), or names/ids",
    )
    run.add_argument("--trials", type=int, default=None, help="poses per object (default 10)")
    run.add_argument(
        "--methods",
        default=None,
        help=f"comma-separated methods (default {','.join(DEFAULT_METHODS)}; built in: "
        f"{', '.join(BUILTIN_METHODS)}, {ORACLE_PATTERN}; plug-ins NAME=module:factory or "
        "entry points of sim3dsgrasp.methods)",
    )
    run.add_argument(
        "--method",
        action="append",
        default=[],
        metavar="NAME=module:factory",
        help="add a plug-in method (repeatable); factory() returns a benchmark.methods.Method "
        "or a (completer, detector) pair",
    )
    run.add_argument(
        "--workers",
        type=int,
        default=None,
        help="worker processes (default 1); a trial that kills its worker becomes an error row. "
        "0 runs in this process (for a debugger; such a trial then stops the run). With "
        "--backend ray: Ray actors (default one per CPU of the cluster)",
    )
    run.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local worker processes (default), or a Ray cluster (pip install 'sim3dsgrasp[ray]')",
    )
    run.add_argument(
        "--address",
        default=None,
        help="with --backend ray: the cluster to join (e.g. auto, or HEAD_IP:6379 of `ray start "
        "--head`); default: start a local one",
    )
    run.add_argument("--seed", type=int, default=None, help="seed of poses and noise (default 0)")
    run.add_argument("--out", type=Path, required=True, help="run folder")
    run.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out with its objects, trials, methods, seed and "
        "--objects-dir (run.json); finished trials are always skipped",
    )
    run.add_argument(
        "--save-artifacts",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="keep depth, clouds and grasps per trial for `bench show` (default on)",
    )
    run.add_argument(
        "--videos",
        choices=("all", "failures"),
        default=None,
        help="film every trial (all) or keep only the failures' videos: <method>.mp4 in each "
        "trial's artefact folder (a few seconds of CPU per filmed trial; outcomes unchanged)",
    )
    run.add_argument(
        "--retry-errors",
        action="store_true",
        help="run again exactly the trials whose rows are `error` (a killed worker, a lost node) "
        "and replace their rows; every other finished trial is kept",
    )
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_data_flags(run)
    run.set_defaults(func=_cmd_run)

    show = sub.add_parser("show", help="figures of one pose of a run: depth, clouds, grasps")
    show.add_argument("--run", type=Path, required=True, help="run folder of `bench run`")
    _add_trial_flags(show, seed=False)
    show.add_argument("--methods", default=None, help="comma-separated (default: all of the run)")
    _add_data_flags(show)
    show.set_defaults(func=_cmd_show)

    replay = sub.add_parser(
        "replay",
        help="simulate one trial of a run again into a video, and check it against trials.csv",
        description="Re-simulate one trial of a `bench run` folder from its seed and configuration "
        "(same versions required), write a video (fixed scene camera, wrist depth inset, the "
        "top-5 grasps at detection, phase and outcome), and check that the outcome and the "
        "executed grasp equal the trial's row of trials.csv (exit code 1 when they differ).",
    )
    replay.add_argument("--run", type=Path, required=True, help="run folder of `bench run`")
    _add_trial_flags(replay, seed=False)
    replay.add_argument("--method", required=True, help="a method of the run, e.g. gpd")
    replay.add_argument("--out", type=Path, required=True, help="video file: .mp4, .gif or .webp")
    replay.add_argument(
        "--size", type=_video_size, default=(640, 480), metavar="WxH", help="default 640x480"
    )
    replay.add_argument(
        "--fps", type=float, default=30.0, help="frames per simulated second (default 30)"
    )
    _add_data_flags(replay)
    replay.set_defaults(func=_cmd_replay)

    pool = sub.add_parser(
        "pool", help="one summary of finished runs of one table under different seeds"
    )
    pool.add_argument("--runs", type=Path, nargs="+", required=True, help="bench run folders")
    pool.add_argument("--out", type=Path, required=True, help="folder for summary.md/.csv/.png")
    pool.set_defaults(func=_cmd_pool)

    completion = sub.add_parser("completion", help="completion network: data, training, Table I")
    add_completion_subcommands(completion.add_subparsers(dest="completion_command", required=True))
    classifier = sub.add_parser("classifier", help="grasp classifier (LeNet): data, training, eval")
    add_classifier_subcommands(classifier.add_subparsers(dest="classifier_command", required=True))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except UserError as exc:
        print(f"bench: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
