"""Training loop of the completion network, with the published optimiser and schedules.

Loss = Chamfer(coarse, GT) + Chamfer(dense, GT), 1:1, L1 by default (what the released code trained
with; the paper text says L2), averaged over the batch. AdamW(lr 5e-4, weight decay 5e-4), the lr is
multiplied by max(0.76^(epoch/21), 0.02) (LambdaLR, stepped once per epoch), and BatchNorm momentum
follows max(0.9 * 0.5^(epoch/21), 0.01).

BatchNorm momentum convention: torch updates running = (1 - m) * running + m * batch_stat, i.e.
`m` is the weight of the NEW batch; TensorFlow's `momentum`/`decay` is the weight of the OLD
average, 1 - m. PoinTr's scheduler (inherited from Pointnet2_PyTorch) writes the schedule value
straight into torch's `BatchNorm.momentum`, so the schedule is already in torch's convention: early
epochs track the current batches closely (m = 0.9, TF decay 0.1), late epochs average over ~100
batches (m = 0.01, TF decay 0.99). Reading 0.9 as a TF decay would invert the intent (stats
freezing early, then chasing single batches at the end). We therefore set torch momentum = the
schedule value.

Outputs in `out_dir`: checkpoint.pt (after every epoch and every few minutes within one; model,
optimiser, scheduler, completed epochs and how far the current one is, network and training configs,
torch RNG state), log.csv (one row per epoch), loss_curve.png. A run killed mid-epoch resumes at the
batch after its last checkpoint and computes what the uninterrupted run computes.
"""

from __future__ import annotations

import csv
import dataclasses
import time
from collections.abc import Callable, Sized
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from torch import nn
from torch.utils.data import DataLoader, Dataset, RandomSampler

from completion.model import CompletionNetwork, CompletionOutput
from completion.networks import (
    NetworkConfig,
    architecture_of,
    build_network,
    checkpoint_config,
)
from completion.normalize import GtNormMode
from completion.pointops import ChamferKind, chamfer_distance

CHECKPOINT = "checkpoint.pt"
# The length of the published recipe, over which its lr and BatchNorm schedules are written.
PUBLISHED_EPOCHS = 200
LOG_FIELDS = [
    "epoch",
    "lr",
    "bn_momentum",
    "loss",
    "loss_coarse",
    "loss_dense",
    "seconds",
    "samples_per_s",
    "val_loss",
    "val_loss_dense",
]


@dataclass(frozen=True)
class TrainConfig:
    """Optimiser and schedule settings (defaults = the published ones)."""

    lr: float = 5e-4
    weight_decay: float = 5e-4
    lr_decay: float = 0.76
    lr_decay_epochs: float = 21.0
    lr_min_factor: float = 0.02
    bn_momentum: float = 0.9
    bn_decay: float = 0.5
    bn_decay_epochs: float = 21.0
    bn_momentum_min: float = 0.01
    loss_kind: ChamferKind = "l1"
    # The GT's normalisation (Table III): "paper" = the partial's T_p, S_p; "baseline" = its own.
    norm_mode: GtNormMode = "paper"
    # Epochs of the published schedules (lr and BatchNorm momentum, written per epoch for a
    # 200-epoch run) that one training epoch advances: 200 / N runs them in full over N epochs.
    schedule_scale: float = 1.0
    # A model.pt (completion.training_job.export_checkpoint) whose weights start the run instead of
    # random ones: fine-tuning. The optimiser and schedules start fresh.
    init_weights: str | None = None


def lr_factor(epoch: int, tc: TrainConfig) -> float:
    """Multiplier of the base lr during `epoch` (0-based)."""
    return max(tc.lr_decay ** (epoch * tc.schedule_scale / tc.lr_decay_epochs), tc.lr_min_factor)


