"""Shapes, switches, permutation invariance and trainability of the completion network."""

from __future__ import annotations

import dataclasses
import time

import pytest
import torch

from completion.config import CompletionConfig
from completion.model import CompletionNet, count_parameters
from completion.pointops import chamfer_distance
from completion.training import completion_loss

# A reduced config so CPU tests stay fast; the structure is the same as paper() / small().
TINY = CompletionConfig(
    n_input=512,
    grouper_centres=(128, 32),
    width=64,
    heads=4,
    mlp_hidden=128,
    encoder_blocks=2,
    decoder_blocks=3,
    n_queries=32,
    global_dim=128,
    fold_grid=(4, 4),
    fold_hidden=32,
)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _net(cfg: CompletionConfig, seed: int = 0) -> CompletionNet:
    torch.manual_seed(seed)
    return CompletionNet(cfg)


def _cloud(b: int, n: int, seed: int = 0) -> torch.Tensor:
    x = torch.randn(b, n, 3, generator=torch.Generator().manual_seed(seed))
    return x / x.norm(dim=-1).max()


def test_small_config_output_counts_and_merge() -> None:
    cfg = CompletionConfig.small()
    assert (cfg.n_coarse, cfg.n_predicted, cfg.n_dense) == (128, 6144, 8192)
    x = _cloud(2, cfg.n_input)
    with torch.no_grad():
        out = _net(cfg).eval()(x)
    assert out.coarse.shape == (2, 128, 3) and out.dense.shape == (2, 8192, 3)
    # dense = predicted + the input itself; coarse tail = 64 of the input points
    assert torch.equal(out.dense[:, cfg.n_predicted :], x)
    tail = out.coarse[:, cfg.n_queries :]
    assert (tail[:, :, None] - x[:, None]).abs().sum(-1).amin(-1).max() == 0


def test_variants_switch_offset_and_skip() -> None:
    assert (TINY.with_variant("A").offset_attention, TINY.with_variant("A").skip_connections) == (
        False,
        False,
    )
    assert (
        CompletionConfig.paper("B").skip_connections and not CompletionConfig.paper("B").uses_offset
    )
    assert (
        CompletionConfig.paper("C").uses_offset and not CompletionConfig.paper("C").skip_connections
    )
    x = _cloud(1, TINY.n_input)
    outs = {}
    for v in "ABCD":
        with torch.no_grad():
            outs[v] = _net(TINY.with_variant(v)).eval()(x).dense
    # Same seed -> same weights (both switches are parameter-free), so differences come from them.
    for a, b in (("A", "B"), ("A", "C"), ("C", "D")):
        assert not torch.allclose(outs[a], outs[b])
    # offset_subtraction=False is the authors' clean-up: offset-attention without the subtraction.
    cleanup = dataclasses.replace(TINY.with_variant("C"), offset_subtraction=False)
    with torch.no_grad():
        torch.testing.assert_close(_net(cleanup).eval()(x).dense, outs["A"])
    with pytest.raises(ValueError, match="variant"):
        TINY.with_variant("E")


def test_output_set_is_invariant_to_input_permutation() -> None:
    net = _net(TINY).eval()
    x = _cloud(1, TINY.n_input, seed=3)
    perm = torch.randperm(TINY.n_input, generator=torch.Generator().manual_seed(4))
    with torch.no_grad():
        a, b = net(x), net(x[:, perm])
    assert chamfer_distance(a.dense, b.dense, "l2").item() < 1e-10
    assert chamfer_distance(a.coarse, b.coarse, "l2").item() < 1e-10


def test_overfits_one_sample() -> None:
    # GT of 64 points, partial = its 32 points with x < 0 (repeated to n_input): no resolution
    # floor, so the loss can approach 0; 10x within 80 Adam steps.
    g = torch.Generator().manual_seed(1)
    gt = torch.randn(1, 64, 3, generator=g)
    gt = gt / gt.norm(dim=-1, keepdim=True)
    gt = gt[:, gt[0, :, 0].argsort()]
    partial = gt[:, :32].repeat(1, TINY.n_input // 32, 1)
    net = _net(TINY).train()
    opt = torch.optim.AdamW(net.parameters(), lr=1e-3, weight_decay=0.0)
    losses = []
    for _ in range(80):
        loss, _, _ = completion_loss(net(partial), gt)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert min(losses) < losses[0] / 10


def test_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="partial must be"):
        _net(TINY)(torch.zeros(1, 10, 3))
    with pytest.raises(ValueError, match="divisible"):
        dataclasses.replace(TINY, heads=5)


@pytest.mark.slow
def test_paper_config_builds_runs_and_trains_one_step() -> None:
    """~31 M parameters; forward at batch 1 and one AdamW step (about 10-20 s on 2 busy cores)."""
    cfg = CompletionConfig.paper()
    net = _net(cfg)
    count = count_parameters(net)
    assert count.stored == count.in_use
    assert 29e6 < count.in_use < 33e6
    x = _cloud(1, cfg.n_input)
    start = time.perf_counter()
    with torch.no_grad():
        out = net.eval()(x)
    assert out.coarse.shape == (1, 192, 3) and out.dense.shape == (1, 8192, 3)
    net.train()
    opt = torch.optim.AdamW(net.parameters(), lr=5e-4, weight_decay=5e-4)
    before = net.reduce_map.weight.detach().clone()
    loss, _, _ = completion_loss(net(x), _cloud(1, 8192, seed=1))
    loss.backward()
    opt.step()
    assert torch.isfinite(loss) and not torch.equal(before, net.reduce_map.weight)
    assert time.perf_counter() - start < 120
