r"""Train the completion network on a simulator dataset (CPU), then export a small checkpoint.

Same flags as `bench completion train` (benchmark/completion_cli.py, completion/train_run.py).
The run behind completion/checkpoints/small (see its README.md for the numbers):
  python scripts/completion_train.py \
      --data ~/.cache/sim3dsgrasp/completion_data/v1_train_a/train \
             ~/.cache/sim3dsgrasp/completion_data/v1_train_b/train \
      --out ~/.cache/sim3dsgrasp/completion_runs/small_d --config small --variant D \
      --epochs 30 --batch-size 4 --seed 0 --threads 1 --time-budget-min 65 \
      --export completion/checkpoints/small
Resumable: rerun the same command and training continues from <out>/checkpoint.pt (epochs already
in the checkpoint are skipped in well under a second, so --epochs <done> just re-exports). With
--time-budget-min, training stops when one more epoch as long as the last would end past the
budget (the epochs reached are in log.csv).
"""

from __future__ import annotations

import sys

from benchmark.completion_cli import add_train_arguments, run_train, script_main

if __name__ == "__main__":
    sys.exit(script_main(__doc__, add_train_arguments, run_train))
