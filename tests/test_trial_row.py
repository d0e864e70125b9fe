"""The typed trial row (benchmark.results.trials.TrialRow): its fields are trials.csv's columns,
a misspelt column fails loudly, and the cells are written as every committed table has them."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import pytest

from benchmark.results.run_folder import RunError
from benchmark.results.trials import COLUMNS, TIMING_COLUMNS, TrialLog, TrialRow, read_rows
from completion.metrics import ACCURACY_FIELDS

REPO = Path(__file__).resolve().parents[1]


def _row(**columns) -> TrialRow:
    return TrialRow(
        object="jello", object_id="009_gelatin_box", pose_index=1, seed=0, method="gpd", **columns
    )


def test_the_columns_are_those_of_the_committed_tables() -> None:
    with open(REPO / "results" / "benchmark" / "trials.csv", newline="") as f:
        assert tuple(next(csv.reader(f))) == COLUMNS
    i = COLUMNS.index(ACCURACY_FIELDS[0])
    assert COLUMNS[i : i + len(ACCURACY_FIELDS)] == ACCURACY_FIELDS  # SurfaceAccuracy.columns()
    assert tuple(c for c in COLUMNS if c.startswith("t_")) == TIMING_COLUMNS


def test_a_misspelt_or_missing_column_fails_loudly() -> None:
    row = _row()
    with pytest.raises(TypeError):
        row.replace(n_point_partial=5)  # the typo is the point
    with pytest.raises(TypeError):
        TrialRow(object="jello", object_id="009_gelatin_box", pose_index=1, seed=0)  # no method
    with pytest.raises(dataclasses.FrozenInstanceError):
        row.success = 1  # type: ignore[misc]


def test_cells_write_empty_measurements_as_empty_and_floats_exactly() -> None:
    row = _row(reason="perception", message="no\nobject  cloud", grasp_score=0.1, n_grasps=3)
    cells = row.cells()
    assert list(cells) == list(COLUMNS)
    assert cells["grasp_score"] == repr(0.1) and cells["n_grasps"] == "3"
    assert cells["executed_rank"] == "" and cells["t_total_s"] == ""
    assert cells["success"] == "0" and cells["message"] == "no object cloud"
    assert row.key == ("009_gelatin_box", 1, 0, "gpd")
    assert row.to_dict()["executed_rank"] == "" and row.to_dict()["n_grasps"] == 3


def test_the_log_writes_rows_once_and_refuses_other_columns(tmp_path: Path) -> None:
    path = tmp_path / "trials.csv"
    log = TrialLog(path)
    assert log.append(_row(success=1)) and not log.append(_row(success=0))
    log.close()
    (only,) = read_rows(path)
    assert only["success"] == "1" and only["method"] == "gpd"
    other = tmp_path / "other.csv"
    other.write_text(path.read_text().replace("n_points_partial", "num_points_partial"))
    with pytest.raises(
        RunError, match=r"missing \['n_points_partial'\], unknown \['num_points_partial'\]"
    ):
        read_rows(other)
    with pytest.raises(RunError, match="other columns"):
        TrialLog(other)
