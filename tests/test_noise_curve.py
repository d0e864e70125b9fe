"""The noise curve's table (benchmark/report/noise_curve.py) on a hand-made trials frame."""

from __future__ import annotations

import pandas as pd
import pytest

from benchmark.report.noise_curve import curve_markdown, curve_table, plot_curve


def _trials() -> pd.DataFrame:
    rows = []
    for method, outcomes, p90 in (
        ("gpd+completion", [1, 0, 0, 1], 4.0),
        ("gpd+oracle@3mm", [1, 1, 0, 0], 5.0),
        ("gpd", [1, 0, 1, 0], ""),
        ("gpd+oracle", [1, 1, 1, 0], 0.9),
        ("gpd+oracle-hulls", [1, 1, 1, 1], 2.0),
    ):
        for pose, ok in enumerate(outcomes):
            rows.append(
                {
                    "object_id": "x",
                    "pose_index": pose,
                    "seed": 0,
                    "method": method,
                    "success": ok,
                    "reason": "" if ok else "missed",
                    "grasp_width_m": 0.05 + 0.01 * pose,
                    "completion_p50_mm": p90 and p90 / 2,
                    "completion_p90_mm": p90,
                    "completion_coverage_5mm": p90 and 0.9,
                }
            )
    rows.append({**rows[0], "pose_index": 9, "reason": "error", "success": 0})
    return pd.DataFrame(rows)


def test_curve_orders_oracle_by_noise_then_baseline_then_the_rest(tmp_path) -> None:
    table = curve_table(_trials())
    assert list(table["method"]) == [
        "gpd+oracle",
        "gpd+oracle@3mm",
        "gpd",
        "gpd+completion",
        "gpd+oracle-hulls",
    ]
    assert list(table["oracle_sigma_mm"].iloc[:2]) == [0.0, 3.0]
    row = table.set_index("method").loc["gpd+completion"]
    assert (row["n"], row["successes"], row["missed"]) == (4, 2, 2)  # the error row left out
    assert row["completion_p90_mm"] == pytest.approx(4.0)
    assert row["grasp_width_mm"] == pytest.approx(65.0)  # median of 50, 60, 70, 80 mm
    assert pd.isna(table.set_index("method").loc["gpd", "completion_p90_mm"])
    assert "| gpd+oracle@3mm | 3 | 50% [15-85] (2/4) | 2 | 65.0 | 2.50 | 5.00 | 0.90 |" in (
        curve_markdown(table)
    )
    plot_curve(table, tmp_path / "curve.png")
    assert (tmp_path / "curve.png").stat().st_size > 0
