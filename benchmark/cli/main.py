"""`bench`: the command line. Thin: it parses arguments and calls library functions.

Exit codes: 0 ok, 1 the job ran but failed, 2 bad input (unknown object, missing data) with a
message that says what to do: every such error is an `assets.errors.UserError`, the only exception
`main` catches.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

from assets.errors import UserError
from assets.ycb.cli import add_subcommands as add_asset_subcommands
from benchmark.cli.classifier import add_subcommands as add_classifier_subcommands
from benchmark.cli.completion import add_subcommands as add_completion_subcommands
from benchmark.cli.detect import add_detect
from benchmark.cli.leaderboard import add_leaderboard
from benchmark.cli.objects import add_objects
from benchmark.cli.run import add_check, add_pool, add_run
from benchmark.cli.scene import add_grasp, add_scene
from benchmark.cli.sweep import add_sweep
from benchmark.cli.watch import add_replay, add_show


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bench",
        description="3DSGrasp simulation harness: Kinova Gen3 + Robotiq 2F-85 + YCB in MuJoCo.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    add_objects(sub)
    assets = sub.add_parser("assets", help="fetch YCB meshes and build collision hulls")
    add_asset_subcommands(assets.add_subparsers(dest="assets_command", required=True))
    add_scene(sub)
    add_grasp(sub)
    add_detect(sub)
    add_run(sub)
    add_show(sub)
    add_replay(sub)
    add_pool(sub)
    add_check(sub)
    add_sweep(sub)
    add_leaderboard(sub)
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
