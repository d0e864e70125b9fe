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
