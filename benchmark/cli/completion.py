"""Command-line wiring of `bench completion generate|train|eval`.

generate renders views in the simulator (benchmark/data/completion.py); train and eval need none
(completion/training_job.py, completion/eval_job.py). Thin: argparse flags, input checks with
messages that say what to do, then one library call. Heavy imports (torch) happen when a step runs,
not when the parser is built. Bad input raises `CompletionInputError` (a UserError: exit code 2).
"""

from __future__ import annotations

import argparse
import contextlib
import shlex
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from assets.errors import UserError
from assets.paths import DataPaths
from benchmark.results.files import FolderBusy, folder_lock
from benchmark.results.run_folder import TRAIN_LOCK
from benchmark.results.run_json import command_as_typed


class CompletionInputError(UserError, ValueError):
    """Bad input for a completion step (missing data, unknown method); the message says how to
    fix it."""


def int_at_least(minimum: int) -> Callable[[str], int]:
    """argparse type: an integer >= `minimum`."""

    def parse(text: str) -> int:
        value = int(text)
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be {minimum} or more, got {value}")
        return value

    return parse


positive_int = int_at_least(1)


def command_line(argv: Sequence[str] | None = None) -> str:
    """This process's command line as it can be rerun (`python scripts/x.py ...` or `bench ...`),
    for the headers of the files a step writes."""
    return shlex.join(command_as_typed(sys.argv if argv is None else argv))


def require_dataset(folder: Path, what: str) -> None:
    """CompletionInputError unless `folder` holds a shard dataset (manifest.json); `what` says
    which folder the flag should name."""
    if not (folder / "manifest.json").is_file():
        raise CompletionInputError(
            f"{folder} has no manifest.json: {what}, as written by `bench completion generate`"
        )


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of the train step (see completion/training_job.py)."""
    parser.add_argument("--data", type=Path, nargs="+", required=True, help="train split folders")
    parser.add_argument("--out", type=Path, required=True, help="run folder (checkpoint, log)")
    parser.add_argument(
        "--val-data",
        type=Path,
        nargs="+",
        default=[],
        help="held-out split folders (DATA/holdout_views) whose loss log.csv records per epoch",
    )
    parser.add_argument(
        "--arch",
        choices=["3dsgrasp", "pcn", "foldingnet"],
        default="3dsgrasp",
        help="network (completion/networks.py; default 3dsgrasp)",
    )
    parser.add_argument("--config", choices=["small", "paper"], required=True, help="its size")
    parser.add_argument(
        "--variant",
        choices=["A", "B", "C", "D"],
        default=None,
        help="3dsgrasp only: Table II's A (PoinTr-like) .. D (3DSGrasp, the default)",
    )
    parser.add_argument("--epochs", type=positive_int, required=True, help="in total (resumable)")
    parser.add_argument("--batch-size", type=positive_int, required=True)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--threads", type=positive_int, required=True, help="torch CPU threads")
    parser.add_argument("--norm-mode", choices=["paper", "baseline"], default="paper")
    parser.add_argument("--time-budget-min", type=float, default=None)
    parser.add_argument(
        "--init-weights",
        type=Path,
        default=None,
        help="start from this model.pt's weights (fine-tuning; fresh optimiser and schedules)",
    )
    parser.add_argument("--loss", choices=["l1", "l2"], default="l1", help="Chamfer kind")
    parser.add_argument("--lr", type=float, default=5e-4, help="base learning rate (AdamW)")
    parser.add_argument(
        "--schedule-epochs",
        type=positive_int,
        default=None,
        help="run the published 200-epoch lr and BatchNorm schedules over this many epochs "
        "(default: epoch for epoch, as published)",
    )
    parser.add_argument("--export", type=Path, default=None, help="write the small checkpoint")
    parser.add_argument(
        "--device", default="cpu", help="torch device of the model and batches (cpu, cuda, ...)"
    )


def _check_device(torch, device: str) -> None:
    """CompletionInputError for a device string torch does not know or cannot use here."""
    try:
        kind = torch.device(device).type
    except RuntimeError as exc:
        raise CompletionInputError(f"--device {device!r}: {exc}") from None
    if kind == "cuda" and not torch.cuda.is_available():
        raise CompletionInputError(
            f"--device {device}: this torch ({torch.__version__}) sees no CUDA GPU; install a CUDA "
            "build of torch on a GPU machine, or train with --device cpu"
        )


def run_train(args: argparse.Namespace) -> int:
    """Train (resuming from --out), optionally export; prints one line per epoch."""
    if args.init_weights is not None and not args.init_weights.is_file():
        raise CompletionInputError(
            f"--init-weights {args.init_weights}: no such file (give an exported model.pt)"
        )
    for folder in args.data:
        require_dataset(folder, "--data takes train split folders (e.g. DATA/train)")
    for folder in args.val_data:
        require_dataset(folder, "--val-data takes held-out split folders (DATA/holdout_views)")
    import torch

    from completion.networks import network_config
    from completion.training import PUBLISHED_EPOCHS, TrainConfig
    from completion.training_job import run_training

    _check_device(torch, args.device)
    if args.variant is not None and args.arch != "3dsgrasp":
        raise CompletionInputError(
            f"--variant is a 3dsgrasp switch (Table II); --arch {args.arch} has none: drop it"
        )
    init = None if args.init_weights is None else str(args.init_weights)
    scale = 1.0 if args.schedule_epochs is None else PUBLISHED_EPOCHS / args.schedule_epochs
    train_config = TrainConfig(
        lr=args.lr,
        loss_kind=args.loss,
        init_weights=init,
        norm_mode=args.norm_mode,
        schedule_scale=scale,
    )
    torch.set_num_threads(args.threads)
    with _training_lock(args.out):
        exported = run_training(
            args.data,
            args.out,
            network_config(args.arch, args.config, args.variant),
            args.epochs,
            args.batch_size,
            args.seed,
            time_budget_min=args.time_budget_min,
            export_dir=args.export,
            log=lambda line: print(line, flush=True),
            device=args.device,
            train_config=train_config,
            validation_dirs=args.val_data,
        )
    if exported is not None:
        print(exported, flush=True)
    return 0


@contextlib.contextmanager
def _training_lock(out: Path) -> Iterator[None]:
    """One training per run folder: two would overwrite each other's checkpoint."""
    out.mkdir(parents=True, exist_ok=True)
    try:
        with folder_lock(out, TRAIN_LOCK):
            yield
    except FolderBusy as exc:
        raise CompletionInputError(
            f"another `bench completion train` is writing {out}: wait for it or stop it"
        ) from exc


