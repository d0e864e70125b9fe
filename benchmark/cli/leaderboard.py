"""`bench leaderboard`: the completion leaderboard (completion/leaderboard.py's plan).

`commands` prints every command that makes it, in order: the data, each network's training and
export, its accuracy on the held-out views, the references' accuracy, the `bench run` folders.
`table` writes the leaderboard from what those left (benchmark/report/leaderboard.py).
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from benchmark.cli.flags import Subparsers, add_data_flags

ACCURACY_OUT = Path("results/completion/leaderboard")
# Training runs and their data, relative to the checkout (git ignores /runs/): the commands and
# the headers of the files they write name no folder of the machine.
RUNS = Path("runs/leaderboard")
# Where each reference method's accuracy rows are: (folder under ACCURACY_OUT, method in the
# rows files), as `commands` writes them; the others (oracles, carving, the extrude plug-in)
# are not evaluated on the views (their accuracy is in their trials).
REFERENCE_ACCURACY = {
    "gpd": ("none", "none"),
    "gpd+mirror": ("none", "mirror"),
    "gpd+completion": ("completion", "network"),
}


def add_leaderboard(sub: Subparsers) -> None:
    parser = sub.add_parser(
        "leaderboard", help="completion leaderboard: the commands that make it, its table"
    )
    steps = parser.add_subparsers(dest="leaderboard_command", required=True)
    commands = steps.add_parser("commands", help="print every command of the leaderboard")
    commands.add_argument(
        "--data-root",
        type=Path,
        default=None,
        help="folder of the generated views (default runs/leaderboard/data)",
    )
    commands.add_argument(
        "--runs-root",
        type=Path,
        default=None,
        help="folder of the training runs (default runs/leaderboard)",
    )
    commands.set_defaults(func=_cmd_commands)
    table = steps.add_parser(
        "table",
        help="results/leaderboard/leaderboard.md, .csv and paper_tables.md from the committed runs",
    )
    add_data_flags(table)
    table.set_defaults(func=_cmd_table)


def _cmd_table(args: argparse.Namespace) -> int:
    from assets.ycb.catalog import load_catalog
    from benchmark.report.leaderboard import Entry, write_leaderboard
    from benchmark.report.paper_tables import Trained, write_paper_tables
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
    return 0


def _cmd_commands(args: argparse.Namespace) -> int:
    from benchmark.data.completion import completion_objects
    from completion.leaderboard import (
        data_dirs,
        eval_command,
        generate_command,
        load_plan,
        run_commands,
        train_command,
    )

    plan = load_plan()
    data_root = args.data_root or RUNS / "data"
    runs_root = args.runs_root or RUNS
    objects = [spec.id for spec in completion_objects()]
    print("# 1. data: one process per half (they can run in parallel)")
    for half in range(plan.data.halves):
        print(generate_command(plan, half, objects, data_root))
    print("# 2. training (resumable: rerun a line after an interruption) and accuracy")
    for net in plan.networks:
        for seed in net.seeds:
            print(train_command(plan, net, seed, data_root, runs_root))
            print(eval_command(plan, net, seed, data_root, ACCURACY_OUT))
    print("# 3. the references' accuracy")
    reference = [
        "bench", "completion", "eval", "rows",
        "--data", *[str(d) for d in data_dirs(data_root, plan)],
        "--splits", "holdout_views,holdout_models",
    ]  # fmt: skip
    # One line per folder of REFERENCE_ACCURACY, with the methods its rows files hold.
    shipped = ["--checkpoint", "completion/checkpoints/small_bench/model.pt"]
    folders: dict[str, list[str]] = {}
    for folder, inside in REFERENCE_ACCURACY.values():
        folders.setdefault(folder, []).append(inside)
    for folder, inside in folders.items():
        extra = shipped if "network" in inside else []
        methods = ["--methods", ",".join(inside), *extra]
        print(shlex.join([*reference, *methods, "--out", f"{ACCURACY_OUT}/{folder}"]))
    print("# 4. grasp success: every method on the same scenes")
    for line in run_commands(plan):
        print(line)
    return 0
