"""trials.csv: one typed row per trial (TrialRow, whose fields are the columns), its append-only
writer (TrialLog) and its readers.

Empty cells are measurements a trial did not reach (a perception failure has no grasp, a method
without a completer no completion accuracy): None in a TrialRow, "" in the file.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import os
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmark.results.run_folder import RunError

TrialKey = tuple[str, int, int, str]  # (object_id, pose_index, seed, method)


def one_line(text: str) -> str:
    """A message as one CSV line: each run of whitespace, newlines included, becomes a space."""
    return " ".join(str(text).split())


@dataclass(frozen=True, kw_only=True)
class TrialRow:
    """One trial: its identity, outcome, executed grasp (world frame, m; quaternion w, x, y, z),
    cloud sizes, completion accuracy (completion.metrics.ACCURACY_FIELDS), segmentation IoU and
    seconds per stage. `dataclasses.replace(row, name=...)` with a name that is not a column
    raises, so a misspelt column cannot become a silently empty one."""

    object: str
    object_id: str
    pose_index: int
    seed: int
    method: str
    success: int = 0
    reason: str = ""
    executed_rank: int | None = None
    n_grasps: int | None = None
    n_infeasible: int | None = None
    grasp_x_m: float | None = None
    grasp_y_m: float | None = None
    grasp_z_m: float | None = None
    grasp_qw: float | None = None
    grasp_qx: float | None = None
    grasp_qy: float | None = None
    grasp_qz: float | None = None
    grasp_width_m: float | None = None
    grasp_score: float | None = None
    lift_height_m: float | None = None
    n_points_partial: int | None = None
    n_points_completed: int | None = None
    completion_p50_mm: float | None = None
    completion_p90_mm: float | None = None
    completion_coverage_5mm: float | None = None
    segmentation_iou: float | None = None
    t_settle_s: float | None = None
    t_perception_s: float | None = None
    t_completion_s: float | None = None
    t_detection_s: float | None = None
    t_execution_s: float | None = None
    t_total_s: float | None = None
    message: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "message", one_line(self.message))

    @property
    def key(self) -> TrialKey:
        return (self.object_id, int(self.pose_index), int(self.seed), self.method)

    def cells(self) -> dict[str, str]:
        """The row as trials.csv writes it: column -> text."""
        return {c: _cell(getattr(self, c)) for c in COLUMNS}

    def to_dict(self) -> dict[str, Any]:
        """column -> value ("" where not measured), for a trial's JSON artifact."""
        return {c: "" if getattr(self, c) is None else getattr(self, c) for c in COLUMNS}

    def replace(self, **columns: Any) -> TrialRow:
        return dataclasses.replace(self, **columns)


COLUMNS: tuple[str, ...] = tuple(f.name for f in fields(TrialRow))
KEY_COLUMNS = ("object_id", "pose_index", "seed", "method")
TIMING_COLUMNS = tuple(c for c in COLUMNS if c.startswith("t_"))


def trial_key(cells: Mapping[str, Any]) -> TrialKey:
    """The key of a row read from trials.csv (column -> text)."""
    return (
        str(cells["object_id"]),
        int(cells["pose_index"]),
        int(cells["seed"]),
        str(cells["method"]),
    )


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float | np.floating):
        return repr(float(value))
    return str(value)


def _check_header(path: Path, names: list[str]) -> None:
    if tuple(names) != COLUMNS:
        missing = [c for c in COLUMNS if c not in names]
        unknown = [c for c in names if c not in COLUMNS]
        raise RunError(
            f"{path} has other columns than this version writes (missing {missing}, unknown "
            f"{unknown}): use a new --out folder, or the version that made it"
        )


class TrialLog:
    """Append-only trials.csv: each row is one os.write of a complete line, then fsync."""

    def __init__(self, path: Path) -> None:
        self.path = path
        header = ",".join(COLUMNS) + "\n"
        if path.exists() and path.stat().st_size > 0:
            self._drop_partial_tail()
            first = path.read_text().split("\n", 1)[0]
            _check_header(path, next(csv.reader([first])))
        self._fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        if os.fstat(self._fd).st_size == 0:
            self._write(header)
        self.done: set[TrialKey] = {trial_key(r) for r in read_rows(path)}

    def _drop_partial_tail(self) -> None:
        data = self.path.read_bytes()
        if not data.endswith(b"\n"):
            # A line cut by a crash mid-write is not a trial; it is redone.
            with open(self.path, "r+b") as f:
                f.truncate(data.rfind(b"\n") + 1)

    def _write(self, text: str) -> None:
        os.write(self._fd, text.encode("utf-8"))
        os.fsync(self._fd)

    def append(self, row: TrialRow) -> bool:
        """Write a row unless its trial is already there; True when written."""
        if row.key in self.done:
            return False
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerow(row.cells().values())
        self._write(buffer.getvalue())
        self.done.add(row.key)
        return True

    def close(self) -> None:
        os.close(self._fd)


def drop_trials(path: Path, keys: set[TrialKey]) -> int:
    """Remove the rows of `keys` from trials.csv so that a run redoes those trials (--retry-errors);
    every other line is kept byte for byte. The file is replaced atomically (a crash leaves the
    old or the new one, and a dropped trial is missing, which a rerun redoes). Returns the number
    of rows removed."""
    if not keys or not path.is_file():
        return 0
    lines = path.read_bytes().decode("utf-8").splitlines(keepends=True)
    header, body = lines[:1], [line for line in lines[1:] if line.endswith("\n")]
    names = next(csv.reader(header))
    kept = [
        line
        for line in body
        if trial_key(dict(zip(names, next(csv.reader([line])), strict=True))) not in keys
    ]
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8", newline="") as f:
        f.writelines(header + kept)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return len(body) - len(kept)


def error_trials(path: Path) -> set[TrialKey]:
    """The trials whose rows in trials.csv are `error` (none when there is no file)."""
    if not path.is_file():
        return set()
    return {trial_key(r) for r in read_rows(path) if r["reason"] == "error"}


def read_rows(path: Path) -> list[dict[str, str]]:
    """trials.csv as column -> text dicts; a file with other columns is refused."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        _check_header(path, list(reader.fieldnames or []))
        return list(reader)


def read_trials(path: Path) -> pd.DataFrame:
    """trials.csv as a DataFrame (strings kept as strings, empty cells as "")."""
    frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    for column in ("pose_index", "seed", "success"):
        frame[column] = frame[column].astype(int)
    return frame
