"""`bench show` (a saved trial's figures) and `bench replay` (one trial simulated again, filmed)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from benchmark.cli.flags import Subparsers, add_data_flags, add_trial_flags, data_paths


def add_show(sub: Subparsers) -> None:
    show = sub.add_parser("show", help="figures of one pose of a run: depth, clouds, grasps")
    show.add_argument("--run", type=Path, required=True, help="run folder of `bench run`")
    add_trial_flags(show, seed=False)
    show.add_argument("--methods", default=None, help="comma-separated (default: all of the run)")
    add_data_flags(show)
    show.set_defaults(func=_cmd_show)


def _cmd_show(args: argparse.Namespace) -> int:
    from assets.ycb.catalog import load_catalog
    from benchmark.viz.show import show_trials

    object_id = load_catalog(args.ycb_root, args.objects_dir).resolve(args.object).id
    methods = args.methods.split(",") if args.methods else None
    paths = show_trials(args.run, object_id, args.pose, methods)
    for path in paths:
        print(path)
    return 0


def _video_size(text: str) -> tuple[int, int]:
    """argparse type of --size WxH (pixels)."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"give WIDTHxHEIGHT in pixels, got {text!r}") from None
    return width, height


def add_replay(sub: Subparsers) -> None:
    replay = sub.add_parser(
        "replay",
        help="simulate one trial of a run again into a video, and check it against trials.csv",
        description="Re-simulate one trial of a `bench run` folder from its seed and configuration "
        "(same versions required), write a video (fixed scene camera, wrist depth inset, the "
        "top-5 grasps at detection, phase and outcome), and check that the outcome and the "
        "executed grasp equal the trial's row of trials.csv (exit code 1 when they differ).",
    )
    replay.add_argument("--run", type=Path, required=True, help="run folder of `bench run`")
    add_trial_flags(replay, seed=False)
    replay.add_argument("--method", required=True, help="a method of the run, e.g. gpd")
    replay.add_argument("--out", type=Path, required=True, help="video file: .mp4, .gif or .webp")
    replay.add_argument(
        "--size", type=_video_size, default=(640, 480), metavar="WxH", help="default 640x480"
    )
    replay.add_argument(
        "--fps", type=float, default=30.0, help="frames per simulated second (default 30)"
    )
    add_data_flags(replay)
    replay.set_defaults(func=_cmd_replay)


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
        data_paths(args),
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
