"""scripts/experiments/all_ycb.py: the committed all-YCB family and group tables are what the
script makes from the committed trials."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parents[1]
RUNS = ("results/all_ycb", "results/all_ycb_seed1")


def test_the_committed_all_ycb_tables_are_the_scripts_output(tmp_path: Path) -> None:
    cmd = [sys.executable, "-m", "scripts.experiments.all_ycb", "--runs", *RUNS]
    subprocess.run([*cmd, "--out", str(tmp_path)], cwd=REPO, check=True, capture_output=True)
    for name in ("families.csv", "groups.csv"):
        committed = pd.read_csv(REPO / "results/all_ycb_pooled" / name)
        pd.testing.assert_frame_equal(pd.read_csv(tmp_path / name), committed)
    goals = (tmp_path / "groups.md").read_text().split("## Goals (issue #26)")[1]
    assert (
        goals
        == (REPO / "results/all_ycb_pooled/groups.md").read_text().split("## Goals (issue #26)")[1]
    )
    assert goals.count("- (b)") == 4 and "Objects that no method grasped" in goals
