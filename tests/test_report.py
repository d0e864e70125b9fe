"""benchmark.report.tables: the statistics against known values, and the Table IV layout."""

from __future__ import annotations

import pandas as pd
import pytest
from scipy.stats import binomtest

from benchmark.report.tables import (
    mcnemar_exact,
    paired_tests,
    summarize,
    table_iv,
    wilson_interval,
)


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [
        (5, 10, 0.2366, 0.7634),  # textbook value (Newcombe 1998 / Agresti-Coull tables)
        (0, 10, 0.0, 0.2775),  # upper = z^2 / (n + z^2)
        (10, 10, 0.7225, 1.0),
        (8, 10, 0.4902, 0.9433),
        (46, 100, 0.3656, 0.5574),  # by hand: centre 0.46148, half-width 0.09587
    ],
)
def test_wilson_known_values(k: int, n: int, low: float, high: float) -> None:
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=1e-4)
    assert hi == pytest.approx(high, abs=1e-4)


def test_wilson_rejects_impossible_counts() -> None:
    with pytest.raises(ValueError):
        wilson_interval(11, 10)
    assert wilson_interval(0, 0) == (0.0, 1.0)


@pytest.mark.parametrize(
    ("b", "c", "p"),
    [(1, 9, 22 / 1024), (0, 5, 2 / 32), (3, 3, 1.0), (0, 0, 1.0), (2, 12, 0.01293945)],
)
def test_mcnemar_known_values(b: int, c: int, p: float) -> None:
    assert mcnemar_exact(b, c) == pytest.approx(p, rel=1e-6)
    assert mcnemar_exact(c, b) == pytest.approx(p, rel=1e-6)


@pytest.mark.parametrize(("b", "c"), [(4, 11), (7, 8), (0, 13), (20, 35)])
def test_mcnemar_matches_scipy_binomtest(b: int, c: int) -> None:
    expected = binomtest(min(b, c), b + c, 0.5, alternative="two-sided").pvalue
    assert mcnemar_exact(b, c) == pytest.approx(expected, rel=1e-9)


def _trials() -> pd.DataFrame:
    """Two objects x 4 poses; gpd+completion wins on 3 poses, loses on 1; one error row."""
    rows = []
    gpd = {("a", 0): 1, ("a", 1): 0, ("a", 2): 0, ("a", 3): 1, ("b", 0): 0, ("b", 1): 0}
    comp = {("a", 0): 1, ("a", 1): 1, ("a", 2): 1, ("a", 3): 0, ("b", 0): 1, ("b", 1): 0}
    for method, outcome in (("gpd", gpd), ("gpd+completion", comp)):
        for (obj, pose), ok in outcome.items():
            rows.append((obj, pose, method, ok, "" if ok else "missed"))
    rows.append(("b", 2, "gpd", 0, "error"))
    rows.append(("b", 2, "gpd+completion", 1, ""))
    frame = pd.DataFrame(rows, columns=["object_id", "pose_index", "method", "success", "reason"])
    return frame.assign(seed=0)


def test_summary_excludes_errors_and_counts_them() -> None:
    summary = summarize(_trials(), ["gpd", "gpd+completion"], [("a", "A"), ("b", "B")])
    gpd_b = summary[(summary["method"] == "gpd") & (summary["object"] == "B")].iloc[0]
    assert (gpd_b["n"], gpd_b["successes"], gpd_b["errors"]) == (2, 0, 1)
    comp_avg = summary[(summary["method"] == "gpd+completion") & (summary["object"] == "Avg")]
    assert comp_avg.iloc[0]["n"] == 7 and comp_avg.iloc[0]["successes"] == 5


def test_table_iv_layout() -> None:
    summary = summarize(_trials(), ["gpd", "gpd+completion"], [("a", "A"), ("b", "B")])
    table = table_iv(summary)
    assert list(table.index) == ["gpd", "gpd+completion"]
    assert list(table.columns) == ["Avg", "A", "B"]
    assert table.loc["gpd", "A"] == "50%"
    assert table.loc["gpd+completion", "A"] == "75%"
    with_ci = table_iv(summary, with_intervals=True)
    assert with_ci.loc["gpd", "A"].endswith("(2/4)")


def test_paired_test_pairs_by_trial_and_skips_errors() -> None:
    (test,) = paired_tests(_trials(), ["gpd", "gpd+completion"])
    # The error pair (b, 2) is left out; discordant: a1, a2, b0 for completion, a3 for gpd.
    assert (test.n_pairs, test.only_baseline, test.only_method) == (6, 1, 3)
    assert test.p_value == pytest.approx(mcnemar_exact(1, 3))


def test_score_auc_ranks_the_executed_grasps() -> None:
    from benchmark.report.tables import score_auc

    rows = [
        {"method": "m", "reason": "", "success": 1, "grasp_score": 3.0},
        {"method": "m", "reason": "", "success": 1, "grasp_score": 2.0},
        {"method": "m", "reason": "missed", "success": 0, "grasp_score": 1.0},
        {"method": "m", "reason": "infeasible", "success": 0, "grasp_score": ""},
        {"method": "r", "reason": "missed", "success": 0, "grasp_score": 5.0},
        {"method": "r", "reason": "", "success": 1, "grasp_score": 4.0},
    ]
    auc = score_auc(pd.DataFrame(rows), ["m", "r"]).set_index("method")
    assert auc.loc["m", "auc"] == 1.0 and auc.loc["m", "executed"] == 3
    assert auc.loc["r", "auc"] == 0.0
