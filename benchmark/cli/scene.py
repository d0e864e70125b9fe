"""`bench scene` and `bench grasp`: one object at one pose, seen or grasped."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from benchmark.cli.flags import Subparsers, add_data_flags, add_trial_flags, data_paths
from benchmark.execution.names import SCRIPTED_GRASP_NAMES


def add_scene(sub: Subparsers) -> None:
    scene = sub.add_parser("scene", help="settle one object, take the wrist depth image, segment")
    add_trial_flags(scene)
    scene.add_argument("--noise", choices=("d430", "none"), default="d430")
    scene.add_argument("--out", type=Path, required=True, help="output folder")
    add_data_flags(scene)
    scene.set_defaults(func=_cmd_scene)


def _cmd_scene(args: argparse.Namespace) -> int:
    from benchmark.viz.scene_capture import capture_scene

    summary = capture_scene(
        args.object,
        args.pose,
        seed=args.seed,
        noise=args.noise,
        out_dir=args.out,
        paths=data_paths(args),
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


def add_grasp(sub: Subparsers) -> None:
    grasp = sub.add_parser("grasp", help="execute one grasp with mink IK and physics, and judge it")
    add_trial_flags(grasp)
    grasp.add_argument(
        "--grasp",
        choices=SCRIPTED_GRASP_NAMES,
        default="scripted",
        help="scripted: planned on the full object shape (the physics sanity reference); "
        "oracle: its old name",
    )
    grasp.add_argument("--out", type=Path, required=True, help="output folder")
    add_data_flags(grasp)
    grasp.set_defaults(func=_cmd_grasp)


def _cmd_grasp(args: argparse.Namespace) -> int:
    from benchmark.execution.scripted_trial import run_scripted_grasp
    from benchmark.sim.objects import resolve_and_build

    _, built = resolve_and_build(args.object, data_paths(args))
    result = run_scripted_grasp(built, args.pose, args.seed, grasp=args.grasp, out_dir=args.out)
    verdict = "success" if result["success"] else f"failure ({result['reason']})"
    print(
        f"{built.spec.name} pose {args.pose}: {verdict}, lifted {result['lift_height_m']:.3f} m, "
        f"{result['timings_s']['total']:.2f} s -> {args.out}"
    )
    return 0
