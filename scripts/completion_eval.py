r"""Completion evaluation like 3DSGrasp's Table I: seen (holdout views) vs unseen (holdout models).

Same flags as `bench completion eval` (benchmark/completion_cli.py, completion/eval_table.py).
Step 1 (per method, can run separately; writes <out>/rows/<split>__<method>.csv, one row per view):
  python scripts/completion_eval.py rows --data ~/.cache/sim3dsgrasp/completion_data/v1 \
      --methods none,mirror,network --checkpoint completion/checkpoints/small/model.pt \
      --max-views-per-object 5 --out results/completion
Step 2 (tables from every rows file present):
  python scripts/completion_eval.py table --out results/completion
"""

from __future__ import annotations

import sys

from benchmark.completion_cli import add_eval_arguments, run_eval, script_main

if __name__ == "__main__":
    sys.exit(script_main(__doc__, add_eval_arguments, run_eval))
