"""`bench completion generate|train|eval` and the scripts that wrap the same functions: help, bad
input (exit code 2 with a message), and one tiny real run through all three on the real assets."""

from __future__ import annotations

import csv
import json

import pytest

from benchmark.cli.main import main
from completion.completer import NetworkCompleter

pytestmark = pytest.mark.usefixtures("one_torch_thread")

TRAIN_FLAGS = ["--config", "small", "--variant", "D", "--epochs", "1", "--batch-size", "1"]
TRAIN_FLAGS += ["--seed", "0", "--threads", "1"]
GEN_FLAGS = ["--views-per-object", "1", "--holdout-views", "0", "--holdout-model-views", "0"]
GEN_FLAGS += ["--seed", "1000"]


def test_help_lists_the_three_steps(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["completion", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for step in ("generate", "train", "eval"):
        assert step in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["train", "--data", "{tmp}", "--out", "{tmp}/run", *TRAIN_FLAGS], "manifest.json"),
        (["eval", "rows", "--data", "{tmp}", "--methods", "none", "--out", "{tmp}"], "split"),
        (["eval", "rows", "--data", "{tmp}", "--methods", "none,magic", "--out", "{tmp}"], "magic"),
        (["eval", "rows", "--data", "{tmp}", "--methods", "network", "--out", "{tmp}"], "--export"),
        (["eval", "table", "--out", "{tmp}"], "rows step first"),
        (["generate", *GEN_FLAGS, "--splits", "tran"], "unknown splits"),
        (["generate", *GEN_FLAGS, "--objects", "no_such_thing"], "no_such_thing"),
        (["generate", *GEN_FLAGS[:-1], "0"], "is a benchmark seed"),
        (
            ["train", "--data", "{tmp}", "--out", "{tmp}/r", *TRAIN_FLAGS, "--init-weights", "x"],
            "x",
        ),
    ],
)
def test_bad_input_exits_2_with_a_message(tmp_path, capsys, argv, message) -> None:
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(["completion", *argv]) == 2
    assert message in capsys.readouterr().err


def test_argparse_rejects_unknown_config_and_bad_counts(tmp_path, capsys) -> None:
    flags = [f if f != "small" else "huge" for f in TRAIN_FLAGS]
    with pytest.raises(SystemExit) as exc:
        main(["completion", "train", "--data", str(tmp_path), "--out", str(tmp_path), *flags])
    assert exc.value.code == 2 and "invalid choice: 'huge'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(
            ["completion", "train", "--data", str(tmp_path), "--out", str(tmp_path)]
            + [f if f != "1" else "0" for f in TRAIN_FLAGS]
        )
    assert exc.value.code == 2 and "must be 1 or more" in capsys.readouterr().err


def test_eval_table_without_rows_is_a_one_line_error(tmp_path, capsys) -> None:
    assert main(["completion", "eval", "table", "--out", str(tmp_path)]) == 2
    assert "rows step first" in capsys.readouterr().err


def test_generate_train_eval_tiny_run(tmp_path, capsys) -> None:
    data, run, ckpt, res = (tmp_path / n for n in ("data", "run", "ckpt", "res"))
    gen = ["--views-per-object", "1", "--holdout-views", "1", "--holdout-model-views", "1"]
    gen += ["--seed", "1003", "--objects", "009_gelatin_box,011_banana", "--out", str(data)]
    assert main(["completion", "generate", *gen]) == 0
    manifest = json.loads((data / "manifest.json").read_text())
    assert {s: manifest["splits"][s]["count"] for s in manifest["splits"]} == {
        "train": 1,
        "holdout_views": 1,
        "holdout_models": 1,
    }
    assert "completion views" in capsys.readouterr().err  # the progress bar

    train = ["--data", str(data / "train"), "--out", str(run), *TRAIN_FLAGS]
    assert main(["completion", "train", *train, "--export", str(ckpt)]) == 0
    with (run / "log.csv").open() as f:
        assert [int(r["epoch"]) for r in csv.DictReader(f)] == [0]
    completer = NetworkCompleter.from_checkpoint(ckpt / "model.pt")
    assert completer.model.cfg.width == 128  # the small config

    rows = [
        "--data",
        str(data),
        "--methods",
        "none,network",
        "--checkpoint",
        str(ckpt / "model.pt"),
    ]
    assert main(["completion", "eval", "rows", *rows, "--out", str(res)]) == 0
    assert main(["completion", "eval", "table", "--out", str(res)]) == 0
    table = (res / "table.md").read_text()
    assert "| network |" in table and "| none |" in table
    assert "011_banana" in table and "009_gelatin_box" in table
    with (res / "rows" / "holdout_models__network.csv").open() as f:
        assert f.readline().startswith("# ")  # the command that made the rows
        (row,) = list(csv.DictReader(f))
    assert row["object_id"] == "011_banana" and float(row["cd_l2_x1000"]) > 0
    assert (res / "table.csv").is_file()


@pytest.mark.parametrize(("device", "message"), [("warp9", "--device 'warp9'"), ("cuda", "CUDA")])
def test_train_refuses_a_device_it_cannot_use(tmp_path, capsys, device, message) -> None:
    import torch

    if device == "cuda" and torch.cuda.is_available():
        pytest.skip("this machine has a CUDA GPU")
    (tmp_path / "manifest.json").write_text("{}")
    argv = ["train", "--data", str(tmp_path), "--out", str(tmp_path / "run"), *TRAIN_FLAGS]
    assert main(["completion", *argv, "--device", device]) == 2
    assert message in capsys.readouterr().err
