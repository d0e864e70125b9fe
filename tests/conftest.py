"""Shared test fixtures: the real assets from ../shared, never mocks."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"

# Defaults that let `pytest` run from a plain checkout next to ../shared; .ci/run sets the same.
os.environ.setdefault("MENAGERIE_ROOT", str(SHARED / "menagerie"))
os.environ.setdefault("YCB_ROOT", str(SHARED / "ycb"))
os.environ.setdefault("MUJOCO_GL", "egl")
# The tests' Ray clusters run their actors at the tests' priority, not Ray's default nice 15:
# beside other jobs (a training) those starve and the time-limit tests' trials expire.
os.environ.setdefault("RAY_worker_niceness", "0")


@pytest.fixture(scope="session")
def ycb_root() -> Path:
    root = Path(os.environ["YCB_ROOT"])
    if not root.is_dir():
        pytest.fail(f"YCB folder {root} not found: set YCB_ROOT to a folder in the official layout")
    return root


@pytest.fixture
def one_torch_thread():
    """Small torch ops on a shared 2-core machine run much faster single-threaded."""
    import torch

    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


def start_run_and_wait_for_a_row(cmd: list[str], cwd: Path, csv_path: Path, timeout_s: float):
    """Popen `cmd` (a `bench run`) and return it once csv_path holds a trial row (or the run
    ended, or timeout_s passed): the moment a kill-and-resume test kills the run."""
    import subprocess
    import time

    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        if csv_path.exists() and csv_path.read_text().count("\n") >= 2:  # header + 1 trial
            break
        time.sleep(0.05)
    return proc


class _NoGraspDetector:
    """A plug-in detector that never finds a grasp: its trial ends `infeasible` right after
    detection (a failure whose video is cheap: no execution)."""

    no_grasp_reason = "this plug-in never finds a grasp"

    def __call__(self, points_world, camera_pos_world):
        return []


def no_grasp_method():
    from benchmark.methods.registry import Method

    return Method("ignored", _NoGraspDetector)


FILMED_METHODS = ("gpd", "nograsp=conftest:no_grasp_method")


@pytest.fixture(scope="session")
def filmed_run(tmp_path_factory) -> Path:
    """`bench run --videos all` of jello pose 0 with gpd (a success) and the no-grasp plug-in
    (a failure), in this process: real physics and rendering, artifacts and videos saved."""
    from benchmark.run.config import RunConfig
    from benchmark.run.runner import run_benchmark

    out = tmp_path_factory.mktemp("filmed")
    config = RunConfig(objects="jello", trials=1, methods=FILMED_METHODS, workers=0, videos="all")
    outcome = run_benchmark(out, config, progress=False)
    assert outcome.n_run == 2 and outcome.n_missing == 0
    return out


class FakeRow(dict):
    """A stand-in for a TrialRow in the scheduling tests: a dict whose keys are also attributes
    (the scheduler reads row.pose_index and row.method)."""

    def __getattr__(self, name: str):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None
