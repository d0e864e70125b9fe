"""`bench run --backend ray` on a local Ray cluster (loopback only): the pool rule on Ray actors
with fake trials (a killed actor process costs one trial; artifacts travel with the rows), the same
trials.csv as the local backend, and a resume after the driver is killed. Skipped without Ray
(pip install 'sim3dsgrasp[ray]'; CI installs it)."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import pytest
from conftest import FakeRow, start_run_and_wait_for_a_row

from benchmark.results.trials import TIMING_COLUMNS, read_trials
from benchmark.run.config import RunConfig
from benchmark.run.runner import run_benchmark
from benchmark.run.scheduling import Job

ray = pytest.importorskip("ray")

REPO = Path(__file__).resolve().parents[1]
KEY = ["object_id", "pose_index", "seed", "method"]
DEADLY = {(0, "segv"): signal.SIGSEGV, (1, "kill"): signal.SIGKILL}


def fake_rows_into(out_dir: Path):
    def rows(job: Job, on_stage):
        for pose, name in job.trials():
            if (pose, name) in DEADLY:
                os.kill(os.getpid(), DEADLY[(pose, name)])
            on_stage("detection")
            while (pose, name) == (1, "hang"):
                time.sleep(1.0)
            path = out_dir / "trials" / job.object_id / str(pose) / f"{name}.txt"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(f"{job.object_id} {pose} {name}")
            yield FakeRow(object_id=job.object_id, pose_index=pose, method=name)

    return rows


def lost(job: Job, pose: int, name: str, message: str) -> dict:
    return FakeRow(object_id=job.object_id, pose_index=pose, method=name, lost=message)


def no_setup() -> None:
    pass


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _kill_cluster(temp_dir: str) -> None:
    """SIGKILL the processes of the cluster whose files are in temp_dir, and their children (a
    `ray stop` would stop every Ray cluster of the user on this machine)."""
    roots = []
    for proc in Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and temp_dir.encode() in (proc / "cmdline").read_bytes():
                roots.append(int(proc.name))
        except OSError:
            continue
    children = []
    for root in roots:
        found = subprocess.run(["ps", "-o", "pid=", "--ppid", str(root)], capture_output=True)
        children += [int(pid) for pid in found.stdout.split()]
    for pid in roots + children:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)


@pytest.fixture(scope="module")
def cluster() -> str:
    """The address of a 2-CPU Ray cluster on 127.0.0.1 (`ray start --head`, as the README's)."""
    temp_dir = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: unix socket paths
    port = _free_port()
    # Its workers import this module (the fake trials) and the package from this checkout.
    path = os.pathsep.join([str(REPO), str(REPO / "tests"), os.environ.get("PYTHONPATH", "")])
    cmd = [str(Path(sys.executable).parent / "ray"), "start", "--head", "--port", str(port)]
    cmd += ["--node-ip-address", "127.0.0.1", "--num-cpus", "2", "--temp-dir", temp_dir]
    cmd += ["--include-dashboard", "false", "--disable-usage-stats"]
    env = {**os.environ, "PYTHONPATH": path}
    subprocess.run(cmd, env=env, check=True, capture_output=True, timeout=180)
    yield f"127.0.0.1:{port}"
    _kill_cluster(temp_dir)
    shutil.rmtree(temp_dir, ignore_errors=True)


@pytest.fixture(scope="module")
def connected(cluster: str):
    from benchmark.run.ray_backend import connect

    yield connect(cluster)
    ray.shutdown()  # this process's connection only


def test_a_killed_actor_costs_one_trial_and_artifacts_reach_the_driver(connected, tmp_path):
    from benchmark.run.ray_backend import run_on_ray

    methods = ("gpd", "segv", "kill", "oracle")
    jobs = [Job(o, tuple((pose, methods) for pose in range(2))) for o in ("a", "b")]
    rows: list[dict] = []
    deaths = run_on_ray(connected, jobs, 2, fake_rows_into, rows.append, lost, tmp_path, no_setup)
    keys = [(r["object_id"], r["pose_index"], r["method"]) for r in rows]
    assert len(keys) == len(set(keys)) == 16 and deaths == 4
    errors = {k for k, r in zip(keys, rows, strict=True) if "lost" in r}
    assert errors == {(o, 0, "segv") for o in "ab"} | {(o, 1, "kill") for o in "ab"}
    assert all("Ray " in r["lost"] and "died" in r["lost"] for r in rows if "lost" in r)
    written = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*.txt"))
    assert len(written) == 12 and (tmp_path / "trials/a/1/oracle.txt").read_text() == "a 1 oracle"


def test_an_actor_past_the_time_limit_costs_one_trial(connected, tmp_path) -> None:
    from benchmark.run.ray_backend import run_on_ray

    jobs = [Job(o, tuple((pose, ("gpd", "hang")) for pose in range(2))) for o in "ab"]
    rows: list[dict] = []
    deaths = run_on_ray(
        connected, jobs, 2, fake_rows_into, rows.append, lost, tmp_path, no_setup, 3.0
    )
    keys = [(r["object_id"], r["pose_index"], r["method"]) for r in rows]
    assert len(keys) == len(set(keys)) == 8 and deaths == 2
    errors = {k: r["lost"] for k, r in zip(keys, rows, strict=True) if "lost" in r}
    assert set(errors) == {("a", 1, "hang"), ("b", 1, "hang")}
    assert errors[("a", 1, "hang")].startswith("timed out after 3 s in detection: its worker")


def _stable(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.drop(columns=list(TIMING_COLUMNS)).sort_values(KEY).reset_index(drop=True)


def test_ray_rows_equal_the_local_backend_s(connected, cluster, tmp_path) -> None:
    base = {"objects": "jello", "trials": 2, "methods": ("gpd", "gpd+oracle")}
    run_benchmark(tmp_path / "local", RunConfig(**base, workers=0), progress=False)
    on_ray = RunConfig(**base, workers=2, backend="ray", ray_address=cluster)
    run_benchmark(tmp_path / "ray", on_ray, progress=False)
    here = _stable(read_trials(tmp_path / "local" / "trials.csv"))
    there = _stable(read_trials(tmp_path / "ray" / "trials.csv"))
    pd.testing.assert_frame_equal(here, there)
    for name in ("partial.ply", "gpd+oracle.predicted.ply", "depth.png"):
        for pose in ("0", "1"):
            part = Path("trials", "009_gelatin_box", pose, name)
            remote, local = (tmp_path / run / part for run in ("ray", "local"))
            assert remote.read_bytes() == local.read_bytes()


def test_resume_after_the_driver_is_killed(cluster: str, tmp_path: Path) -> None:
    cmd = [sys.executable, "-m", "benchmark.cli.main", "run", "--objects", "jello", "--trials", "2"]
    cmd += ["--methods", "gpd,gpd+oracle", "--backend", "ray", "--address", cluster]
    cmd += ["--workers", "1", "--out"]
    cmd += [str(tmp_path), "--quiet", "--no-save-artifacts"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    csv_path = tmp_path / "trials.csv"
    proc = start_run_and_wait_for_a_row(cmd, REPO, csv_path, timeout_s=120)
    proc.kill()  # SIGKILL: no clean-up in the driver
    proc.communicate(timeout=60)
    partial = read_trials(csv_path)
    assert 1 <= len(partial) < 4 and not partial.duplicated(KEY).any()
    resumed = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    final = read_trials(csv_path)
    assert len(final) == 4 and not final.duplicated(KEY).any()
    assert (final["reason"] != "error").all(), final["message"].tolist()
