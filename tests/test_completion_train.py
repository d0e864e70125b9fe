"""Schedules, shard dataset, training loop with checkpoint resume."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from micro_configs import micro_config

from completion.config import CompletionConfig
from completion.dataset import NpzShardDataset, write_shards
from completion.normalize import normalize_pair
from completion.training import TrainConfig, bn_momentum, load_checkpoint, lr_factor, train

MICRO = micro_config(128)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_schedules_match_published_formulas() -> None:
    tc = TrainConfig()
    assert lr_factor(0, tc) == 1.0
    assert lr_factor(21, tc) == pytest.approx(0.76)
    assert lr_factor(400, tc) == 0.02
    assert bn_momentum(0, tc) == pytest.approx(0.9)
    assert bn_momentum(21, tc) == pytest.approx(0.45)
    assert bn_momentum(400, tc) == 0.01


def _pairs(n: int, rng: np.random.Generator, n_partial: int = 128, n_gt: int = 256):
    for _ in range(n):
        gt = rng.normal(size=(n_gt, 3)) * 0.04 + rng.uniform(-0.5, 0.5, size=3)
        partial = gt[np.argsort(gt[:, 0])[:n_partial]]
        yield partial, gt


def test_shards_round_trip_and_world_frame_is_normalised_on_access(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    pairs = list(_pairs(5, rng))
    manifest = write_shards(tmp_path / "w", pairs, frame="world", shard_size=2, meta={"sim": 1})
    m = json.loads(manifest.read_text())
    assert [s["count"] for s in m["shards"]] == [2, 2, 1] and m["n_gt"] == 256
    ds = NpzShardDataset(tmp_path / "w")
    assert len(ds) == 5
    for i in (4, 0, 3):
        p, g = ds[i]
        ref_p, ref_g, _ = normalize_pair(pairs[i][0].astype(np.float32), pairs[i][1], "paper")
        np.testing.assert_allclose(p.numpy(), ref_p, atol=1e-6)
        np.testing.assert_allclose(g.numpy(), ref_g, atol=1e-5)
    write_shards(tmp_path / "n", pairs, frame="normalized")
    np.testing.assert_array_equal(
        NpzShardDataset(tmp_path / "n")[1][1].numpy(), pairs[1][1].astype(np.float32)
    )
    with pytest.raises(IndexError):
        ds[5]
    with pytest.raises(ValueError, match="same point counts"):
        write_shards(tmp_path / "bad", [pairs[0], (pairs[1][0][:10], pairs[1][1])], frame="world")


def test_resumed_training_equals_uninterrupted(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    write_shards(tmp_path / "data", _pairs(6, rng), frame="world")
    ds = NpzShardDataset(tmp_path / "data")
    straight = train(ds, MICRO, tmp_path / "a", epochs=2, batch_size=4, seed=3)
    train(ds, MICRO, tmp_path / "b", epochs=1, batch_size=4, seed=3)
    resumed = train(ds, MICRO, tmp_path / "b", epochs=2, batch_size=4, seed=3)
    for (k, va), vb in zip(
        straight.state_dict().items(), resumed.state_dict().values(), strict=True
    ):
        torch.testing.assert_close(va, vb, rtol=0, atol=0, msg=k)
    with (tmp_path / "b" / "log.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(r["epoch"]) for r in rows] == [0, 1]
    assert float(rows[1]["lr"]) == pytest.approx(5e-4 * 0.76 ** (1 / 21))
    assert (tmp_path / "b" / "loss_curve.png").stat().st_size > 0
    ckpt = load_checkpoint(tmp_path / "b" / "checkpoint.pt")
    assert ckpt["epoch"] == 2 and CompletionConfig.from_dict(ckpt["config"]) == MICRO
    bn = [m for m in resumed.modules() if isinstance(m, torch.nn.BatchNorm1d)]
    assert bn and all(m.momentum == pytest.approx(0.9 * 0.5 ** (1 / 21)) for m in bn)
    with pytest.raises(ValueError, match="different config"):
        train(ds, MICRO.with_variant("A"), tmp_path / "b", epochs=3, batch_size=4, seed=3)


class _Killed(Exception):
    pass


class _JitteredPairs(torch.utils.data.Dataset):
    """Pairs jittered from torch's global RNG (as an augmenting dataset would: a resume must put
    that RNG back too); raises _Killed on access number `kill_at` (a kill mid-epoch)."""

    def __init__(self, pairs: NpzShardDataset, kill_at: int | None = None) -> None:
        self.pairs, self.kill_at, self.calls = pairs, kill_at, 0

    def __len__(self) -> int:
        return len(self.pairs)

    def __getitem__(self, index: int) -> tuple[torch.Tensor, torch.Tensor]:
        self.calls += 1
        if self.calls == self.kill_at:
            raise _Killed
        partial, gt = self.pairs[index]
        return partial + 1e-3 * torch.randn(partial.shape), gt


def test_a_run_killed_mid_epoch_resumes_at_its_batch(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    write_shards(tmp_path / "data", _pairs(10, rng), frame="world")
    pairs = NpzShardDataset(tmp_path / "data")
    torch.manual_seed(0)  # the jitter's stream, before each run
    straight = train(_JitteredPairs(pairs), MICRO, tmp_path / "a", epochs=2, batch_size=2, seed=3)
    torch.manual_seed(0)
    # 5 batches an epoch, a checkpoint after each (save_every_s=0): killed in epoch 1's third
    # batch (access 15 of 20), it resumes after that epoch's second.
    with pytest.raises(_Killed):
        train(_JitteredPairs(pairs, 15), MICRO, tmp_path / "b", 2, 2, seed=3, save_every_s=0)
    ckpt = load_checkpoint(tmp_path / "b" / "checkpoint.pt")
    assert ckpt["epoch"] == 1 and ckpt["progress"]["batches"] == 2
    torch.manual_seed(123)  # whatever the global RNG holds now: the checkpoint's is restored
    resumed = train(_JitteredPairs(pairs), MICRO, tmp_path / "b", 2, 2, seed=3, save_every_s=0)
    for (k, va), vb in zip(
        straight.state_dict().items(), resumed.state_dict().values(), strict=True
    ):
        torch.testing.assert_close(va, vb, rtol=0, atol=0, msg=k)
    logs = []
    for run in ("a", "b"):
        with (tmp_path / run / "log.csv").open() as f:
            logs.append([(r["epoch"], r["loss"], r["loss_dense"]) for r in csv.DictReader(f)])
    assert logs[0] == logs[1] and len(logs[0]) == 2
    assert load_checkpoint(tmp_path / "b" / "checkpoint.pt")["progress"]["batches"] == 0


def test_fine_tuning_starts_from_the_given_weights(tmp_path: Path) -> None:
    from completion.training import make_state
    from completion.training_job import export_checkpoint

    rng = np.random.default_rng(2)
    write_shards(tmp_path / "data", _pairs(4, rng), frame="world")
    ds = NpzShardDataset(tmp_path / "data")
    train(ds, MICRO, tmp_path / "base", epochs=1, batch_size=4, seed=5)
    init = export_checkpoint(tmp_path / "base", [tmp_path / "data"], tmp_path / "export")
    tc = TrainConfig(init_weights=str(init), lr=1e-4)
    start = make_state(MICRO, tc, seed=9).model.state_dict()
    exported = load_checkpoint(init)["model"]
    for key, value in exported.items():
        torch.testing.assert_close(start[key], value.to(start[key].dtype), rtol=0, atol=0, msg=key)
    tuned = train(ds, MICRO, tmp_path / "tuned", epochs=1, batch_size=4, seed=9, train_config=tc)
    assert load_checkpoint(tmp_path / "tuned" / "checkpoint.pt")["train_config"]["init_weights"]
    assert not torch.equal(
        tuned.state_dict()["grouper.input_conv.weight"], start["grouper.input_conv.weight"]
    )
    with pytest.raises(ValueError, match="another network config"):
        make_state(MICRO.with_variant("A"), tc, seed=9)