def bn_momentum(epoch: int, tc: TrainConfig) -> float:
    """torch BatchNorm momentum (weight of the new batch) during `epoch`; see the module
    docstring."""
    decay = tc.bn_decay ** (epoch * tc.schedule_scale / tc.bn_decay_epochs)
    return max(tc.bn_momentum * decay, tc.bn_momentum_min)


def set_bn_momentum(model: nn.Module, momentum: float) -> None:
    for m in model.modules():
        if isinstance(m, nn.modules.batchnorm._BatchNorm):
            m.momentum = momentum


def completion_loss(
    out: CompletionOutput, gt: torch.Tensor, kind: ChamferKind = "l1"
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(total, coarse, dense) batch-mean Chamfer losses against gt (B, M, 3); a network without a
    coarse stage (FoldingNet) has a coarse loss of 0."""
    dense = chamfer_distance(out.dense, gt, kind).mean()
    if out.coarse is None:
        return dense, torch.zeros_like(dense), dense
    coarse = chamfer_distance(out.coarse, gt, kind).mean()
    return coarse + dense, coarse, dense


def _zero_sums() -> dict[str, float]:
    return {"loss": 0.0, "loss_coarse": 0.0, "loss_dense": 0.0}


@dataclass
class EpochProgress:
    """How far the current epoch is: its batches done, their summed losses (x batch size) and
    samples, and the seconds they took. All zero between epochs."""

    batches: int = 0
    samples: int = 0
    sums: dict[str, float] = field(default_factory=_zero_sums)
    seconds: float = 0.0


@dataclass
class TrainState:
    model: CompletionNetwork
    optimizer: torch.optim.Optimizer
    scheduler: torch.optim.lr_scheduler.LambdaLR
    epoch: int  # completed epochs
    progress: EpochProgress = field(default_factory=EpochProgress)


def make_state(
    config: NetworkConfig, tc: TrainConfig, seed: int, device: str = "cpu"
) -> TrainState:
    """Fresh model (weights from `seed`, drawn on the CPU, then moved to `device`), AdamW and the
    lr schedule."""
    torch.manual_seed(seed)
    model = build_network(config)
    if tc.init_weights is not None:
        init = load_checkpoint(tc.init_weights)
        if checkpoint_config(init) != config:
            raise ValueError(f"init weights {tc.init_weights} are of another network config")
        # Exported weights are fp16 (train_run.export_checkpoint): back to fp32, counters as is.
        weights = init["model"].items()
        model.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in weights})
    model = model.to(device)
    optimizer = torch.optim.AdamW(model.parameters(), lr=tc.lr, weight_decay=tc.weight_decay)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda e: lr_factor(e, tc))
    return TrainState(model, optimizer, scheduler, 0)


def save_checkpoint(path: Path, state: TrainState, tc: TrainConfig, seed: int) -> None:
    """Atomic write (tmp file + rename) so an interrupted run never leaves a broken checkpoint."""
    payload = {
        "model": state.model.state_dict(),
        "optimizer": state.optimizer.state_dict(),
        "scheduler": state.scheduler.state_dict(),
        "epoch": state.epoch,
        "progress": dataclasses.asdict(state.progress),
        "architecture": architecture_of(state.model.cfg),
        "config": state.model.cfg.to_dict(),
        "train_config": dataclasses.asdict(tc),
        "seed": seed,
        "torch_rng": torch.get_rng_state(),
    }
    tmp = path.with_suffix(".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """The raw checkpoint dict (CPU tensors); `config` stays a dict (networks.checkpoint_config)."""
    return torch.load(Path(path), map_location="cpu", weights_only=False)


def _resume(
    path: Path, config: NetworkConfig, tc: TrainConfig, seed: int, device: str
) -> TrainState:
    ckpt = load_checkpoint(path)
    saved = checkpoint_config(ckpt)
    if saved != config or ckpt["train_config"] != dataclasses.asdict(tc) or ckpt["seed"] != seed:
        raise ValueError(
            f"{path} was written with a different config, train config or seed: use another "
            "out_dir or resume=False to start over"
        )
    state = make_state(config, tc, seed, device)
    state.model.load_state_dict(ckpt["model"])
    state.optimizer.load_state_dict(ckpt["optimizer"])
    state.scheduler.load_state_dict(ckpt["scheduler"])
    state.epoch = ckpt["epoch"]
    state.progress = EpochProgress(**ckpt.get("progress", {}))  # absent: written between epochs
    torch.set_rng_state(ckpt["torch_rng"])
    return state


def _sized(dataset: Dataset) -> Sized:
    """`dataset` as a Sized: a map-style torch dataset defines __len__ (the sampler needs it),
    which the Dataset type itself does not declare."""
    if not isinstance(dataset, Sized):
        raise TypeError(
            f"{type(dataset).__name__} has no __len__: training needs a map-style dataset"
        )
    return dataset


def _run_epoch(
    state: TrainState,
    dataset: Dataset,
    batch_size: int,
    seed: int,
    tc: TrainConfig,
    save: Callable[[], None],
    save_every_s: float,
) -> dict[str, float]:
    """The rest of the current epoch (all of it, or from the batch after a mid-epoch checkpoint),
    calling `save` every `save_every_s` seconds; its log.csv row."""
    model, progress = state.model, state.progress
    model.train()
    set_bn_momentum(model, bn_momentum(state.epoch, tc))
    # Shuffle order from (seed, epoch) alone, so a resumed run sees the same batches.
    gen = torch.Generator().manual_seed(seed * 1_000_003 + state.epoch)
    order = list(RandomSampler(_sized(dataset), generator=gen))
    resumed = progress.batches > 0
    loader = DataLoader(
        dataset,
        batch_size=batch_size,
        sampler=order[progress.batches * batch_size :],
        # The loader draws a (here unused) worker seed from the global RNG when it starts; a
        # resumed epoch's draws from its own, so the global RNG goes on where the checkpoint left
        # it, as in the uninterrupted epoch.
        generator=torch.Generator() if resumed else None,
    )
    start = last_save = time.perf_counter()
    seconds_before = progress.seconds
    device = next(model.parameters()).device
    for partial, gt in loader:
        partial, gt = partial.to(device), gt.to(device)
        loss, lc, ld = completion_loss(model(partial), gt, tc.loss_kind)
        if not torch.isfinite(loss):
            raise FloatingPointError(f"non-finite loss {loss.item()} at epoch {state.epoch}")
        state.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        state.optimizer.step()
        b = len(partial)
        progress.batches += 1
        progress.samples += b
        for key, v in zip(progress.sums, (loss, lc, ld), strict=True):
            progress.sums[key] += v.item() * b
        now = time.perf_counter()
        progress.seconds = seconds_before + now - start
        if now - last_save >= save_every_s:
            save()
            last_save = now
    n, seconds = progress.samples, progress.seconds
    row = {
        "epoch": state.epoch,
        "lr": state.optimizer.param_groups[0]["lr"],
        "bn_momentum": bn_momentum(state.epoch, tc),
        **{k: v / n for k, v in progress.sums.items()},
        "seconds": seconds,
        "samples_per_s": n / seconds,
    }
    state.scheduler.step()
    state.epoch += 1
    state.progress = EpochProgress()
    return row


def validation_loss(
    model: CompletionNetwork, dataset: Dataset, batch_size: int, kind: ChamferKind
) -> dict[str, float]:
    """The training loss (total and dense term) on held-out pairs, in eval mode without gradients
    (the held-out curve beside the training one: where it flattens, more steps buy nothing)."""
    model.eval()
    sums, n = {"val_loss": 0.0, "val_loss_dense": 0.0}, 0
    device = next(model.parameters()).device
    with torch.no_grad():
        for partial, gt in DataLoader(dataset, batch_size=batch_size):
            loss, _, dense = completion_loss(model(partial.to(device)), gt.to(device), kind)
            sums["val_loss"] += loss.item() * len(partial)
            sums["val_loss_dense"] += dense.item() * len(partial)
            n += len(partial)
    model.train()
    return {k: v / n for k, v in sums.items()}


def _read_log(path: Path) -> list[dict[str, float]]:
    """log.csv's rows as floats (a column an epoch did not measure, e.g. val_loss, is NaN)."""
    if not path.is_file():
        return []
    with path.open() as f:
        return [
            {k: float(v) if v != "" else float("nan") for k, v in row.items()}
            for row in csv.DictReader(f)
        ]


def _append_log(path: Path, row: dict[str, float]) -> None:
    new = not path.is_file()
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=LOG_FIELDS)
        if new:
            writer.writeheader()
        writer.writerow(row)


