r"""Generate the completion dataset (train / holdout_views / holdout_models) from the simulator.

Same flags as `bench completion generate` (benchmark/completion_cli.py). Example (the run behind
completion/checkpoints/small, see its README.md: processes in parallel, same arguments, disjoint
objects / splits):
  python scripts/completion_generate.py --views-per-object 28 --holdout-views 5 \
      --holdout-model-views 20 --seed 0 --splits train
  python scripts/completion_generate.py --views-per-object 28 --holdout-views 5 \
      --holdout-model-views 20 --seed 0 --splits holdout_views,holdout_models
Output: <cache>/../completion_data/v<version>/ unless --out is given (outside git). A progress bar
counts the views (--quiet: none).
"""

from __future__ import annotations

import sys

from benchmark.completion_cli import add_generate_arguments, run_generate
from completion.cli import script_main

if __name__ == "__main__":
    sys.exit(script_main(__doc__, add_generate_arguments, run_generate))
