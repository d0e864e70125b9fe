"""Command-line wiring of `bench completion generate|train|eval` and scripts/completion_generate.py.

generate renders views in the simulator (benchmark/completion_data.py), so it lives here; train
and eval come from completion/cli.py unchanged. Thin: flags, input checks, one library call.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from completion.cli import (
    CompletionInputError,
    add_eval_arguments,
    add_train_arguments,
    int_at_least,
    run_eval,
    run_train,
)

_count = int_at_least(0)  # argparse type of a view count


def add_generate_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of the generate step (see benchmark/completion_data.py)."""
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default ~/.cache/sim3dsgrasp/completion_data/v<version>)",
    )
    parser.add_argument("--views-per-object", type=_count, required=True, help="train views")
    parser.add_argument("--holdout-views", type=_count, required=True, help="per training object")
    parser.add_argument("--holdout-model-views", type=_count, required=True, help="per holdout")
    parser.add_argument(
        "--seed",
        type=int,
        required=True,
        help="pose seed of train (+1 holdout views, +2 models), >= 1000",
    )
    parser.add_argument(
        "--viewpoints",
        choices=["benchmark", "free"],
        default="benchmark",
        help="benchmark: the trial's own wrist view, one per settled pose (default); free: "
        "cameras on a spherical cap around the object, arm hidden",
    )
    parser.add_argument(
        "--objects",
        default=None,
        help="all (the benchmark ten), ycb, user, or names/ids (default: every YCB object and "
        "proxy)",
    )
    parser.add_argument(
        "--splits", default="train,holdout_views,holdout_models", help="comma-separated splits"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--ycb-root", type=Path, default=None, help="YCB folder ($YCB_ROOT)")
    parser.add_argument("--cache-dir", type=Path, default=None, help="asset build cache")
    parser.add_argument(
        "--objects-dir",
        type=Path,
        default=None,
        help="folder with your objects.csv ($SIM3DSGRASP_OBJECTS_DIR); --objects may name them",
    )


def run_generate(args: argparse.Namespace) -> int:
    """Generate the splits (progress bar over the views unless --quiet); prints the manifest."""
    from assets.ycb.catalog import UnknownObjectError, YcbNotFoundError
    from assets.ycb.user_table import UserTableError
    from benchmark.completion_data import SPLITS, CompletionDataConfig, generate
    from benchmark.seeding import check_data_seed

    splits = args.splits.split(",")
    unknown = sorted(set(splits) - set(SPLITS))
    if unknown:
        raise CompletionInputError(f"unknown splits {unknown} in --splits: choose from {SPLITS}")
    try:
        check_data_seed(args.seed)
    except ValueError as exc:
        raise CompletionInputError(f"--seed: {exc}") from None
    try:
        path = generate(
            args.out,
            args.views_per_object,
            args.holdout_views,
            args.seed,
            objects=args.objects.split(",") if args.objects else None,
            holdout_model_views=args.holdout_model_views,
            progress=not args.quiet,
            ycb_root=args.ycb_root,
            build_cache=args.cache_dir,
            splits=splits,
            config=CompletionDataConfig(viewpoints=args.viewpoints),
            objects_dir=args.objects_dir,
        )
    except (UnknownObjectError, YcbNotFoundError, UserTableError) as exc:
        raise CompletionInputError(str(exc)) from exc
    print(path)
    return 0


def _bench(run: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """`run` with bad input reported through the bench CLI's UsageError (exit code 2)."""

    def wrapped(args: argparse.Namespace) -> int:
        # Imported here: benchmark.cli imports this module to build its parser.
        from benchmark.cli import UsageError

        try:
            return run(args)
        except CompletionInputError as exc:
            raise UsageError(str(exc)) from exc

    return wrapped


def add_subcommands(subparsers: argparse._SubParsersAction) -> None:
    """Add generate, train and eval to an argparse subparsers object (`bench completion`)."""
    gen = subparsers.add_parser("generate", help="render the training/holdout views (simulator)")
    add_generate_arguments(gen)
    gen.set_defaults(func=_bench(run_generate))
    train = subparsers.add_parser("train", help="train the network on train split folders (CPU)")
    add_train_arguments(train)
    train.set_defaults(func=_bench(run_train))
    evaluate = subparsers.add_parser("eval", help="Table I metrics: rows per method, then table")
    add_eval_arguments(evaluate)
    evaluate.set_defaults(func=_bench(run_eval))
