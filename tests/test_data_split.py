"""The committed completion checkpoints (the shipped one and every leaderboard export) never saw a
scene of a committed benchmark table."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmark.methods.registry import COMPLETION_CHECKPOINT
from benchmark.sim.seeding import DATA_SEED_MIN
from completion.leaderboard import LEADERBOARD_DIR

REPO = Path(__file__).resolve().parents[1]


def _pose_seeds(manifest: dict) -> set[int]:
    """Every pose seed in a checkpoint's manifest.json (one generator manifest per data folder)."""
    seeds = set()
    for folder in manifest.values():
        for split in folder["splits"].values():
            seeds |= {int(obj["pose_seed"]) for obj in split["objects"].values()}
    return seeds


CHECKPOINT_DIRS = [COMPLETION_CHECKPOINT.parent] + sorted(
    p.parent for p in LEADERBOARD_DIR.glob("*/manifest.json")
)


@pytest.mark.parametrize("folder", CHECKPOINT_DIRS, ids=lambda p: p.name)
def test_training_pose_seeds_are_disjoint_from_every_committed_table(folder: Path) -> None:
    manifest = json.loads((folder / "manifest.json").read_text())
    training = _pose_seeds(manifest)
    tables = {int(json.loads(p.read_text())["seed"]) for p in (REPO / "results").rglob("run.json")}
    assert training and tables
    assert not training & tables, f"checkpoint trained on poses of tables {training & tables}"
    assert min(training) >= DATA_SEED_MIN > max(tables)