def plot_loss_curve(rows: list[dict[str, float]], path: Path) -> None:
    """Loss per epoch (total, coarse, dense) on a log axis (Agg canvas, no pyplot state)."""
    from matplotlib.figure import Figure  # here: every trial worker imports this module

    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    epochs = [r["epoch"] for r in rows]
    for key in ("loss", "loss_coarse", "loss_dense", "val_loss", "val_loss_dense"):
        values = [r.get(key, float("nan")) for r in rows]
        if any(v == v for v in values):  # NaN != NaN: a column no epoch measured is left out
            ax.plot(epochs, values, label=key, linestyle="--" if key.startswith("val") else "-")
    ax.set_xlabel("epoch")
    ax.set_ylabel("Chamfer loss (normalised units)")
    if all(r["loss"] > 0 for r in rows):
        ax.set_yscale("log")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def train(
    dataset: Dataset,
    config: NetworkConfig,
    out_dir: str | Path,
    epochs: int,
    batch_size: int,
    seed: int,
    resume: bool = True,
    train_config: TrainConfig | None = None,
    device: str = "cpu",
    validation: Dataset | None = None,
    save_every_s: float = 300.0,
) -> CompletionNetwork:
    """Train until `epochs` epochs are complete in total; returns the model (in eval mode).

    `dataset` yields (partial (n_input, 3), gt (M, 3)) float32 tensors ALREADY in the partial's
    normalised frame (e.g. `NpzShardDataset`, which normalises world-frame shards on access). With
    resume=True and a checkpoint in `out_dir`, training continues from it (the config, train config
    and seed must match) and reproduces the uninterrupted run's batches. `device` ("cpu",
    "cuda", "cuda:1", ...) is where the model and batches live; checkpoints load on any device (on
    a GPU, results are not bit-identical across resumes: CUDA kernels are not deterministic).
    `validation`: held-out pairs (same frame) whose loss is logged after every epoch.
    `save_every_s`: how often (s) the checkpoint is also written within an epoch (it changes
    nothing the run computes; a kill loses at most this much work).
    """
    tc = train_config or TrainConfig()
    n_pairs = len(_sized(dataset))
    if epochs < 1 or batch_size < 1 or n_pairs == 0:
        raise ValueError(
            f"need epochs >= 1, batch_size >= 1 and a non-empty dataset (got {epochs}, "
            f"{batch_size}, {n_pairs} samples)"
        )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path, log_path = out / CHECKPOINT, out / "log.csv"
    if resume and ckpt_path.is_file():
        state = _resume(ckpt_path, config, tc, seed, device)
    else:
        log_path.unlink(missing_ok=True)
        state = make_state(config, tc, seed, device)
    while state.epoch < epochs:
        row = _run_epoch(
            state,
            dataset,
            batch_size,
            seed,
            tc,
            lambda: save_checkpoint(ckpt_path, state, tc, seed),
            save_every_s,
        )
        if validation is not None:
            row |= validation_loss(state.model, validation, batch_size, tc.loss_kind)
        save_checkpoint(ckpt_path, state, tc, seed)
        _append_log(log_path, row)
        plot_loss_curve(_read_log(log_path), out / "loss_curve.png")
    return state.model.eval()
