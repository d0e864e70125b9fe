"""The completion leaderboard's plan: its networks, their common training data and budget.

completion/checkpoints/leaderboard/plan.toml fixes them; this module reads it and builds the
command (argv) of every piece: the data (`bench completion generate`, one process per half of the
objects), each network's training and export (`bench completion train`), its accuracy on the
held-out views (`bench completion eval rows`) and the `bench run` folders
(benchmark/run/leaderboard.py orders them into the steps that `bench leaderboard commands` prints
and `bench leaderboard run` runs). Network `name` at training seed s exports to
completion/checkpoints/leaderboard/<name>/ (the first seed, what method `gpd+<name>` runs) or
<name>-s<s>/ (further seeds: the ablations' spread). Cheap to import: no torch.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

LEADERBOARD_DIR = Path(__file__).resolve().parent / "checkpoints" / "leaderboard"
PLAN_FILE = LEADERBOARD_DIR / "plan.toml"
METHOD_PREFIX = "gpd+"
EVAL_SPLITS = ("holdout_views", "holdout_models")  # accuracy: the training objects' held-out
# views (the ten and the others), then the objects no network trains on
TRIALS = 10  # per object and method in every `bench run` folder


@dataclass(frozen=True)
class DataPlan:
    seed: int
    views_per_object: int
    holdout_views: int
    holdout_model_views: int
    halves: int


@dataclass(frozen=True)
class Budget:
    epochs: int
    batch_size: int
    lr: float
    loss: str
    schedule_epochs: int
    size: str
    threads: int


@dataclass(frozen=True)
class BenchmarkPlan:
    """The `bench run` folders: seeds of the ten and of all YCB, the reference methods (the
    networks' methods follow them), the folder that holds the runs."""

    ten_seeds: tuple[int, ...]
    ycb_seeds: tuple[int, ...]
    references: tuple[str, ...]
    out: str


@dataclass(frozen=True)
class Network:
    """One leaderboard completer: architecture (completion.networks), Table II variant, Table III
    normalisation, training seeds (the first one is benchmarked)."""

    name: str
    arch: str
    seeds: tuple[int, ...]
    variant: str | None = None
    norm_mode: str = "paper"

    @property
    def method(self) -> str:
        return METHOD_PREFIX + self.name

    def export_dir(self, seed: int) -> Path:
        """Where the checkpoint of training seed `seed` is exported (committed)."""
        return LEADERBOARD_DIR / (self.name if seed == self.seeds[0] else f"{self.name}-s{seed}")

    def checkpoint(self, seed: int | None = None) -> Path:
        return self.export_dir(self.seeds[0] if seed is None else seed) / "model.pt"


@dataclass(frozen=True)
class Plan:
    data: DataPlan
    budget: Budget
    networks: tuple[Network, ...]
    benchmark: BenchmarkPlan

    def methods(self) -> list[str]:
        """Every method spec of the leaderboard's runs: the references, then the networks."""
        return [*self.benchmark.references, *(n.method for n in self.networks)]

    def network(self, name: str) -> Network:
        for net in self.networks:
            if net.name == name:
                return net
        known = ", ".join(n.name for n in self.networks)
        raise ValueError(f"no leaderboard network {name!r}: choose one of {known}")


def load_plan(path: Path = PLAN_FILE) -> Plan:
    """The plan in `path` (ValueError naming what is wrong)."""
    raw: dict[str, Any] = tomllib.loads(Path(path).read_text())
    try:
        networks = tuple(
            Network(
                name=n["name"],
                arch=n["arch"],
                seeds=tuple(n["seeds"]),
                variant=n.get("variant"),
                norm_mode=n.get("norm_mode", "paper"),
            )
            for n in raw["networks"]
        )
        b = raw["benchmark"]
        bench = BenchmarkPlan(
            tuple(b["ten_seeds"]), tuple(b["ycb_seeds"]), tuple(b["references"]), b["out"]
        )
        plan = Plan(DataPlan(**raw["data"]), Budget(**raw["budget"]), networks, bench)
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a leaderboard plan ({type(exc).__name__}: {exc})") from None
    names = [n.name for n in networks]
    if len(set(names)) != len(names) or any(not n.seeds for n in networks):
        raise ValueError(f"{path}: network names must be unique and each needs a seed")
    return plan


def data_dirs(data_root: Path, plan: Plan) -> list[Path]:
    """The generate --out folder of each half of the objects."""
    return [Path(data_root) / f"lb_{half}" for half in range(plan.data.halves)]


def generate_command(plan: Plan, half: int, objects: list[str], data_root: Path) -> list[str]:
    """`bench completion generate` of one half (`objects`: every `halves`-th completion object)."""
    d = plan.data
    return [
        "bench", "completion", "generate",
        "--views-per-object", str(d.views_per_object),
        "--holdout-views", str(d.holdout_views),
        "--holdout-model-views", str(d.holdout_model_views),
        "--seed", str(d.seed),
        "--objects", ",".join(objects[half :: d.halves]),
        "--out", str(data_dirs(data_root, plan)[half]),
    ]  # fmt: skip


def run_dir(net: Network, seed: int, runs_root: Path) -> Path:
    """The training run folder (checkpoint.pt, log.csv) of `net` at training seed `seed`."""
    return Path(runs_root) / net.export_dir(seed).name


def train_command(
    plan: Plan, net: Network, seed: int, data_root: Path, runs_root: Path
) -> list[str]:
    """`bench completion train` of network `net` at training seed `seed`, resumable from its run
    folder under `runs_root`, exporting into net.export_dir(seed)."""
    b = plan.budget
    return [
        "bench", "completion", "train",
        "--data", *[str(d / "train") for d in data_dirs(data_root, plan)],
        "--val-data", *[str(d / "holdout_views") for d in data_dirs(data_root, plan)],
        "--out", str(run_dir(net, seed, runs_root)),
        "--arch", net.arch,
        "--config", b.size,
        *(["--variant", net.variant] if net.variant else []),
        "--norm-mode", net.norm_mode,
        "--epochs", str(b.epochs),
        "--batch-size", str(b.batch_size),
        "--seed", str(seed),
        "--threads", str(b.threads),
        "--loss", b.loss,
        "--lr", str(b.lr),
        "--schedule-epochs", str(b.schedule_epochs),
        "--export", str(_relative(net.export_dir(seed))),
    ]  # fmt: skip


def eval_command(plan: Plan, net: Network, seed: int, data_root: Path, out_root: Path) -> list[str]:
    """`bench completion eval rows` of one exported network on both held-out splits."""
    return [
        "bench", "completion", "eval", "rows",
        "--data", *[str(d) for d in data_dirs(data_root, plan)],
        "--splits", ",".join(EVAL_SPLITS),
        "--methods", "network",
        "--checkpoint", str(_relative(net.checkpoint(seed))),
        "--out", str(Path(out_root) / net.export_dir(seed).name),
    ]  # fmt: skip


def run_folders(plan: Plan) -> list[tuple[str, str, int]]:
    """(--objects, folder under the plan's out, seed) of every `bench run`: <out>/ten-seed<S>,
    <out>/ycb-seed<S>."""
    b = plan.benchmark
    return [("all", f"ten-seed{s}", s) for s in b.ten_seeds] + [
        ("ycb", f"ycb-seed{s}", s) for s in b.ycb_seeds
    ]


def run_command(plan: Plan, objects: str, folder: str, seed: int) -> list[str]:
    """`bench run` of one leaderboard folder with every method of the plan (one worker: the
    leaderboard's queue runs folders side by side)."""
    return [
        "bench", "run",
        "--objects", objects,
        "--trials", str(TRIALS),
        "--seed", str(seed),
        "--methods", ",".join(plan.methods()),
        "--workers", "1",
        "--no-save-artifacts",
        "--out", f"{plan.benchmark.out}/{folder}",
    ]  # fmt: skip


def _relative(path: Path) -> Path:
    """`path` relative to the checkout (the folder above completion/) when inside it."""
    root = LEADERBOARD_DIR.parents[2]
    try:
        return path.relative_to(root)
    except ValueError:
        return path
