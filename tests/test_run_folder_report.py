"""A run folder's reports cover every method whose rows it holds, and run.json records the command
as typed. Two tiny invocations into one folder (jello, one pose, a detector that finds nothing, so
no execution runs), each with another method."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from benchmark.results.run_json import command_as_typed
from benchmark.run.config import RunConfig
from benchmark.run.runner import run_benchmark
from grasping.grasp import Grasp


class _NoGrasp:
    no_grasp_reason = "this detector never finds a grasp"

    def __call__(self, points_world: np.ndarray, camera_pos_world: np.ndarray) -> list[Grasp]:
        return []


def no_grasp() -> tuple[None, _NoGrasp]:
    return None, _NoGrasp()


def _invoke(out: Path, name: str) -> None:
    spec = f"{name}={__name__}:no_grasp"
    config = RunConfig(objects="jello", trials=1, methods=(spec,), workers=0)
    argv = ["/some/venv/bin/bench", "run", "--methods", spec, "--out", str(out)]
    run_benchmark(out, config, progress=False, argv=argv)


def test_a_partial_rerun_keeps_every_method_in_the_reports(tmp_path: Path) -> None:
    _invoke(tmp_path, "first")
    _invoke(tmp_path, "second")  # this invocation asks for `second` only
    summary = pd.read_csv(tmp_path / "summary.csv")
    assert set(summary["method"]) == {"first", "second"}
    assert set(summary["object"]) == {"Avg", "jello"}
    markdown = (tmp_path / "summary.md").read_text()
    html = (tmp_path / "report.html").read_text()
    timing = (tmp_path / "timing.md").read_text()
    for text in (markdown, html, timing):
        assert "first" in text and "second" in text
    command = json.loads((tmp_path / "run.json").read_text())["command"]
    assert command[:2] == ["bench", "run"]


def test_the_command_names_the_program_not_its_path(tmp_path: Path, monkeypatch) -> None:
    assert command_as_typed(["/x/.venv/bin/bench", "run", "--out", "/tmp/r"]) == [
        "bench",
        "run",
        "--out",
        "/tmp/r",
    ]
    script = tmp_path / "scripts" / "job.py"
    monkeypatch.chdir(tmp_path)
    assert command_as_typed([str(script), "--n", "2"]) == ["python", "scripts/job.py", "--n", "2"]
    assert command_as_typed(["/elsewhere/job.py"]) == ["python", "/elsewhere/job.py"]
    assert command_as_typed([]) == []
