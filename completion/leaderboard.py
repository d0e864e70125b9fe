"""The completion leaderboard's plan: its networks, their common training data and budget.

completion/checkpoints/leaderboard/plan.toml fixes them; this module reads it and writes the
commands that make every piece (`bench completion leaderboard commands` prints them): the data
(`bench completion generate`, one process per half of the objects), each network's training and
export (`bench completion train`) and its accuracy on the held-out views (`bench completion eval
rows`). Network `name` at training seed s exports to
completion/checkpoints/leaderboard/<name>/ (the first seed, what method `gpd+<name>` runs) or
<name>-s<s>/ (further seeds: the ablations' spread). Cheap to import: no torch.
"""

from __future__ import annotations

import shlex
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

LEADERBOARD_DIR = Path(__file__).resolve().parent / "checkpoints" / "leaderboard"
PLAN_FILE = LEADERBOARD_DIR / "plan.toml"
METHOD_PREFIX = "gpd+"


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


def generate_command(plan: Plan, half: int, objects: list[str], data_root: Path) -> str:
    """`bench completion generate` of one half (`objects`: every `halves`-th completion object)."""
    d = plan.data
    return shlex.join(
        [
            "bench", "completion", "generate",
            "--views-per-object", str(d.views_per_object),
            "--holdout-views", str(d.holdout_views),
            "--holdout-model-views", str(d.holdout_model_views),
            "--seed", str(d.seed),
            "--objects", ",".join(objects[half :: d.halves]),
            "--out", str(data_dirs(data_root, plan)[half]),
        ]
    )  # fmt: skip


def train_command(plan: Plan, net: Network, seed: int, data_root: Path, runs_root: Path) -> str:
    """`bench completion train` of network `net` at training seed `seed`, resumable from its run
    folder under `runs_root`, exporting into net.export_dir(seed)."""
    b = plan.budget
    run = Path(runs_root) / net.export_dir(seed).name
    argv = [
        "bench", "completion", "train",
        "--data", *[str(d / "train") for d in data_dirs(data_root, plan)],
        "--val-data", *[str(d / "holdout_views") for d in data_dirs(data_root, plan)],
        "--out", str(run),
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
    return shlex.join(argv)


def eval_command(plan: Plan, net: Network, seed: int, data_root: Path, out_root: Path) -> str:
    """`bench completion eval rows` of one exported network on both held-out splits."""
    return shlex.join(
        [
            "bench", "completion", "eval", "rows",
            "--data", *[str(d) for d in data_dirs(data_root, plan)],
            "--splits", "holdout_views,holdout_models",
            "--methods", "network",
            "--checkpoint", str(_relative(net.checkpoint(seed))),
            "--out", str(Path(out_root) / net.export_dir(seed).name),
        ]
    )  # fmt: skip


def run_commands(plan: Plan) -> list[str]:
    """`bench run` of every leaderboard folder: <out>/ten-seed<S>, <out>/ycb-seed<S>."""
    b = plan.benchmark
    folders = [("all", "ten", s) for s in b.ten_seeds] + [("ycb", "ycb", s) for s in b.ycb_seeds]
    return [
        shlex.join(
            [
                "bench",
                "run",
                "--objects",
                objects,
                "--trials",
                "10",
                "--seed",
                str(seed),
                "--methods",
                ",".join(plan.methods()),
                "--workers",
                "2",
                "--no-save-artifacts",
                "--out",
                f"{b.out}/{tag}-seed{seed}",
            ]
        )  # fmt: skip
        for objects, tag, seed in folders
    ]


def _relative(path: Path) -> Path:
    """`path` relative to the checkout (the folder above completion/) when inside it."""
    root = LEADERBOARD_DIR.parents[2]
    try:
        return path.relative_to(root)
    except ValueError:
        return path
