"""`bench sweep`: a grid of conditions x object sets x seeds x methods -> `bench run` folders, a
sensitivity table and a forest plot (benchmark.run.sweep, benchmark.report.sweep)."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from benchmark.cli.flags import Subparsers, add_data_flags, data_paths
from benchmark.run.options import BACKENDS

if TYPE_CHECKING:  # the grid's module loads the simulator: only when the command runs
    from benchmark.run.sweep import Grid, SweepRun


def add_sweep(sub: Subparsers) -> None:
    sweep = sub.add_parser(
        "sweep",
        help="a TOML grid of conditions x objects x seeds x methods -> bench run folders + a "
        "sensitivity table and forest plot (resumable)",
    )
    sweep.add_argument("--grid", type=Path, required=True, help="grid file (benchmark.run.sweep)")
    sweep.add_argument(
        "--out", type=Path, required=True, help="folder: <condition>/<objects>-seed<k>/ per run"
    )
    sweep.add_argument("--workers", type=int, default=1, help="workers of each run (default 1)")
    sweep.add_argument("--backend", choices=BACKENDS, default="local", help="as `bench run`'s")
    sweep.add_argument("--address", default=None, help="with --backend ray: as `bench run`'s")
    sweep.add_argument(
        "--plan", action="store_true", help="print each run's `bench run` command and stop"
    )
    sweep.add_argument(
        "--report-only",
        action="store_true",
        help="write the sensitivity table and forest plot from the folders as they are",
    )
    sweep.add_argument("--quiet", action="store_true", help="no progress bars")
    add_data_flags(sweep)
    sweep.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from benchmark.report.sweep import SENSITIVITY_MD, write_sensitivity
    from benchmark.run.sweep import cells, plan, read_grid, run_sweep

    grid = read_grid(args.grid)
    runs = plan(grid)
    if args.plan:
        for run in runs:
            print(shlex.join(run.argv(grid, args.out, args.workers)))
        return 0
    unfinished = 0
    if not args.report_only:
        runner = _Runner(args, grid)
        unfinished = run_sweep(grid, args.out, runner.run, runner.is_done)
        if runner.interrupted:
            return 130
    command = shlex.join(["bench", *sys.argv[1:]]) if sys.argv[1:2] == ["sweep"] else "bench sweep"
    text = write_sensitivity(cells(grid, args.out), args.out, command)
    print(text.split("\n## ")[0].rstrip())
    print(f"-> {args.out / SENSITIVITY_MD}")
    if unfinished:
        print(
            f"bench sweep: {unfinished} run(s) unfinished: rerun the same command to finish",
            file=sys.stderr,
        )
        return 1
    return 0


class _Runner:
    """Runs one sweep folder as `bench run` would (in this process, its own workers)."""

    def __init__(self, args: argparse.Namespace, grid: Grid) -> None:
        self.args, self.grid = args, grid
        self.paths = data_paths(args)
        self.interrupted = False

    def is_done(self, run: SweepRun) -> bool:
        """run.json says complete, for at least these methods and poses."""
        from benchmark.results.run_json import is_complete

        return is_complete(run.folder(self.args.out), run.methods, self.grid.trials)

    def run(self, run: SweepRun) -> int:
        from benchmark.run.config import RunConfig
        from benchmark.run.runner import RunInterrupted, run_benchmark

        if self.interrupted:
            return 1
        grid, args = self.grid, self.args
        config = RunConfig(
            objects=run.objects,
            trials=grid.trials,
            methods=run.methods,
            seed=run.seed,
            workers=args.workers,
            save_artifacts=grid.save_artifacts,
            world=run.conditions.world(),
            detector=run.conditions.detector(),
            paths=self.paths,
            backend=args.backend,
            ray_address=args.address,
        )
        argv = run.argv(grid, args.out, args.workers)
        try:
            outcome = run_benchmark(run.folder(args.out), config, not args.quiet, argv)
        except RunInterrupted as exc:
            print(f"bench sweep: {exc}", file=sys.stderr)
            self.interrupted = True
            return 1
        done = f"{outcome.n_run} trials run, {outcome.n_skipped} already done"
        print(f"  {done}, {outcome.wall_s:.0f} s")
        return 0 if outcome.n_missing == 0 else 1
