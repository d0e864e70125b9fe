"""`bench check` (benchmark.results.check): a complete run folder passes, and each kind of damage
CI must catch is named."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from benchmark.cli.main import main
from benchmark.results.check import run_folder_problems
from benchmark.results.run_folder import RunError, artifact_dir


@pytest.fixture
def run_copy(filmed_run: Path, tmp_path: Path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(filmed_run, out)
    return out


def test_a_complete_run_has_no_problems(run_copy: Path, capsys) -> None:
    assert run_folder_problems(run_copy) == []
    assert main(["check", str(run_copy)]) == 0
    assert "all outputs present and parsed" in capsys.readouterr().out


def test_missing_and_duplicated_trials_and_lost_artifacts_are_named(run_copy: Path, capsys) -> None:
    lines = (run_copy / "trials.csv").read_text().splitlines(keepends=True)
    (run_copy / "trials.csv").write_text("".join([*lines, lines[1]]))
    assert "trials.csv has duplicate trials" in run_folder_problems(run_copy)
    (run_copy / "trials.csv").write_text("".join(lines[:-1]))
    problems = run_folder_problems(run_copy)
    assert any("expected" in p for p in problems), problems
    (artifact_dir(run_copy, "009_gelatin_box", 0) / "partial.ply").unlink()
    assert any("artifacts of 009_gelatin_box pose 0" in p for p in run_folder_problems(run_copy))
    assert run_folder_problems(run_copy, artifacts=False) == [
        p for p in problems if "artifacts" not in p
    ]
    assert main(["check", str(run_copy)]) == 1
    assert "bench check: trials.csv has" in capsys.readouterr().err


def test_a_run_without_artifacts_gets_one_line_saying_what_to_do(run_copy: Path) -> None:
    shutil.rmtree(artifact_dir(run_copy, "009_gelatin_box", 0).parent.parent)
    [line] = run_folder_problems(run_copy)
    assert "--no-artifacts" in line
    assert run_folder_problems(run_copy, artifacts=False) == []


def test_an_error_row_and_an_incomplete_status_are_problems(run_copy: Path) -> None:
    text = (run_copy / "trials.csv").read_text().splitlines(keepends=True)
    header = text[0].rstrip("\n").split(",")
    cells = text[1].rstrip("\n").split(",")
    cells[header.index("reason")] = "error"
    (run_copy / "trials.csv").write_text("".join([text[0], ",".join(cells) + "\n", *text[2:]]))
    run_json = (run_copy / "run.json").read_text().replace('"complete"', '"incomplete"')
    (run_copy / "run.json").write_text(run_json)
    problems = run_folder_problems(run_copy)
    assert any(p.startswith("error trial ('009_gelatin_box', 0") for p in problems), problems
    assert "run.json status is 'incomplete', not 'complete'" in problems


def test_a_folder_that_is_not_a_run_is_refused(tmp_path: Path) -> None:
    with pytest.raises(RunError, match="not a `bench run` folder"):
        run_folder_problems(tmp_path)
