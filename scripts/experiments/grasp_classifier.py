"""Train GPD's LeNet on the simulated grasp data and evaluate it on the held-out splits.

The run behind grasping/weights/lenet15_ycb_sim.pt (data: scripts/tools/generate_grasp_data.py):
  python scripts/experiments/grasp_classifier.py --data ~/.cache/sim3dsgrasp/grasp_data \
      --train-splits train train_b_root/train --eval-splits heldout_views heldout_objects \
      --max-train 6000 --channels 15 --epochs 10 --lr 1e-3 --weight-decay 5e-4 --batch-size 64 \
      --seed 0 --threads 2 --dtype float16 --out grasping/weights/lenet15_ycb_sim.pt \
      --results results/grasp_classifier

Training uses a class-balanced sample (GPD trains on balanced data): --max-train / 2 positives and
as many negatives. Metrics (positive = graspable, margin score > 0) are computed with the weights
as stored (after the --dtype round trip), on every stored candidate of each held-out split.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

from benchmark.threads import limit_threads


def _parse() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument(
        "--train-splits", nargs="+", required=True, help="split folders under --data, pooled"
    )
    parser.add_argument("--eval-splits", nargs="+", required=True)
    parser.add_argument("--max-train", type=int, required=True, help="balanced training images")
    parser.add_argument("--channels", type=int, choices=(15, 3), required=True)
    parser.add_argument("--epochs", type=int, required=True)
    parser.add_argument("--lr", type=float, required=True)
    parser.add_argument("--weight-decay", type=float, required=True)
    parser.add_argument("--batch-size", type=int, required=True)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--threads", type=int, required=True)
    parser.add_argument("--dtype", choices=("float16", "float32"), required=True)
    parser.add_argument("--out", type=Path, required=True, help="weights file (.pt)")
    parser.add_argument("--results", type=Path, required=True, help="writes RESULTS.md and .csv")
    return parser.parse_args()


def _balanced(labels, n: int, rng):
    import numpy as np

    pos, neg = np.flatnonzero(labels), np.flatnonzero(~labels)
    k = min(n // 2, len(pos), len(neg))
    return np.sort(np.concatenate([rng.choice(pos, k, replace=False), rng.choice(neg, k, False)]))


def _metrics(scores, labels) -> dict[str, float]:
    pred = scores > 0
    tp = int((pred & labels).sum())
    fp = int((pred & ~labels).sum())
    fn = int((~pred & labels).sum())
    return {
        "n": len(labels),
        "positives": int(labels.sum()),
        "negatives": int((~labels).sum()),
        "accuracy": float((pred == labels).mean()),
        "precision": tp / max(tp + fp, 1),
        "recall": tp / max(tp + fn, 1),
    }


def main() -> None:
    args = _parse()
    limit_threads(args.threads)
    import numpy as np
    import torch

    from benchmark.grasp_data import load_split
    from grasping.classifier import TrainSettings, load_lenet, save_lenet, score_images, train_lenet

    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(args.seed)
    parts = [load_split(args.data, split) for split in args.train_splits]
    labels = np.concatenate([p.labels for p in parts])
    train_objects = sorted({o for p in parts for o in p.object_ids})
    pick = _balanced(labels, args.max_train, rng)
    x = np.concatenate([p.images for p in parts])[pick, : args.channels].astype(np.float32) / 255
    y = labels[pick].astype(np.int64)
    print(f"train: {len(pick)} balanced of {len(labels)} ({len(train_objects)} objects)")
    settings = TrainSettings(args.epochs, args.lr, args.weight_decay, args.batch_size, args.seed)
    t0 = time.perf_counter()
    net, losses = train_lenet(x, y, settings)
    train_s = time.perf_counter() - t0
    print(f"trained in {train_s:.0f} s, loss per epoch {[round(v, 4) for v in losses]}", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_lenet(net, args.out, getattr(torch, args.dtype))
    net = load_lenet(args.out)  # evaluate what is shipped

    rows = []
    train_scores = score_images(net, x)
    rows.append(
        {
            "split": "train (balanced sample)",
            "object": "all",
            **_metrics(train_scores, y.astype(bool)),
        }
    )
    for split in args.eval_splits:
        data = load_split(args.data, split)
        scores = score_images(net, data.images[:, : args.channels].astype(np.float32) / 255.0)
        rows.append({"split": split, "object": "all", **_metrics(scores, data.labels)})
        for i, object_id in enumerate(data.object_ids):
            mine = data.object_index == i
            rows.append(
                {"split": split, "object": object_id, **_metrics(scores[mine], data.labels[mine])}
            )
        print(rows[-len(data.object_ids) - 1], flush=True)
    _write(args, rows, losses, train_s, len(pick), train_objects)


def _write(args, rows, losses, train_s: float, n_train: int, train_objects) -> None:
    args.results.parent.mkdir(parents=True, exist_ok=True)
    csv_path = args.results.with_suffix(".csv")
    with open(csv_path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    command = "python scripts/experiments/grasp_classifier.py " + " ".join(sys.argv[1:])
    lines = [
        "# GPD LeNet grasp classifier on simulated YCB views",
        "",
        f"Command: `{command}`",
        "",
        f"Weights: `{args.out}` ({args.dtype}, {args.out.stat().st_size / 1e6:.1f} MB), "
        f"{args.channels}-channel images, {n_train} balanced training images from "
        f"{len(train_objects)} objects ({', '.join(train_objects)}), "
        f"{args.epochs} epochs in {train_s:.0f} s "
        f"({args.threads} threads), loss per epoch {', '.join(f'{v:.3f}' for v in losses)}.",
        "",
        "Labels: GPD's antipodal rule on the complete object (collision geoms of the settled "
        "scene); images from the partial (segmented) view. Positive = graspable; the classifier "
        "predicts positive when its margin score is > 0. Held-out sets: every stored candidate "
        "(up to half positives per view, see benchmark/grasp_data.py).",
        "",
        "| split | object | n | positives | negatives | accuracy | precision | recall |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['split']} | {r['object']} | {r['n']} | {r['positives']} | {r['negatives']} | "
            f"{r['accuracy']:.3f} | {r['precision']:.3f} | {r['recall']:.3f} |"
        )
    args.results.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.results.with_suffix('.md')} and {csv_path}")


if __name__ == "__main__":
    main()
