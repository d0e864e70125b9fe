"""`bench detect` and benchmark.detect_job."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmark import detect_job
from benchmark.capture import resolve_and_build
from benchmark.cli import main
from benchmark.methods import ORACLE_OBSERVED, ORACLE_PREDICTED
from grasping.detector import DetectorConfig


def test_bench_detect_writes_grasps_json_and_png(tmp_path, ycb_root):
    out = tmp_path / "det"
    assert (
        main(
            [
                "detect",
                "--object",
                "jello",
                "--pose",
                "0",
                "--scorer",
                "antipodal",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    result = json.loads((out / "grasps.json").read_text())
    assert {"grasps", "diagnostics", "timings"} <= set(result)
    scores = [g["score"] for g in result["grasps"]]
    assert 1 <= len(scores) <= 5 and scores == sorted(scores, reverse=True)
    assert [g["rank"] for g in result["grasps"]] == list(range(len(scores)))
    assert result["diagnostics"]["kept"] >= len(scores)
    assert (out / "grasps.png").stat().st_size > 10_000


def test_cnn_on_the_oracle_cloud_uses_the_shipped_classifier(tmp_path, ycb_root):
    _, built = resolve_and_build("jello")
    cfg = DetectorConfig(scorer="cnn", num_samples=40)
    a = detect_job.run_detect_job(built, 1, seed=3, cloud="oracle", config=cfg)
    b = detect_job.run_detect_job(built, 1, seed=3, cloud="oracle", config=cfg)
    assert a["grasps"] and a["grasps"] == b["grasps"]
    assert all(g["source"] == "gpd-cnn" for g in a["grasps"])
    assert a["num_points"] == ORACLE_PREDICTED + ORACLE_OBSERVED


def test_complete_without_checkpoint_says_what_to_do(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(detect_job, "COMPLETION_CHECKPOINT", Path(tmp_path / "none" / "model.pt"))
    code = main(
        [
            "detect",
            "--object",
            "jello",
            "--pose",
            "0",
            "--cloud",
            "complete",
            "--out",
            str(tmp_path / "x"),
        ]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert "checkpoint" in err and "bench completion train" in err
    assert not (tmp_path / "x").exists()


def test_unknown_cloud_is_rejected():
    with pytest.raises(ValueError, match="partial"):
        detect_job.run_detect_job(None, 0, cloud="mesh")  # type: ignore[arg-type]
