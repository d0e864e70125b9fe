"""The leaderboard's architectures (PCN, FoldingNet beside 3DSGrasp): sizes, one training step,
checkpoint round trip; the leaderboard plan and the commands it writes."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import torch

from benchmark.cli.main import build_parser
from benchmark.methods.names import BUILTIN_METHODS
from completion.completer import NetworkCompleter
from completion.dataset import write_shards
from completion.foldingnet import FoldingNetConfig, local_covariance
from completion.leaderboard import LEADERBOARD_DIR, load_plan
from completion.networks import (
    ARCHITECTURES,
    architecture_of,
    build_network,
    checkpoint_config,
    network_config,
)
from completion.pcn import PCNConfig
from completion.training import TrainConfig, load_checkpoint, lr_factor
from completion.training_job import export_checkpoint, run_training

pytestmark = pytest.mark.usefixtures("one_torch_thread")

# Small enough for a CPU test step; the output counts are checked on the real configs below.
TINY = {
    "pcn": PCNConfig(
        n_input=256,
        point_mlp=(16, 32),
        global_mlp=(32, 64),
        coarse_hidden=(64, 64),
        n_coarse=32,
        fold_hidden=(16, 8),
    ),
    "foldingnet": FoldingNetConfig(
        n_input=256,
        point_mlp=(16, 16, 16),
        graph_dims=(32, 64),
        codeword=(64, 64),
        fold_grid=(16, 24),
        fold_hidden=(16, 8),
    ),
}


@pytest.mark.parametrize("arch", sorted(ARCHITECTURES))
@pytest.mark.parametrize("size", ["small", "paper"])
def test_every_architecture_predicts_the_papers_6144_points(arch: str, size: str) -> None:
    cfg = network_config(arch, size)
    assert cfg.n_predicted == 6144 and cfg.n_input == 2048
    assert architecture_of(cfg) == arch


@pytest.mark.parametrize("arch", ["pcn", "foldingnet"])
def test_small_rival_forward_shapes(arch: str) -> None:
    cfg = network_config(arch, "small")
    torch.manual_seed(0)
    net = build_network(cfg).eval()
    x = torch.rand(1, 2048, 3) * 2 - 1
    with torch.no_grad():
        out = net(x)
    assert out.dense.shape == (1, 6144 + 2048, 3)
    torch.testing.assert_close(out.dense[:, 6144:], x)  # the input follows the prediction
    assert (out.coarse is None) == (arch == "foldingnet")
    if out.coarse is not None:
        assert out.coarse.shape == (1, 384, 3)


def test_local_covariance_of_a_line_has_one_nonzero_axis() -> None:
    t = torch.linspace(0, 1, 20)
    pts = torch.stack([t, torch.zeros(20), torch.zeros(20)], dim=-1).unsqueeze(0)
    idx = torch.arange(20).view(1, 1, 20).expand(1, 20, 20)
    cov = local_covariance(pts, idx).view(1, 20, 3, 3)
    assert cov[0, 0, 0, 0] == pytest.approx(float(t.var(unbiased=False)), rel=1e-5)
    assert cov[0, 0, 1:, :].abs().max() == 0.0


def _world_pairs(n: int, n_partial: int, n_gt: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(3)
    pairs = []
    for _ in range(n):
        gt = rng.normal(size=(n_gt, 3)) * 0.03 + [0.5, 0.0, 0.05]
        pairs.append((gt[np.argsort(gt[:, 0])[:n_partial]], gt))
    return pairs


@pytest.mark.parametrize("arch", ["pcn", "foldingnet"])
def test_one_training_step_checkpoint_and_completer(arch: str, tmp_path: Path) -> None:
    data = tmp_path / "data" / "train"
    write_shards(data, _world_pairs(4, 256, 512), frame="world")
    tc = TrainConfig(norm_mode="baseline", schedule_scale=25.0)
    exported = run_training(
        [data], tmp_path / "run", TINY[arch], 1, 4, seed=0, train_config=tc,
        export_dir=tmp_path / "export", log=lambda _line: None, validation_dirs=[data],
    )  # fmt: skip
    assert exported is not None
    with (tmp_path / "export" / "log.csv").open() as f:
        (row,) = csv.DictReader(f)
    assert float(row["val_loss"]) > 0 and float(row["val_loss_dense"]) > 0
    ckpt = load_checkpoint(exported)
    assert ckpt["architecture"] == arch and checkpoint_config(ckpt) == TINY[arch]
    assert ckpt["train_config"]["norm_mode"] == "baseline"
    # A rerun resumes: the epoch is done, the checkpoint is the same.
    before = load_checkpoint(tmp_path / "run" / "checkpoint.pt")["model"]
    run_training(
        [data], tmp_path / "run", TINY[arch], 1, 4, seed=0, train_config=tc,
        log=lambda _line: None,
    )  # fmt: skip
    after = load_checkpoint(tmp_path / "run" / "checkpoint.pt")["model"]
    assert all(torch.equal(before[k], after[k]) for k in before)
    completer = NetworkCompleter.from_checkpoint(exported)
    partial = _world_pairs(1, 300, 600)[0][0]
    result = completer(partial)
    assert result.predicted_world.shape == (TINY[arch].n_predicted, 3)
    assert result.merged_world.shape == (TINY[arch].n_predicted + 256, 3)
    assert np.isfinite(result.merged_world).all()
    export_checkpoint(tmp_path / "run", [data], tmp_path / "again")


def test_a_compressed_schedule_reaches_the_published_end_in_its_epochs() -> None:
    published, compressed = TrainConfig(), TrainConfig(schedule_scale=200 / 8)
    assert lr_factor(8, compressed) == pytest.approx(lr_factor(200, published))
    assert lr_factor(0, compressed) == 1.0


def test_the_leaderboard_plan_builds_every_network_and_method() -> None:
    plan = load_plan()
    assert len(plan.networks) >= 5
    for net in plan.networks:
        cfg = network_config(net.arch, plan.budget.size, net.variant)
        assert cfg.n_predicted == 6144
        assert net.method in BUILTIN_METHODS
        assert net.export_dir(net.seeds[0]).parent == LEADERBOARD_DIR
    with pytest.raises(ValueError, match="no leaderboard network 'nope'"):
        plan.network("nope")


def test_train_refuses_a_variant_for_a_network_without_one(tmp_path: Path) -> None:
    from benchmark.cli.completion import CompletionInputError

    data = tmp_path / "d" / "train"
    write_shards(data, _world_pairs(2, 64, 128), frame="world")
    args = build_parser().parse_args(
        ["completion", "train", "--data", str(data), "--out", str(tmp_path / "r"), "--arch",
         "pcn", "--config", "small", "--variant", "B", "--epochs", "1", "--batch-size", "2",
         "--seed", "0", "--threads", "1"]
    )  # fmt: skip
    with pytest.raises(CompletionInputError, match="--variant is a 3dsgrasp switch"):
        args.func(args)


def test_a_second_training_of_one_run_folder_is_refused(tmp_path: Path) -> None:
    from benchmark.cli.completion import CompletionInputError
    from benchmark.results.files import folder_lock
    from benchmark.results.run_folder import TRAIN_LOCK

    data = tmp_path / "d" / "train"
    write_shards(data, _world_pairs(2, 64, 128), frame="world")
    run = tmp_path / "r"
    run.mkdir()
    args = build_parser().parse_args(
        ["completion", "train", "--data", str(data), "--out", str(run), "--arch", "pcn",
         "--config", "small", "--epochs", "1", "--batch-size", "2", "--seed", "0", "--threads", "1"]
    )  # fmt: skip
    with folder_lock(run, TRAIN_LOCK), pytest.raises(CompletionInputError, match="another"):
        args.func(args)
    assert not (run / "checkpoint.pt").exists()
