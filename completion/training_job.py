"""A training run from shard folders: pairs held in memory, one `train()` call per epoch under an
optional time budget, and the export of a small checkpoint (what `bench completion train` runs).

Resumable: a rerun with the same arguments continues from <out_dir>/checkpoint.pt (epochs already
in the checkpoint are skipped in well under a second, so epochs=<done> just re-exports). With a time
budget, training stops when one more epoch as long as the last would end past it (the epochs
reached are in log.csv).
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import torch
from torch.utils.data import ConcatDataset, Dataset

from completion.dataset import NpzShardDataset
from completion.networks import NetworkConfig
from completion.normalize import GtNormMode
from completion.training import CHECKPOINT, TrainConfig, load_checkpoint, train


class InMemoryPairs(Dataset):
    """All (partial, gt) pairs of a shard dataset, normalised once and held in memory (random
    access over shards would reload a shard per sample)."""

    def __init__(self, root: Path, norm_mode: GtNormMode = "paper") -> None:
        source = NpzShardDataset(root, norm_mode)
        pairs = [source[i] for i in range(len(source))]
        self.partial = torch.stack([p for p, _ in pairs])
        self.gt = torch.stack([g for _, g in pairs])
        self.manifest = source.manifest

    def __len__(self) -> int:
        return len(self.partial)

    def __getitem__(self, index: int) -> tuple[torch.Tensor, torch.Tensor]:
        return self.partial[index], self.gt[index]


def data_key(data_dir: Path) -> str:
    """How manifest.json names a training folder: `<generate --out folder>/<split>` (e.g.
    `v2_bench_a/train`), relative to the folder that holds the data sets, so a checkpoint records
    no path of the machine that trained it."""
    data_dir = Path(data_dir).resolve()
    return f"{data_dir.parent.name}/{data_dir.name}"


def export_checkpoint(run_dir: Path, data_dirs: Sequence[Path], out_dir: Path) -> Path:
    """Model weights in fp16 + config (no optimiser state) -> out_dir/model.pt, with config.json,
    manifest.json (the generator manifests of the training data, by folder) and log.csv;
    NetworkCompleter.from_checkpoint loads it (the weights are cast back to fp32 on load)."""
    ckpt = load_checkpoint(run_dir / CHECKPOINT)
    out_dir.mkdir(parents=True, exist_ok=True)
    payload = {
        "model": {k: v.half() if v.is_floating_point() else v for k, v in ckpt["model"].items()},
        "architecture": ckpt.get("architecture", "3dsgrasp"),
        "config": ckpt["config"],
        "train_config": ckpt["train_config"],
        "epoch": ckpt["epoch"],
        "seed": ckpt["seed"],
    }
    path = out_dir / "model.pt"
    torch.save(payload, path)
    (out_dir / "config.json").write_text(json.dumps(ckpt["config"], indent=1) + "\n")
    manifests = {}
    for data_dir in data_dirs:
        top = data_dir.parent / "manifest.json"
        manifests[data_key(data_dir)] = json.loads(
            (top if top.is_file() else data_dir / "manifest.json").read_text()
        )
    (out_dir / "manifest.json").write_text(json.dumps(manifests, indent=1) + "\n")
    shutil.copy(run_dir / "log.csv", out_dir / "log.csv")
    return path


def run_training(
    data_dirs: Sequence[Path],
    out_dir: Path,
    config: NetworkConfig,
    epochs: int,
    batch_size: int,
    seed: int,
    time_budget_min: float | None = None,
    export_dir: Path | None = None,
    log: Callable[[str], None] = print,
    device: str = "cpu",
    train_config: TrainConfig | None = None,
    validation_dirs: Sequence[Path] = (),
) -> Path | None:
    """Train on the train-split folders `data_dirs` until `epochs` epochs are done in total (or the
    time budget, minutes, ends the run); checkpoint and log.csv in `out_dir`. Returns the exported
    model.pt when `export_dir` is given, else None. `log` gets one progress line per epoch.
    validation_dirs: held-out split folders whose loss log.csv records after every epoch."""
    tc = train_config or TrainConfig()
    dataset: ConcatDataset[tuple[torch.Tensor, torch.Tensor]] = ConcatDataset(
        [InMemoryPairs(d, tc.norm_mode) for d in data_dirs]
    )
    log(f"{len(dataset)} training pairs from {[str(d) for d in data_dirs]}")
    validation: ConcatDataset[tuple[torch.Tensor, torch.Tensor]] | None = None
    if validation_dirs:
        validation = ConcatDataset([InMemoryPairs(d, tc.norm_mode) for d in validation_dirs])
        log(f"{len(validation)} validation pairs from {[str(d) for d in validation_dirs]}")
    start = last = time.perf_counter()
    # One train() call per epoch: each resumes from the last checkpoint, so the time budget can
    # stop between epochs without changing what an uninterrupted run computes.
    for epoch in range(1, epochs + 1):
        train(
            dataset,
            config,
            out_dir,
            epoch,
            batch_size,
            seed,
            resume=True,
            train_config=tc,
            device=device,
            validation=validation,
        )
        now = time.perf_counter()
        minutes, epoch_minutes = (now - start) / 60.0, (now - last) / 60.0
        last = now
        log(f"epoch {epoch} done, {minutes:.1f} min this session")
        if time_budget_min is not None and minutes + epoch_minutes > time_budget_min:
            log(f"stopping: another epoch would pass {time_budget_min} min")
            break
    if export_dir is None:
        return None
    return export_checkpoint(out_dir, data_dirs, export_dir)
