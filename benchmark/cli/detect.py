"""`bench detect`: one method's grasps on a simulated view or on your own cloud."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from benchmark.cli.flags import (
    Subparsers,
    UsageError,
    add_data_flags,
    data_paths,
    pose_index,
)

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


def add_detect(sub: Subparsers) -> None:
    det = sub.add_parser(
        "detect",
        help="one method's grasps as `bench run` ranks them, on a simulated view or your cloud",
        description="Run a method of `bench run` up to and including grasp detection (the same "
        "completer, detector, table-plane filter and seeds) and write grasps.json and grasps.png "
        "(top 5, green = best). Either a simulated view (--object, --pose, --seed) or your own "
        "segmented object cloud (--cloud, --camera, --table-z), without the simulator.",
    )
    det.add_argument("--object", default=None, help="object name, alias or YCB id")
    det.add_argument("--pose", type=pose_index, default=None, help="pose index (0, 1, ...)")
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
        "cnn: the detector's LeNet on grasp images; antipodal: geometry only",
    )
    det.add_argument("--out", type=Path, required=True, help="output folder")
    add_data_flags(det)
    det.set_defaults(func=_cmd_detect)


def _cmd_detect(args: argparse.Namespace) -> int:
    import numpy as np

    from benchmark.run.detect import (
        NoObjectCloudError,
        detect_on_cloud,
        detect_on_view,
        load_method,
        read_cloud,
    )
    from benchmark.sim.objects import resolve_and_build

    _check_detect_flags(args)
    try:
        method = load_method(args.method)  # before the asset build and the simulation
        if args.cloud is None:
            _, built = resolve_and_build(args.object, data_paths(args))
            where = f"{built.spec.name} pose {args.pose}"
            result = detect_on_view(
                built, args.pose, args.seed, method, scorer=args.scorer, out_dir=args.out
            )
        else:
            where = str(args.cloud)
            camera = np.array(_camera_position(args.camera))
            result = detect_on_cloud(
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
        f"{where}: {len(grasps)} grasps of {method.name} ({result['n_points_detected']} points), "
        f"{verdict}, detection {result['timings']['detection_total']:.2f} s -> {args.out}"
    )
    return 0 if grasps else 1
