"""Short-budget ablations of the completion network at the small config: the paper's Table II
(architecture variants A-D) and Table III (GT normalisation "baseline" vs "paper").

Usage (the command behind results/completion/ablation.md):

    D=~/.cache/sim3dsgrasp/completion_data
    python scripts/experiments/completion_ablation.py --train $D/v1_train_b/train --eval $D/v1 \
        --epochs 2 --batch-size 4 --seed 0 --threads 1 \
        --runs ~/.cache/sim3dsgrasp/completion_runs/ablation --report results/completion/ablation.md

Trains five runs from scratch on the SAME data, seed and budget (resumable: a rerun skips what is
done): A (neither), B (skip connections), C (offset-attention), D (both), all with the paper's
normalisation, and D with the baseline normalisation. Each is then scored on eval/holdout_views
and eval/holdout_models as the paper's tables are: L2 Chamfer x 1000 between the dense output and
the GT, both in the run's own normalised frame (paper: the partial's T_p, S_p; baseline: the GT's
own centroid and radius, which a robot would not know), mean over views. A budget this short ranks
the variants early in training only; the shipped checkpoint (completion/checkpoints/small) is
a separate, longer run.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

from completion.completer import NetworkCompleter
from completion.config import CompletionConfig
from completion.model import CompletionNet
from completion.pointops import chamfer_distance
from completion.training import CHECKPOINT, TrainConfig
from completion.training_job import InMemoryPairs, run_training

RUNS = (
    ("A", "paper", "A: no skip, no offset-attention"),
    ("B", "paper", "B: + skip connections"),
    ("C", "paper", "C: + offset-attention"),
    ("D", "paper", "D: both (3DSGrasp)"),
    ("D", "baseline", "D, baseline normalisation"),
)
SPLITS = ("holdout_views", "holdout_models")


@torch.no_grad()
def _mean_l2_x1000(model: CompletionNet, pairs: InMemoryPairs, batch: int = 8) -> float:
    model.eval()
    total = 0.0
    for start in range(0, len(pairs), batch):
        partial, gt = pairs.partial[start : start + batch], pairs.gt[start : start + batch]
        total += float(chamfer_distance(model(partial).dense, gt, "l2").sum())
    return 1000.0 * total / len(pairs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", type=Path, nargs="+", required=True, help="train split folders")
    parser.add_argument("--eval", type=Path, required=True, help="folder with the holdout splits")
    parser.add_argument("--epochs", type=int, required=True)
    parser.add_argument("--batch-size", type=int, required=True)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--threads", type=int, required=True)
    parser.add_argument("--runs", type=Path, required=True, help="one run folder per variant here")
    parser.add_argument("--report", type=Path, required=True)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    rows = []
    for variant, norm, label in RUNS:
        run_dir = args.runs / f"{variant}_{norm}"
        start = time.perf_counter()
        run_training(
            args.train,
            run_dir,
            CompletionConfig.small(variant),
            args.epochs,
            args.batch_size,
            args.seed,
            train_config=TrainConfig(norm_mode=norm),
            log=lambda line, tag=f"[{variant} {norm}]": print(tag, line, flush=True),
        )
        model = NetworkCompleter.from_checkpoint(run_dir / CHECKPOINT).model
        scores = [_mean_l2_x1000(model, InMemoryPairs(args.eval / s, norm)) for s in SPLITS]
        minutes = (time.perf_counter() - start) / 60.0
        print(f"[{variant} {norm}] L2 CD x1000 {scores} ({minutes:.1f} min)", flush=True)
        rows.append((label, norm, sum(p.numel() for p in model.parameters()), *scores))
    n_train = sum(json.loads((d / "manifest.json").read_text())["count"] for d in args.train)
    command = "python scripts/experiments/completion_ablation.py " + " ".join(sys.argv[1:])
    lines = [
        "# Completion ablations at the small config (Table II and Table III, short budget)",
        "",
        f"Command: `{command}`",
        "",
        f"Every run: small config, {n_train} training views, {args.epochs} epochs, batch "
        f"{args.batch_size}, seed {args.seed}, CPU. L2 Chamfer x 1000 of the dense output against "
        "the GT in the run's own normalised frame (the paper's convention), mean over views. "
        "This budget ranks the variants EARLY in training only.",
        "",
        "| run | GT normalisation | parameters | seen (holdout views) | unseen (holdout models) |",
        "|---|---|---|---|---|",
        *[f"| {r[0]} | {r[1]} | {r[2]:,} | {r[3]:.2f} | {r[4]:.2f} |" for r in rows],
        "",
        "Paper (31 M config, 200 epochs, its own data): Table II A 1.15, B 1.02, C 0.98, D 0.92; "
        "Table III 3DSGrasp baseline norm. 1.44 vs paper norm. 0.92.",
        "",
    ]
    args.report.parent.mkdir(parents=True, exist_ok=True)
    args.report.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
