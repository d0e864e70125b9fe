"""The examples/ plug-ins: each script runs as its README says and gives real trial rows; a
plug-in detector's reason for finding nothing reaches the trial (through the Detector protocol)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from benchmark.methods.pipeline import complete_and_detect
from benchmark.methods.registry import CompletionContext, resolve_method
from benchmark.results.trials import read_trials

REPO = Path(__file__).resolve().parents[1]


def _run_example(name: str, out: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", f"examples.{name}", "--out", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-3000:]


def test_the_completer_example_runs(tmp_path: Path) -> None:
    _run_example("plug_in_completer", tmp_path)
    rows = read_trials(tmp_path / "trials.csv").set_index("method")
    assert set(rows.index) == {"gpd", "extrude"}
    assert (rows["reason"] != "error").all(), rows["message"].tolist()
    extruded = rows.loc["extrude"]
    assert int(extruded["n_points_completed"]) == 4096 + int(extruded["n_points_partial"])
    assert float(extruded["completion_p90_mm"]) > 0


def test_the_detector_example_runs(tmp_path: Path) -> None:
    _run_example("plug_in_detector", tmp_path)
    rows = read_trials(tmp_path / "trials.csv").set_index("method")
    assert set(rows.index) == {"gpd", "topdown"}
    assert (rows["reason"] != "error").all(), rows["message"].tolist()
    assert int(rows.loc["topdown", "n_grasps"]) >= 1


def test_a_plug_in_detector_says_why_it_found_nothing() -> None:
    sys.path.insert(0, str(REPO))
    method = resolve_method("topdown=examples.plug_in_detector:make_method")
    wide = np.random.default_rng(0).uniform([-0.2, -0.2, 0.0], [0.2, 0.2, 0.05], (500, 3))
    context = CompletionContext(np.array([0.0, 0.0, 1.0]), np.random.default_rng(1), None, None)
    found = complete_and_detect(method, method.detector_factory(), wide, context)
    assert found.grasps == []
    assert found.no_grasp_reason == "wider than the gripper opening both ways"
