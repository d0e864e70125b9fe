"""The completion leaderboard's table (benchmark/report/leaderboard.py) on hand-made run folders
and accuracy rows whose every number is known."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from benchmark.report.leaderboard import (
    Entry,
    leaderboard,
    leaderboard_markdown,
    leaderboard_summary,
    rank_inversions,
    read_leaderboard,
    spearman_interval,
)
from benchmark.results.trials import COLUMNS, TrialRow

TEN = ("009_gelatin_box", "025_mug")


def _write_trials(folder: Path, rows: list[TrialRow]) -> None:
    folder.mkdir(parents=True)
    with (folder / "trials.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(COLUMNS))
        writer.writeheader()
        writer.writerows(r.cells() for r in rows)


def _trials(objects: tuple[str, ...], seed: int, wins: dict[str, int], p90: dict[str, float]):
    """10 poses per object; method m succeeds on the first wins[m] poses of every object."""
    return [
        TrialRow(
            object=oid,
            object_id=oid,
            pose_index=k,
            seed=seed,
            method=m,
            success=int(k < wins[m]),
            reason="" if k < wins[m] else "slipped",
            completion_p90_mm=None if m == "gpd" else p90[m],
        )  # fmt: skip
        for oid in objects
        for k in range(10)
        for m in wins
    ]


def _accuracy_rows(path: Path, per_object: dict[str, float]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        f.write("# bench completion eval rows ...\n")
        fields = ["object_id", "method", "view", "cd_l2_x1000", "completion_p50_mm",
                  "completion_p90_mm", "completion_coverage_5mm"]  # fmt: skip
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        for oid, p90 in per_object.items():
            for view, extra in enumerate((-1.0, 1.0)):  # per-object mean = p90
                writer.writerow(
                    {"object_id": oid, "method": "network", "view": view, "cd_l2_x1000": 1.0,
                     "completion_p50_mm": 1.0, "completion_p90_mm": p90 + extra,
                     "completion_coverage_5mm": 0.5}
                )  # fmt: skip


def test_table_rates_gains_accuracy_groups_and_rank_check(tmp_path: Path) -> None:
    wins = {"gpd": 5, "gpd+good": 8, "gpd+bad": 4}
    p90 = {"gpd+good": 2.0, "gpd+bad": 6.0}
    ycb = (*TEN, "011_banana", "013_apple")
    _write_trials(tmp_path / "runs" / "ten-seed0", _trials(TEN, 0, wins, p90))
    _write_trials(tmp_path / "runs" / "ycb-seed0", _trials(ycb, 0, wins, p90))
    _write_trials(tmp_path / "runs" / "ycb-seed1", _trials(ycb, 1, wins, p90))
    rows = tmp_path / "acc" / "good" / "rows" / "holdout_views__network.csv"
    _accuracy_rows(rows, {"009_gelatin_box": 2.0, "025_mug": 4.0, "011_banana": 9.0})
    entries = [
        Entry("gpd"),
        Entry("gpd+good", "good", learned=True),
        Entry("gpd+bad", "missing", learned=True),
    ]
    table = leaderboard(entries, tmp_path / "acc", tmp_path / "runs", set(TEN))
    assert table.loc["gpd+good", "ten completion_p90_mm"] == pytest.approx(3.0)
    assert table.loc["gpd+good", "other completion_p90_mm"] == pytest.approx(9.0)
    assert math.isnan(table.loc["gpd+bad", "ten completion_p90_mm"])
    assert table.loc["gpd", "ten rate"] == 0.5 and table.loc["gpd+good", "ycb rate"] == 0.8
    assert table.loc["gpd+good", "ten gain"] == pytest.approx(0.3)
    assert table.loc["gpd+good", "ycb pairs"] == 80 and table.loc["gpd+bad", "ycb p90"] == 6.0
    assert table.loc["gpd+bad", "ycb gain_high"] < 0 < table.loc["gpd+good", "ycb gain_low"]
    assert rank_inversions(table) == []
    text = leaderboard_markdown(table, "bench leaderboard table")
    # Ranked by success: good (80% on all YCB), gpd (50%), bad (40%).
    assert text.index("| `gpd+good` |") < text.index("| `gpd` |") < text.index("| `gpd+bad` |")
    # ten: CD, p50, p90, coverage; other: the same; held-out objects: none for this entry.
    assert "| `gpd+good` | 1.00 | 1.00 | 3.00 | 0.500 | 1.00 | 1.00 | 9.00 | 0.500 |  |  |" in text
    assert "+30.0 [" in text and "needs 4 or more learned completers" in text
    # The README's table: the ten's held-out p90 beside success; the same from the CSV.
    summary = leaderboard_summary(table)
    assert summary.startswith("| method | ten held-out views p90 mm | ten success % [95%] |")
    assert "| `gpd+good` | 3.00 | 80.0 [" in summary and "| `gpd+bad` |  | 40.0 [" in summary
    table.to_csv(tmp_path / "leaderboard.csv")
    again = read_leaderboard(tmp_path / "leaderboard.csv")
    assert leaderboard_summary(again) == summary
    assert leaderboard_markdown(again, "bench leaderboard table") == text
    # A worse completer (3x the p90) ranked above the better one by more than its interval.
    flipped = table.copy()
    flipped.loc["gpd+bad", ["ycb rate", "ycb low"]] = [0.99, 0.95]
    assert rank_inversions(flipped) == [("gpd+bad", "gpd+good")]


def test_doc_blocks_rewrite_only_their_body(tmp_path: Path) -> None:
    from benchmark.report.doc_blocks import DocBlockError, read_block, write_block

    page = tmp_path / "page.md"
    page.write_text("# Page\n\n<!-- begin: t -->\nold\n<!-- end: t -->\n\nafter\n")
    assert write_block(page, "t", "| a |\n|---|")
    text = page.read_text()
    assert text == "# Page\n\n<!-- begin: t -->\n| a |\n|---|\n<!-- end: t -->\n\nafter\n"
    assert read_block(text, "t") == "| a |\n|---|\n" and read_block(text, "other") is None
    assert not write_block(page, "other", "x") and page.read_text() == text
    page.write_text("<!-- end: t -->\n<!-- begin: t -->\n")
    with pytest.raises(DocBlockError, match="needs one"):
        write_block(page, "t", "x")


def test_spearman_interval() -> None:
    x = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]
    rho, low, high, n = spearman_interval(x, [-v for v in x])
    assert (rho, low, high, n) == (-1.0, -1.0, -1.0, 8)
    y = [2.0, 1.0, 4.0, 3.0, 6.0, 5.0, 8.0, 7.0]
    rho, low, high, n = spearman_interval(x, y)
    assert rho == pytest.approx(1 - 6 * 8 / (8 * 63))  # 8 swaps of one rank: d^2 = 1 each
    half = 1.959964 * math.sqrt(1.06 / 5)
    assert low == pytest.approx(math.tanh(math.atanh(rho) - half), rel=1e-5)
    assert high == pytest.approx(math.tanh(math.atanh(rho) + half), rel=1e-5)
    assert np.isnan(spearman_interval([1.0, 2.0, np.nan], [1.0, 2.0, 3.0])[0])


def test_paper_tables_means_spread_and_orders(tmp_path: Path) -> None:
    from benchmark.report.paper_tables import Trained, cd_table, order_holds, paper_tables_markdown

    def rows(folder: str, split: str, cd: float) -> None:
        path = tmp_path / folder / "rows" / f"{split}__network.csv"
        path.parent.mkdir(parents=True, exist_ok=True)
        trained = cd / 2  # another frame: another value (equal for the paper's normalisation)
        path.write_text(
            f"# cmd\nobject_id,cd_l2_x1000,cd_l2_x1000_trained_frame\n"
            f"a,{cd - 1},{trained}\na,{cd + 1},{trained}\nb,{cd},{trained}\n"
        )

    for folder, cd in {
        "pointr": 3.0,
        "pointr-s1": 5.0,
        "3dsgrasp-d": 2.0,
        "3dsgrasp-d-s1": 2.0,
    }.items():
        rows(folder, "holdout_views", cd)
    rows("pointr", "holdout_models", 9.0)
    table = cd_table(
        [
            Trained("pointr", ("pointr", "pointr-s1")),
            Trained("3dsgrasp-d", ("3dsgrasp-d", "3dsgrasp-d-s1")),
        ],
        tmp_path,
    )
    assert table.loc["pointr", "seen mean"] == 4.0 and table.loc["pointr", "seen half range"] == 1.0
    assert table.loc["pointr", "unseen seeds"] == 1
    assert table.loc["pointr", "seen trained frame mean"] == 2.0
    assert order_holds(table, ("pointr", "3dsgrasp-d"), "seen") == "holds"  # 4 ± 1 vs 2 ± 0
    assert order_holds(table, ("3dsgrasp-d", "pointr"), "seen").startswith("does not hold")
    assert order_holds(table, ("pointr", "3dsgrasp-d"), "unseen") == "not measured"
    close = table.copy()
    close.loc["3dsgrasp-d", "seen mean"] = 3.5  # 0.5 below A, inside A's spread of 1
    assert order_holds(close, ("pointr", "3dsgrasp-d"), "seen") == (
        "holds in the means; pointr vs 3dsgrasp-d within the seeds' spread"
    )
    text = paper_tables_markdown(table, "bench leaderboard table")
    assert "| `pointr` | 1.15 | 4.00 ± 1.00 | 9.00 | 2.00 ± 0.50 | 4.50 | 2 |" in text


def test_loss_curves_plot_every_log_present(tmp_path: Path) -> None:
    from benchmark.report.paper_tables import save_loss_curves

    log = tmp_path / "log.csv"
    log.write_text("epoch,loss_dense,val_loss_dense\n0,0.05,0.06\n1,0.03,0.04\n")
    out = tmp_path / "curves.png"
    assert save_loss_curves({"a": log, "b": tmp_path / "missing.csv"}, out) == 1
    assert out.stat().st_size > 0


def test_curve_table_says_how_flat_the_held_out_loss_ends(tmp_path: Path) -> None:
    from benchmark.report.paper_tables import curve_markdown, curve_table

    log = tmp_path / "log.csv"
    log.write_text("epoch,loss_dense,val_loss_dense\n0,0.05,0.050\n1,0.03,0.040\n2,0.02,0.038\n")
    curves = curve_table({"net": log, "gone": tmp_path / "missing.csv"})
    assert list(curves.index) == ["net"] and curves.loc["net", "epochs"] == 3
    assert curves.loc["net", "last epoch %"] == pytest.approx(-5.0)
    assert curves.loc["net", "last two epochs %"] == pytest.approx(-24.0)
    assert "| `net` | 3 | 0.0380 | -5.0 | -24.0 |" in "\n".join(curve_markdown(curves))
