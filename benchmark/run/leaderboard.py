"""The completion leaderboard as a queue of steps: what `bench leaderboard commands` prints and
`bench leaderboard run` runs, side by side.

Each step is one command of completion/leaderboard.py's plan, the steps it waits for, and how to
tell that it is done (its output files, or its `bench run` folder's run.json), so a rerun skips
what is finished and each command resumes its own unfinished work (training from its checkpoint,
a run folder from its trials). Order: the data; the benchmarked networks (each training seed's
first) with their accuracy; the references' accuracy; the `bench run` folders (after every
benchmarked network); the further training seeds (the ablations' spread, accuracy only). Paths
are relative to the checkout, where the commands run.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from benchmark.results.files import FolderBusy, folder_lock
from benchmark.results.run_folder import RUN_LOCK, TRAIN_LOCK, TRIALS_CSV
from benchmark.results.run_json import is_complete
from benchmark.run.signals import sigterm_interrupts
from benchmark.run.threads import thread_variables
from completion.leaderboard import (
    EVAL_SPLITS,
    TRIALS,
    Plan,
    data_dirs,
    eval_command,
    generate_command,
    run_command,
    run_dir,
    run_folders,
    train_command,
)

ACCURACY_OUT = Path("results/completion/leaderboard")
# Training runs and their data (git ignores /runs/): the commands and the headers of the files
# they write name no folder of the machine.
RUNS = Path("runs/leaderboard")
SHIPPED_CHECKPOINT = Path("completion/checkpoints/small_bench/model.pt")
# Where each reference method's accuracy rows are: (folder under ACCURACY_OUT, method in the rows
# files); the other references (oracles, carving, the extrude plug-in) are not evaluated on the
# views (their accuracy is in their trials).
REFERENCE_ACCURACY = {
    "gpd": ("none", "none"),
    "gpd+mirror": ("none", "mirror"),
    "gpd+completion": ("completion", "network"),
}
SECTIONS = {
    "data": "1. data: one process per half (they can run in parallel)",
    "train": "2. training (resumable: rerun a line after an interruption) and accuracy",
    "references": "3. the references' accuracy",
    "run": "4. grasp success: every method on the same scenes (after every network of 2.)",
    "seeds": "5. further training seeds: the ablations' spread (accuracy only)",
}


@dataclass(frozen=True)
class Step:
    """One command; `name` is unique and a file name (its log), `after` the steps it waits for,
    `done` whether its results are all there, `env` variables the command needs."""

    name: str
    section: str
    argv: tuple[str, ...]
    done: Callable[[], bool] = field(compare=False)
    after: tuple[str, ...] = ()
    env: tuple[tuple[str, str], ...] = ()

    def command(self) -> str:
        """The line to type: `VAR=value ... bench ...`."""
        return " ".join([*(f"{k}={shlex.quote(v)}" for k, v in self.env), shlex.join(self.argv)])


def _files_exist(*paths: Path) -> Callable[[], bool]:
    return lambda: all(p.is_file() for p in paths)


def _rows(folder: Path, methods: Sequence[str]) -> tuple[Path, ...]:
    """The rows files `bench completion eval rows` writes for `methods` into `folder`."""
    return tuple(folder / "rows" / f"{split}__{m}.csv" for split in EVAL_SPLITS for m in methods)


def leaderboard_steps(
    plan: Plan, objects: Sequence[str], data_root: Path, runs_root: Path
) -> list[Step]:
    """Every step of the leaderboard in the module docstring's order; `objects`: the completion
    objects (benchmark.data.completion), split into the plan's halves."""
    data = [
        Step(
            f"data-{d.name}",
            "data",
            tuple(generate_command(plan, half, list(objects), data_root)),
            _files_exist(d / "manifest.json"),
        )
        for half, d in enumerate(data_dirs(data_root, plan))
    ]
    after_data = tuple(s.name for s in data)
    first: list[Step] = []
    further: list[Step] = []
    for net in plan.networks:
        for seed in net.seeds:
            folder = run_dir(net, seed, runs_root).name
            train = Step(
                f"train-{folder}",
                "train" if seed == net.seeds[0] else "seeds",
                tuple(train_command(plan, net, seed, data_root, runs_root)),
                _files_exist(net.checkpoint(seed)),
                after_data,
            )
            accuracy = Step(
                f"accuracy-{folder}",
                train.section,
                tuple(eval_command(plan, net, seed, data_root, ACCURACY_OUT)),
                _files_exist(*_rows(ACCURACY_OUT / folder, ["network"])),
                (train.name,),
            )
            (first if seed == net.seeds[0] else further).extend([train, accuracy])
    references = []
    by_folder: dict[str, list[str]] = {}
    for folder, inside in REFERENCE_ACCURACY.values():
        by_folder.setdefault(folder, []).append(inside)
    for folder, methods in by_folder.items():
        shipped = ["--checkpoint", str(SHIPPED_CHECKPOINT)] if "network" in methods else []
        argv = [
            "bench", "completion", "eval", "rows",
            "--data", *[str(d) for d in data_dirs(data_root, plan)],
            "--splits", ",".join(EVAL_SPLITS),
            "--methods", ",".join(methods), *shipped,
            "--out", str(ACCURACY_OUT / folder),
        ]  # fmt: skip
        references.append(
            Step(
                f"accuracy-{folder}",
                "references",
                tuple(argv),
                _files_exist(*_rows(ACCURACY_OUT / folder, methods)),
                after_data,
            )
        )
    benchmarked = tuple(s.name for s in first if s.name.startswith("train-"))
    # A plug-in method (name=module:factory) imports from the checkout.
    plug_ins = any("=" in spec for spec in plan.methods())
    runs = [
        Step(
            f"run-{folder}",
            "run",
            tuple(run_command(plan, objects_flag, folder, seed)),
            _run_done(Path(plan.benchmark.out) / folder, plan.methods()),
            benchmarked,
            (("PYTHONPATH", "."),) if plug_ins else (),
        )
        for objects_flag, folder, seed in run_folders(plan)
    ]
    return [*data, *first, *references, *runs, *further]


