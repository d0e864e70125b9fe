"""`bench leaderboard`: the completion leaderboard (completion/leaderboard.py's plan).

`commands` prints every command that makes it, in order (benchmark/run/leaderboard.py): the data,
each network's training and export and its accuracy on the held-out views, the references'
accuracy, the `bench run` folders, the further training seeds. `run` runs those not done yet, a
few side by side, each resuming its own work; `status` says how far each is. `table` writes the
leaderboard from what they left (benchmark/report/leaderboard.py).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from benchmark.cli.flags import Subparsers, UsageError, add_data_flags

if TYPE_CHECKING:
    from benchmark.run.leaderboard import Step

# The checkout: the leaderboard's commands name paths relative to it.
CHECKOUT = Path(__file__).resolve().parents[2]


def add_leaderboard(sub: Subparsers) -> None:
    parser = sub.add_parser(
        "leaderboard", help="completion leaderboard: the commands that make it, its table"
    )
    steps = parser.add_subparsers(dest="leaderboard_command", required=True)
    commands = steps.add_parser("commands", help="print every command of the leaderboard")
    _add_roots(commands)
    commands.set_defaults(func=_cmd_commands)
    status = steps.add_parser("status", help="how far each step of the leaderboard is")
    _add_roots(status)
    status.set_defaults(func=_cmd_status)
    run = steps.add_parser(
        "run",
        help="run every command of the leaderboard not done yet, --jobs at a time (resumable: "
        "rerun it after an interruption)",
    )
    _add_roots(run)
    run.add_argument(
        "--jobs", type=int, default=2, help="commands side by side, one CPU core each (default 2)"
    )
    run.set_defaults(func=_cmd_run)
    table = steps.add_parser(
        "table",
        help="results/leaderboard/leaderboard.md, .csv and paper_tables.md from the committed "
        "runs, and the leaderboard's blocks in README.md and docs/results.md",
    )
    add_data_flags(table)
    table.set_defaults(func=_cmd_table)


def _cmd_table(args: argparse.Namespace) -> int:
    from assets.ycb.catalog import load_catalog
    from benchmark.report.doc_blocks import write_block
    from benchmark.report.leaderboard import (
        LEADERBOARD_CSV,
        SUMMARY_BLOCK,
        TABLES_BLOCK,
        Entry,
        leaderboard_summary,
        leaderboard_tables,
        read_leaderboard,
        write_leaderboard,
    )
    from benchmark.report.paper_tables import Trained, write_paper_tables
    from benchmark.run.leaderboard import ACCURACY_OUT, REFERENCE_ACCURACY
    from completion.leaderboard import load_plan

    plan = load_plan()
    entries = []
    for spec in plan.benchmark.references:
        method = spec.partition("=")[0]
        folder, inside = REFERENCE_ACCURACY.get(method, (None, "network"))
        entries.append(Entry(method, folder, inside))
    entries += [Entry(n.method, n.name, "network", learned=True) for n in plan.networks]
    command = "bench leaderboard table"
    catalog = load_catalog(args.ycb_root, args.objects_dir)
    ten = {spec.id for spec in catalog.select("all")}
    out = Path(plan.benchmark.out)  # the folder of the plan's runs holds their tables too
    print(write_leaderboard(entries, ACCURACY_OUT, out, ten, out, command))
    trained = [
        Trained(n.name, tuple(n.export_dir(seed).name for seed in n.seeds)) for n in plan.networks
    ]
    logs = {
        n.export_dir(seed).name: n.export_dir(seed) / "log.csv"
        for n in plan.networks
        for seed in n.seeds
    }
    print(write_paper_tables(trained, ACCURACY_OUT, out, command, logs))
    table = read_leaderboard(out / LEADERBOARD_CSV)
    for page, name, body in (
        ("README.md", SUMMARY_BLOCK, leaderboard_summary(table)),
        ("docs/results.md", TABLES_BLOCK, leaderboard_tables(table, heading="###")),
    ):
        if write_block(CHECKOUT / page, name, body):
            print(f"{page}: its {name!r} block")
    return 0


def _add_roots(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--data-root",
        type=Path,
        default=None,
        help="folder of the generated views (default runs/leaderboard/data)",
    )
    parser.add_argument(
        "--runs-root",
        type=Path,
        default=None,
        help="folder of the training runs (default runs/leaderboard)",
    )


def _steps(args: argparse.Namespace) -> list[Step]:
    from benchmark.data.completion import completion_objects
    from benchmark.run.leaderboard import RUNS, leaderboard_steps
    from completion.leaderboard import load_plan

    objects = [spec.id for spec in completion_objects()]
    data_root = args.data_root or RUNS / "data"
    return leaderboard_steps(load_plan(), objects, data_root, args.runs_root or RUNS)


def _cmd_commands(args: argparse.Namespace) -> int:
    from benchmark.run.leaderboard import print_steps

    print_steps(_steps(args))
    return 0


def _cmd_status(args: argparse.Namespace) -> int:
    from benchmark.run.leaderboard import progress

    for step in _steps(args):
        print(f"{step.name}: {progress(step)}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from benchmark.run.leaderboard import RUNS, run_steps

    if args.jobs < 1:
        raise UsageError(f"--jobs {args.jobs}: give 1 or more")
    if Path.cwd().resolve() != CHECKOUT:
        raise UsageError(f"run it from the checkout (cd {CHECKOUT}): its paths are relative")
    log_dir = (args.runs_root or RUNS) / "logs"
    try:
        left = run_steps(_steps(args), args.jobs, log_dir)
    except KeyboardInterrupt:
        print("bench leaderboard: interrupted; rerun the same command to continue", file=sys.stderr)
        return 130
    if left:
        print(
            f"bench leaderboard: {left} step(s) not done: see the logs in {log_dir}",
            file=sys.stderr,
        )
        return 1
    print("bench leaderboard: every step done; `bench leaderboard table` writes the tables")
    return 0
