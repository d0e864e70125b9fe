"""`bench classifier train` and `bench classifier eval`: the grasp classifier's training run and
its held-out report (data: benchmark/data/grasps.py, written by `bench classifier generate`).

train: a class-balanced sample of the pooled train splits (GPD trains on balanced data), the LeNet
of the chosen widths, a checkpoint after every epoch in the run folder (a killed run continues),
and the weights exported as float16. eval: accuracy, precision, recall and ROC AUC of the margin
score on every stored candidate of each held-out split, per cloud kind and per object, written as
<results>.md / .csv with the command line.
"""

from __future__ import annotations

import csv
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.data.grasps import GraspDataset, load_split
from benchmark.report.tables import roc_auc
from benchmark.results.files import write_json


def metrics(scores: np.ndarray, labels: np.ndarray) -> dict[str, Any]:
    """Counts, accuracy / precision / recall of `score > 0`, and ROC AUC."""
    labels = np.asarray(labels, bool)
    pred = scores > 0
    tp = int((pred & labels).sum())
    fp = int((pred & ~labels).sum())
    fn = int((~pred & labels).sum())
    return {
        "n": len(labels),
        "positives": int(labels.sum()),
        "negatives": int((~labels).sum()),
        "accuracy": float((pred == labels).mean()) if len(labels) else float("nan"),
        "precision": tp / max(tp + fp, 1),
        "recall": tp / max(tp + fn, 1),
        "roc_auc": roc_auc(scores, labels),
    }


def balanced_sample(labels: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Sorted indices of up to n // 2 positives and as many negatives."""
    pos, neg = np.flatnonzero(labels), np.flatnonzero(~labels)
    k = min(n // 2, len(pos), len(neg))
    return np.sort(np.concatenate([rng.choice(pos, k, replace=False), rng.choice(neg, k, False)]))


def _pooled(folders: list[Path]) -> tuple[np.ndarray, np.ndarray, list[str]]:
    parts = [load_split(f.parent, f.name) for f in folders]
    objects = sorted({o for p in parts for o in p.object_ids})
    return (
        np.concatenate([p.images for p in parts]),
        np.concatenate([p.labels for p in parts]),
        objects,
    )


def run_training(
    data: list[Path],
    run_dir: Path,
    weights_out: Path,
    max_train: int,
    settings: Any,
    channels: int = 15,
) -> dict[str, Any]:
    """Train on a balanced sample of the splits `data` (folders DATA/<split>), resuming from
    run_dir/checkpoint.pt; export float16 weights to weights_out; write run_dir/train.json."""
    import torch

    from grasping.classifier import save_lenet, train_lenet

    run_dir.mkdir(parents=True, exist_ok=True)
    images, labels, objects = _pooled(data)
    pick = balanced_sample(labels, max_train, np.random.default_rng(settings.seed))
    x, y = images[pick, :channels], labels[pick].astype(np.int64)
    print(f"train: {len(pick)} balanced of {len(labels)} images ({len(objects)} objects)")
    t0 = time.perf_counter()

    def log(epoch: int, loss: float) -> None:
        print(f"epoch {epoch + 1}/{settings.epochs}: loss {loss:.4f}", flush=True)

    net, losses = train_lenet(x, y, settings, run_dir / "checkpoint.pt", log)
    weights_out.parent.mkdir(parents=True, exist_ok=True)
    save_lenet(net, weights_out, torch.float16)
    record = {
        "settings": asdict(settings),
        "channels": channels,
        "train_images": len(pick),
        "available_images": len(labels),
        "objects": objects,
        "losses": losses,
        "seconds_this_run": round(time.perf_counter() - t0, 1),
        "weights": str(weights_out),
    }
    write_json(run_dir / "train.json", record)
    return record


def _rows(net: Any, split: str, data: GraspDataset) -> list[dict[str, Any]]:
    from grasping.classifier import score_images

    scores = np.concatenate(
        [
            score_images(net, data.images[i : i + 4096, : net.in_channels].astype(np.float32) / 255)
            for i in range(0, len(data.images), 4096)
        ]
    )
    rows = [{"split": split, "cloud": "all", "object": "all", **metrics(scores, data.labels)}]
    for c, cloud in enumerate(data.clouds):
        mine = data.cloud_index == c
        rows.append(
            {
                "split": split,
                "cloud": cloud,
                "object": "all",
                **metrics(scores[mine], data.labels[mine]),
            }
        )
    for i, object_id in enumerate(data.object_ids):
        mine = data.object_index == i
        rows.append(
            {
                "split": split,
                "cloud": "all",
                "object": object_id,
                **metrics(scores[mine], data.labels[mine]),
            }
        )
    return rows


def run_eval(weights: Path, data: list[Path], results: Path, command: str) -> list[dict[str, Any]]:
    """Score every stored candidate of the splits `data` with the LeNet at `weights`; write
    results.md and results.csv."""
    from grasping.classifier import load_lenet

    net = load_lenet(weights)
    rows: list[dict[str, Any]] = []
    for folder in data:
        rows += _rows(net, folder.name, load_split(folder.parent, folder.name))
    results.parent.mkdir(parents=True, exist_ok=True)
    with open(results.with_suffix(".csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = [
        "# Grasp classifier on held-out simulated views",
        "",
        f"Command: `{command}`",
        "",
        f"Weights: `{weights}` (LeNet widths {net.widths}, {net.in_channels}-channel images). "
        "Labels: GPD's antipodal rule on the true visual surface; images from the cloud named "
        "(the partial view or a method's merged cloud). Positive = graspable; the classifier "
        "predicts positive when its margin score is > 0; ROC AUC of the margin.",
        "",
        "| split | cloud | object | n | positives | negatives | accuracy | precision | recall "
        "| ROC AUC |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['split']} | {r['cloud']} | {r['object']} | {r['n']} | {r['positives']} | "
            f"{r['negatives']} | {r['accuracy']:.3f} | {r['precision']:.3f} | {r['recall']:.3f} "
            f"| {r['roc_auc']:.3f} |"
        )
    results.with_suffix(".md").write_text("\n".join(lines) + "\n")
    return rows
