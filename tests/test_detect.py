"""`bench detect` and benchmark.run.detect: the benchmark's own detection, on a simulated view or
on a user's cloud file."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from benchmark.cli.main import main
from benchmark.methods import registry as methods
from benchmark.methods.pipeline import snapshot_cloud
from benchmark.methods.registry import (
    ORACLE_OBSERVED,
    ORACLE_PREDICTED,
    MethodError,
    detector_config,
    resolve_method,
)
from benchmark.results.run_folder import artifact_dir, safe_name
from benchmark.run.detect import CloudFileError, detect_on_view, read_cloud
from benchmark.run.trial import TrialRunner
from benchmark.sim.objects import resolve_and_build
from benchmark.sim.scene import SceneConfig
from benchmark.sim.world import World
from grasping.detector import GPDDetector

TABLE_Z = SceneConfig().table_top_z


def no_grasp_plugin() -> tuple[None, object]:
    """A plug-in method (module:factory) whose detector is no GPDDetector and finds nothing."""
    return None, lambda points_world, camera_pos_world: []


@pytest.fixture(scope="module")
def jello(ycb_root):
    return resolve_and_build("jello")[1]


def _detect(args: list[str]) -> int:
    return main(["detect", *args])


def test_bench_detect_writes_grasps_json_and_png(tmp_path, ycb_root):
    out = tmp_path / "det"
    assert (
        _detect(["--object", "jello", "--pose", "0", "--scorer", "antipodal", "--out", str(out)])
        == 0
    )
    result = json.loads((out / "grasps.json").read_text())
    assert {"grasps", "diagnostics", "timings"} <= set(result)
    assert result["method"] == "gpd" and result["config"]["table_z"] == TABLE_Z
    scores = [g["score"] for g in result["grasps"]]
    assert 1 <= len(scores) <= 5 and scores == sorted(scores, reverse=True)
    assert [g["rank"] for g in result["grasps"]] == list(range(len(scores)))
    assert result["diagnostics"]["kept"] >= len(scores)
    assert (out / "grasps.png").stat().st_size > 10_000


def test_cnn_on_the_oracle_cloud_uses_the_shipped_classifier(jello):
    cfg = dataclasses.replace(detector_config(), scorer="cnn", num_samples=40)
    oracle = dataclasses.replace(
        resolve_method("gpd+oracle"), detector_factory=lambda: GPDDetector(cfg)
    )
    a = detect_on_view(jello, 1, seed=3, method=oracle)
    b = detect_on_view(jello, 1, seed=3, method=oracle)
    assert a["grasps"] and a["grasps"] == b["grasps"]
    assert all(g["source"] == "gpd-cnn" for g in a["grasps"])
    assert a["n_points_detected"] == ORACLE_PREDICTED + ORACLE_OBSERVED


def test_detect_ranks_the_grasps_of_the_benchmark_trial(tmp_path, jello, one_torch_thread):
    name, pose, seed = "gpd+oracle", 1, 2
    runner = TrialRunner(jello, [resolve_method(name)], run_dir=tmp_path)
    try:
        (row,) = runner.run_pose(pose, seed, [name])
    finally:
        runner.close()
    saved = artifact_dir(tmp_path, jello.spec.id, pose) / f"{safe_name(name)}.json"
    trial_grasps = json.loads(saved.read_text())["grasps"]
    assert row.reason != "error" and trial_grasps
    result = detect_on_view(jello, pose, seed, name)
    assert result["grasps"] == trial_grasps
    assert result["n_points_detected"] == row.n_points_completed
    assert result["config"]["table_z"] == TABLE_Z  # the benchmark's table-plane filter


def _write_ascii_ply(path: Path, points: np.ndarray) -> None:
    """Doubles at full precision (repr), so the file holds exactly `points`."""
    header = (
        f"ply\nformat ascii 1.0\nelement vertex {len(points)}\n"
        "property double x\nproperty double y\nproperty double z\nend_header\n"
    )
    rows = "".join(" ".join(repr(float(v)) for v in p) + "\n" for p in points)
    path.write_text(header + rows)


@pytest.fixture(scope="module")
def snapshot(jello):
    with World(jello) as world:
        return snapshot_cloud(world.snapshot(0, 0))


def test_a_cloud_file_gives_the_grasps_of_the_simulated_view(
    tmp_path, jello, snapshot, one_torch_thread, capsys
):
    points, camera = snapshot
    ply = tmp_path / "jello.ply"
    _write_ascii_ply(ply, points)
    out = tmp_path / "cloud"
    camera_flag = "--camera=" + ",".join(repr(float(v)) for v in camera)
    code = _detect(["--cloud", str(ply), camera_flag, "--table-z", str(TABLE_Z), "--out", str(out)])
    assert code == 0 and "warning" not in capsys.readouterr().err
    from_file = json.loads((out / "grasps.json").read_text())
    assert from_file["grasps"] == detect_on_view(jello, 0, 0, "gpd")["grasps"]
    assert from_file["n_points_detected"] == len(points) and (out / "grasps.png").is_file()


def test_read_cloud_reads_binary_ply_npy_and_xyz(tmp_path, snapshot):
    points = snapshot[0][:500]
    header = (
        f"ply\nformat binary_little_endian 1.0\nelement vertex {len(points)}\n"
        "property double x\nproperty double y\nproperty double z\nend_header\n"
    )
    (tmp_path / "b.ply").write_bytes(header.encode() + points.astype("<f8").tobytes())
    np.save(tmp_path / "c.npy", np.column_stack([points, np.ones(len(points))]))  # x y z extra
    with_nan = np.vstack([points, [np.nan, 0.0, 0.0]])
    np.savetxt(tmp_path / "d.xyz", with_nan, fmt="%.17g")
    for name in ("b.ply", "c.npy", "d.xyz"):
        np.testing.assert_array_equal(read_cloud(tmp_path / name), points)


def test_without_table_height_the_filter_is_off_with_a_warning(tmp_path, snapshot, capsys):
    ply = tmp_path / "jello.ply"
    _write_ascii_ply(ply, snapshot[0])
    camera = "--camera=" + ",".join(str(v) for v in snapshot[1])
    out = tmp_path / "x"
    assert _detect(["--cloud", str(ply), camera, "--scorer", "antipodal", "--out", str(out)]) == 0
    assert "warning: no table height" in capsys.readouterr().err
    assert json.loads((out / "grasps.json").read_text())["config"]["table_z"] is None


@pytest.mark.parametrize(
    ("method", "needs"), [("gpd+oracle", "true surface"), ("gpd+completion+carve", "depth image")]
)
def test_methods_that_need_the_simulator_refuse_a_cloud_file(
    tmp_path, snapshot, capsys, method, needs
):
    ply = tmp_path / "jello.ply"
    _write_ascii_ply(ply, snapshot[0])
    camera = "--camera=" + ",".join(str(v) for v in snapshot[1])
    code = _detect(["--cloud", str(ply), camera, "--method", method, "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert code == 2 and needs in err and "only the simulator" in err
    assert err.count("\n") == 1 and not (tmp_path / "x").exists()


def test_a_plugin_method_runs_and_its_detector_keeps_its_own_settings(tmp_path, snapshot, capsys):
    ply = tmp_path / "jello.ply"
    _write_ascii_ply(ply, snapshot[0][:100])
    camera = "--camera=" + ",".join(str(v) for v in snapshot[1])
    plugin = f"--method=mine={__name__}:no_grasp_plugin"
    out = tmp_path / "x"
    assert _detect(["--cloud", str(ply), camera, plugin, "--out", str(out)]) == 1
    result = json.loads((out / "grasps.json").read_text())
    assert result["method"] == "mine" and result["grasps"] == [] and result["config"] is None
    code = _detect(["--cloud", str(ply), camera, plugin, "--table-z", "0", "--out", str(out)])
    assert code == 2 and "not a GPDDetector" in capsys.readouterr().err


def test_complete_without_checkpoint_says_what_to_do(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(methods, "COMPLETION_CHECKPOINT", Path(tmp_path / "none" / "model.pt"))
    code = _detect(
        [
            "--object",
            "jello",
            "--pose",
            "0",
            "--method",
            "gpd+completion",
            "--out",
            str(tmp_path / "x"),
        ]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert "checkpoint" in err and "bench completion train" in err
    assert not (tmp_path / "x").exists()


def test_unknown_method_is_rejected():
    with pytest.raises(MethodError, match="known: gpd"):
        detect_on_view(None, 0, method="mesh")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--object", "jello"], "needs --object and --pose"),
        (["--object", "jello", "--pose", "0", "--camera=0,0,1"], "give --cloud too"),
        (["--cloud", "c.ply", "--object", "jello"], "not both"),
        (["--cloud", "partial"], "--method gpd"),
        (["--cloud", "c.ply"], "--cloud needs --camera"),
        (["--cloud", "c.ply", "--camera", "1,2"], "X,Y,Z"),
        (["--cloud", "missing.ply", "--camera", "0,0,1"], "no such file"),
        (["--cloud", "garbage.ply", "--camera", "0,0,1"], "cannot read it"),
        (["--cloud", "c.pcd", "--camera", "0,0,1"], "unknown cloud format"),
        (["--cloud", "empty.xyz", "--camera", "0,0,1"], "has no points"),
        (["--object", "jello", "--pose", "0", "--method", "nope"], "unknown method"),
        # The units rule of objects.csv meshes (assets.ycb.user_table.not_in_meters).
        (["--cloud", "mm.xyz", "--camera=0,0,1"], "is 90 units long, outside 0.01..1 m: export"),
        (
            ["--cloud", "tiny.xyz", "--camera=0,0,1", "--method", "gpd+completion"],
            "tiny.xyz (10 points): completion needs at least 64",
        ),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys, args, says):
    monkeypatch.chdir(tmp_path)
    Path("garbage.ply").write_text("not a cloud\n")
    Path("empty.xyz").write_text("")
    Path("c.pcd").write_text("")
    Path("tiny.xyz").write_text("\n".join(f"{0.01 * i} 0 0.5" for i in range(10)))
    Path("mm.xyz").write_text("\n".join(f"{10 * i} 0 500" for i in range(10)))  # tiny.xyz in mm
    assert _detect([*args, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1, err
    assert not (tmp_path / "x").exists()


def test_read_cloud_rejects_a_flat_array(tmp_path):
    np.save(tmp_path / "flat.npy", np.zeros(6))
    with pytest.raises(CloudFileError, match="x y z"):
        read_cloud(tmp_path / "flat.npy")
