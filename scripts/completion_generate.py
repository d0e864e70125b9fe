r"""Generate the completion dataset (train / holdout_views / holdout_models) from the simulator.

Same flags as `bench completion generate` (benchmark/completion_cli.py). Example (half of the data
behind completion/checkpoints/small_bench, see its README.md; data seeds are >= 1000):
  python scripts/completion_generate.py --views-per-object 150 --holdout-views 15 \
      --holdout-model-views 0 --seed 1000 --viewpoints benchmark --splits train,holdout_views \
      --objects 001_chips_can,006_mustard_bottle,025_mug,052_extra_large_clamp,009_gelatin_box
Output: <cache>/../completion_data/v<version>/ unless --out is given (outside git). A progress bar
counts the views (--quiet: none).
"""

from __future__ import annotations

import sys

from benchmark.completion_cli import add_generate_arguments, run_generate, script_main

if __name__ == "__main__":
    sys.exit(script_main(__doc__, add_generate_arguments, run_generate))
