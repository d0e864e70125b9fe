"""`bench` from the outside: outputs, and the error paths a user hits first."""

from __future__ import annotations

import json

import pytest

from benchmark.cli.main import build_parser, main


def test_objects_lists_catalogue(capsys) -> None:
    assert main(["objects"]) == 0
    out = capsys.readouterr().out
    for name in ("001_chips_can", "drill_box", "pitcher_with_lid", "025_mug"):
        assert name in out


def test_scene_writes_summary(tmp_path, capsys) -> None:
    assert main(["scene", "--object", "mustard", "--pose", "1", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in ("object", "pose_index", "num_object_points", "segmentation_iou", "timings_s"):
        assert key in summary
    assert summary["pose_index"] == 1
    assert summary["num_object_points"] > 500
    assert summary["timings_s"]["render_depth"] > 0


def test_unknown_object_lists_valid_names(tmp_path, capsys) -> None:
    code = main(["scene", "--object", "teapot", "--pose", "0", "--out", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err
    assert "teapot" in err and "mustard" in err and "pringles" in err


def test_missing_ycb_folder_says_how_to_get_it(tmp_path, capsys) -> None:
    missing = tmp_path / "no_ycb_here"
    code = main(["objects", "--ycb-root", str(missing)])
    assert code == 2
    err = capsys.readouterr().err
    assert str(missing) in err and "YCB_ROOT" in err and "bench assets fetch" in err


def test_bad_pose_is_a_usage_error(tmp_path) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["scene", "--object", "mustard", "--pose", "x", "--out", str(tmp_path)])
    assert exc.value.code == 2


def test_negative_pose_is_rejected(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["scene", "--object", "mustard", "--pose", "-1", "--out", str(tmp_path)])
    assert exc.value.code == 2
    assert "--pose" in capsys.readouterr().err


def test_grasp_takes_the_scripted_grasps_under_their_old_name_too() -> None:
    for flag, expected in ((), "scripted"), (("--grasp", "oracle"), "oracle"):
        args = build_parser().parse_args(
            ["grasp", "--object", "jello", "--pose", "0", "--out", "o", *flag]
        )
        assert args.grasp == expected


def test_grasp_scripted_writes_result_and_frames(tmp_path, capsys) -> None:
    assert main(["grasp", "--object", "jello", "--pose", "0", "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "result.json").read_text())
    for key in ("success", "reason", "lift_height_m", "timings_s"):
        assert key in result
    assert result["success"] is True
    assert result["lift_height_m"] > 0.1
    assert (tmp_path / "frames.png").stat().st_size > 10_000
