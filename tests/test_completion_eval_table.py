"""completion.eval_job.write_table on hand-made rows files: the tables' numbers, cells and order."""

import csv
import math

from completion.eval_columns import METRICS
from completion.eval_job import write_table


def _write_rows(out, split, method, command, rows) -> None:
    """rows: (object_id, L2 CD x1000 of each view); the other metrics are 0.5, p50 missing."""
    (out / "rows").mkdir(exist_ok=True)
    with (out / "rows" / f"{split}__{method}.csv").open("w", newline="") as f:
        f.write(f"# {command}\n")
        writer = csv.DictWriter(f, fieldnames=["object_id", "method", "view", *METRICS])
        writer.writeheader()
        for obj, cds in rows:
            for view, cd in enumerate(cds):
                metrics = {m: 0.5 for m in METRICS} | {"cd_l2_x1000": cd}
                writer.writerow(
                    {"object_id": obj, "method": method, "view": view, **metrics}
                    | {"completion_p50_mm": math.nan}
                )


def test_table_from_two_splits_with_a_missing_object(tmp_path) -> None:
    _write_rows(tmp_path, "holdout_views", "none", "rows A", [("b_obj", [10, 30]), ("a_obj", [4])])
    _write_rows(tmp_path, "holdout_views", "network", "rows B", [("a_obj", [1, 3])])
    _write_rows(tmp_path, "holdout_models", "none", "rows A", [("c_obj", [2])])
    _write_rows(tmp_path, "holdout_models", "network", "rows B", [("c_obj", [5])])
    assert write_table(tmp_path, "table step") == tmp_path / "table.md"
    lines = (tmp_path / "table.md").read_text().splitlines()
    at = lines.index("Commands:")
    assert lines[at + 2 : at + 6] == ["    rows B", "    rows A", "    table step", ""]
    assert lines[at + 6].startswith("| Method | seen (holdout views) L2 CD x1000 | ")
    assert lines[at + 7] == "|---|" + "---|" * 12
    # Mean over objects of the per-object means: none (20 + 4) / 2; network has a_obj only.
    assert lines[at + 8 : at + 10] == [
        "| none | 12.00 | 0.50 | 0.500 | - | 0.50 | 0.500 "
        "| 2.00 | 0.50 | 0.500 | - | 0.50 | 0.500 |",
        "| network | 2.00 | 0.50 | 0.500 | - | 0.50 | 0.500 "
        "| 5.00 | 0.50 | 0.500 | - | 0.50 | 0.500 |",
    ]
    assert (
        "Median over objects of the per-object mean L2 CD x1000 (robust to a few failures): "
        "seen (holdout views): none 12.00, network 2.00; "
        "unseen (holdout models): none 2.00, network 5.00"
    ) in lines
    assert "- seen (holdout views): network 2.00 vs none 12.00 (+83.3% better)" in lines
    assert "- unseen (holdout models): network 5.00 vs none 2.00 (-150.0% WORSE)" in lines
    at = lines.index(
        "## Per object, seen (holdout views) (2 objects), L2 CD x1000 / F@0.01 / p90 mm / "
        "coverage@5mm"
    )
    assert lines[at + 2 : at + 6] == [
        "| Object | views | none | network |",
        "|---|---|---|---|",
        "| a_obj | 1 | 4.00 / 0.500 / 0.50 / 0.500 | 2.00 / 0.500 / 0.50 / 0.500 |",
        "| b_obj | 2 | 20.00 / 0.500 / 0.50 / 0.500 | - |",
    ]
    assert lines[-1].startswith("| c_obj | 1 | 2.00 / ")

    with (tmp_path / "table.csv").open() as f:
        assert [f.readline(), f.readline()] == ["# rows B\n", "# rows A\n"]
        rows = list(csv.DictReader(f))
    assert [(r["split"], r["object_id"], r["method"]) for r in rows] == [
        ("holdout_views", "a_obj", "none"),
        ("holdout_views", "a_obj", "network"),
        ("holdout_views", "b_obj", "none"),
        ("holdout_views", "MEAN", "none"),
        ("holdout_views", "MEAN", "network"),
        ("holdout_models", "c_obj", "none"),
        ("holdout_models", "c_obj", "network"),
        ("holdout_models", "MEAN", "none"),
        ("holdout_models", "MEAN", "network"),
    ]
    assert rows[3]["cd_l2_x1000"] == "12.0" and rows[3]["n_objects"] == "2.0"
    assert rows[3]["cd_l2_x1000_median"] == "12.0" and rows[0]["n_views"] == "1.0"