def _run_done(folder: Path, methods: Sequence[str]) -> Callable[[], bool]:
    return lambda: is_complete(folder, methods, TRIALS)


def print_steps(steps: Sequence[Step], say: Callable[[str], None] = print) -> None:
    """The steps' commands under their sections' headings, in order."""
    section = None
    for step in steps:
        if step.section != section:
            section = step.section
            say(f"# {SECTIONS[section]}")
        say(step.command())


def progress(step: Step) -> str:
    """How far a step is: "done", "not done", or for a training or a `bench run` whether a
    process is at it (it holds its folder's lock) with the epochs in its log.csv or the trials
    in its trials.csv."""
    if step.done():
        return "done"
    argv = list(step.argv)
    training, benchmark = argv[1:3] == ["completion", "train"], argv[1] == "run"
    out = Path(argv[argv.index("--out") + 1])
    if not (training or benchmark) or not out.is_dir():
        return "not done"
    state = "running" if _busy(out, TRAIN_LOCK if training else RUN_LOCK) else "stopped"
    if training and (out / "log.csv").is_file():
        epochs = len((out / "log.csv").read_text().splitlines()) - 1
        return f"{state}, {epochs} of {argv[argv.index('--epochs') + 1]} epochs"
    if benchmark and (out / TRIALS_CSV).is_file():
        with (out / TRIALS_CSV).open() as f:
            return f"{state}, {sum(1 for _ in f) - 1} trials"
    return state


def _busy(folder: Path, lock: str) -> bool:
    try:
        with folder_lock(folder, lock):
            return False
    except FolderBusy:
        return True


def run_steps(
    steps: Sequence[Step],
    jobs: int,
    log_dir: Path,
    say: Callable[[str], None] = print,
    poll_s: float = 5.0,
) -> int:
    """Run every step that is not done, at most `jobs` at a time (one CPU thread each), each
    once the steps it waits for are done, in the given order otherwise; its output goes to
    log_dir/<name>.log. A step that fails (or ends without its results) is reported, and the
    steps that wait for it are not run. Returns the number of steps not done."""
    done = {s.name for s in steps if s.done()}
    todo = [s for s in steps if s.name not in done]
    failed: set[str] = set()
    running: dict[str, tuple[subprocess.Popen[bytes], Step, IO[bytes]]] = {}
    log_dir.mkdir(parents=True, exist_ok=True)
    say(f"bench leaderboard: {len(done)} of {len(steps)} steps done, {len(todo)} to run")
    try:
        with sigterm_interrupts():
            while todo or running:
                for step in list(todo):
                    blocked = [a for a in step.after if a in failed]
                    if blocked:
                        todo.remove(step)
                        failed.add(step.name)
                        say(f"  not run: {step.name} (waits for {blocked[0]}, which failed)")
                    elif len(running) < jobs and all(a in done for a in step.after):
                        todo.remove(step)
                        log = log_dir / f"{step.name}.log"
                        proc, log_file = _start(step, log)
                        running[step.name] = (proc, step, log_file)
                        say(f"  started: {step.name} (log {log})")
                if not running:
                    break  # what is left waits for steps of no one (not in `steps`)
                time.sleep(poll_s)
                for name, (proc, step, log_file) in list(running.items()):
                    code = proc.poll()
                    if code is None:
                        continue
                    log_file.close()
                    del running[name]
                    if code == 0 and step.done():
                        done.add(name)
                        say(f"  done: {name}")
                    else:
                        failed.add(name)
                        say(f"  failed: {name} (exit {code}): see {log_dir / f'{name}.log'}")
    finally:
        for proc, _, log_file in running.values():  # interrupted: the commands resume on a rerun
            proc.terminate()
            proc.wait()
            log_file.close()
    return len(steps) - len(done)


def _bench() -> str:
    """The `bench` program of this environment (beside the interpreter, else on PATH)."""
    beside = Path(sys.executable).with_name("bench")
    found = str(beside) if beside.is_file() else shutil.which("bench")
    if found is None:
        raise FileNotFoundError("no `bench` program: install the project (pip install -e .)")
    return found


def _start(step: Step, log: Path) -> tuple[subprocess.Popen[bytes], IO[bytes]]:
    log_file = log.open("ab")
    argv = [_bench(), *step.argv[1:]] if step.argv[0] == "bench" else list(step.argv)
    # One core per step: the queue sets the pace.
    env = {**os.environ, **thread_variables(1), **dict(step.env)}
    proc = subprocess.Popen(argv, stdout=log_file, stderr=subprocess.STDOUT, env=env)
    return proc, log_file
