"""The grasp classifier's training run and report: ROC AUC, balanced sampling, a resumable
training that ends where an unbroken one does, and the narrow LeNet's inference path."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from benchmark.data.classifier import balanced_sample, metrics
from benchmark.report.tables import roc_auc
from grasping.classifier import (
    LeNet,
    LeNetScorer,
    TrainSettings,
    load_lenet,
    save_lenet,
    train_lenet,
)


def _brute_auc(scores: np.ndarray, labels: np.ndarray) -> float:
    pos, neg = scores[labels], scores[~labels]
    wins = (pos[:, None] > neg[None, :]).sum() + 0.5 * (pos[:, None] == neg[None, :]).sum()
    return wins / (len(pos) * len(neg))


def test_roc_auc_is_the_pairwise_win_rate_with_ties() -> None:
    rng = np.random.default_rng(0)
    scores = np.round(rng.normal(size=300), 1)  # many ties
    labels = rng.random(300) < 0.4
    assert roc_auc(scores, labels) == pytest.approx(_brute_auc(scores, labels))
    assert roc_auc(np.arange(4.0), np.array([0, 0, 1, 1], bool)) == 1.0
    assert np.isnan(roc_auc(np.arange(3.0), np.ones(3, bool)))
    m = metrics(np.array([1.0, -1.0, 2.0]), np.array([True, True, False]))
    assert (m["n"], m["positives"], m["accuracy"]) == (3, 2, pytest.approx(1 / 3))


def test_balanced_sample_takes_equal_classes() -> None:
    labels = np.r_[np.ones(10, bool), np.zeros(100, bool)]
    pick = balanced_sample(labels, 50, np.random.default_rng(0))
    assert labels[pick].sum() == 10 and len(pick) == 20 and np.all(np.diff(pick) > 0)


def _data(n: int = 48) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(1)
    labels = rng.random(n) < 0.5
    images = (rng.random((n, 15, 60, 60)) < 0.05).astype(np.uint8) * 200
    images[labels, 0, 20:40, 20:40] = 255  # a learnable cue
    return images, labels.astype(np.int64)


def test_a_resumed_training_ends_where_an_unbroken_one_does(tmp_path) -> None:
    images, labels = _data()
    settings = TrainSettings(epochs=2, batch_size=16, widths=LeNet.SMALL)
    straight, losses = train_lenet(images, labels, settings)
    train_lenet(images, labels, dataclasses.replace(settings, lr=5e-4), tmp_path / "c.pt")
    with pytest.raises(ValueError, match="other settings"):
        train_lenet(images, labels, settings, tmp_path / "c.pt")
    (tmp_path / "c.pt").unlink()
    # More epochs continue a shorter run.
    train_lenet(images, labels, dataclasses.replace(settings, epochs=1), tmp_path / "more.pt")
    longer = train_lenet(images, labels, settings, tmp_path / "more.pt")[1]
    assert longer == losses
    # An interrupted run: the checkpoint after epoch 1 of the same settings.
    with pytest.raises(_Stop):
        train_lenet(images, labels, settings, tmp_path / "c.pt", log=_stop_after_first)
    resumed, resumed_losses = train_lenet(images, labels, settings, tmp_path / "c.pt")
    assert resumed_losses == losses
    for a, b in zip(straight.state_dict().values(), resumed.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


class _Stop(Exception):
    pass


def _stop_after_first(epoch: int, loss: float) -> None:
    if epoch == 0:
        raise _Stop


def test_the_small_lenet_round_trips_and_scores_like_the_net(tmp_path) -> None:
    torch.manual_seed(0)
    net = LeNet(widths=LeNet.SMALL).eval()
    save_lenet(net, tmp_path / "small.pt")
    loaded = load_lenet(tmp_path / "small.pt")
    assert loaded.widths == LeNet.SMALL
    images = torch.from_numpy(_data(8)[0].astype(np.float32) / 255)
    with torch.no_grad():
        expected = net(images)
    margins = LeNetScorer(loaded, "float32").margins(images)
    torch.testing.assert_close(margins, expected[:, 1] - expected[:, 0], rtol=1e-4, atol=1e-4)