def add_eval_arguments(parser: argparse.ArgumentParser) -> None:
    """The eval steps `rows` and `table` (see completion/eval_job.py) as sub-commands."""
    sub = parser.add_subparsers(dest="step", required=True)
    rows = sub.add_parser("rows", help="per-view metrics of each method -> OUT/rows/*.csv")
    rows.add_argument(
        "--data", type=Path, nargs="+", required=True, help="folder(s) with the holdout splits"
    )
    rows.add_argument("--methods", required=True, help="comma-separated: none,mirror,network")
    rows.add_argument("--checkpoint", type=Path, default=None, help="model.pt (network method)")
    rows.add_argument("--max-views-per-object", type=positive_int, default=None)
    rows.add_argument("--threads", type=positive_int, default=1)
    rows.add_argument(
        "--splits", default=None, help="comma-separated (default: holdout_views,holdout_models)"
    )
    rows.add_argument("--out", type=Path, required=True)
    table = sub.add_parser("table", help="OUT/table.md and table.csv from OUT/rows/*.csv")
    table.add_argument("--out", type=Path, required=True)


def run_eval(args: argparse.Namespace) -> int:
    """The rows or the table step; prints the paths written."""
    from completion import eval_job

    if args.step == "table":
        try:
            print(eval_job.write_table(args.out, command_line()))
        except FileNotFoundError as exc:
            raise CompletionInputError(str(exc)) from exc
        return 0
    names = args.methods.split(",")
    unknown = [n for n in names if n not in eval_job.METHODS]
    if unknown:
        raise CompletionInputError(
            f"unknown methods {unknown} in --methods: choose from {', '.join(eval_job.METHODS)}"
        )
    if "network" in names and (args.checkpoint is None or not args.checkpoint.is_file()):
        raise CompletionInputError(
            f"the network method needs --checkpoint with a model.pt (got {args.checkpoint}): "
            "export one with `bench completion train ... --export DIR`"
        )
    splits = args.splits.split(",") if args.splits else list(eval_job.SPLITS)
    for data in args.data:
        for split in splits:
            require_dataset(data / split, f"--data takes the folder holding the {split} split")
    import torch

    torch.set_num_threads(args.threads)
    methods = eval_job.make_methods(names, args.checkpoint)
    norms = {"network": eval_job.trained_norm(args.checkpoint)} if "network" in methods else {}
    command = command_line()
    for path in eval_job.write_rows(
        args.data,
        methods,
        args.out,
        command,
        splits,
        args.max_views_per_object,
        progress=sys.stderr.isatty(),  # no bars in a log
        trained_norms=norms,
    ):
        print(path, flush=True)
    return 0


_count = int_at_least(0)  # argparse type of a view count


def add_generate_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of the generate step (see benchmark/data/completion.py)."""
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
    from benchmark.data.completion import SPLITS, generate
    from benchmark.data.completion_views import CompletionDataConfig
    from benchmark.sim.seeding import check_data_seed

    splits = args.splits.split(",")
    unknown = sorted(set(splits) - set(SPLITS))
    if unknown:
        raise CompletionInputError(f"unknown splits {unknown} in --splits: choose from {SPLITS}")
    try:
        check_data_seed(args.seed)
    except ValueError as exc:
        raise CompletionInputError(f"--seed: {exc}") from None
    path = generate(
        args.out,
        args.views_per_object,
        args.holdout_views,
        args.seed,
        objects=args.objects.split(",") if args.objects else None,
        holdout_model_views=args.holdout_model_views,
        progress=not args.quiet,
        paths=DataPaths(args.ycb_root, args.cache_dir, args.objects_dir),
        splits=splits,
        config=CompletionDataConfig(viewpoints=args.viewpoints),
    )
    print(path)
    return 0


def add_subcommands(subparsers: argparse._SubParsersAction) -> None:
    """Add generate, train and eval to an argparse subparsers object (`bench completion`)."""
    gen = subparsers.add_parser("generate", help="render the training/holdout views (simulator)")
    add_generate_arguments(gen)
    gen.set_defaults(func=run_generate)
    train = subparsers.add_parser("train", help="train the network on train split folders (CPU)")
    add_train_arguments(train)
    train.set_defaults(func=run_train)
    evaluate = subparsers.add_parser("eval", help="Table I metrics: rows per method, then table")
    add_eval_arguments(evaluate)
    evaluate.set_defaults(func=run_eval)
