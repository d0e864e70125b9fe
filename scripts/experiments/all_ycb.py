"""The first all-YCB table, by object family: results/all_ycb/families.md from a finished run.

The run (every YCB object the catalogue builds, 10 poses, seed 0; wall time in its run.json):

    bench run --objects ycb --trials 10 --methods gpd,gpd+completion,gpd+oracle --workers 2 \
        --no-save-artifacts --out results/all_ycb

then `python scripts/experiments/all_ycb.py --run results/all_ycb` writes families.md (success
per YCB family and method, paired against gpd: benchmark/report/families.py).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from benchmark.report.families import family_markdown, family_table
from benchmark.results.trials import read_trials


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="the finished bench run folder")
    args = parser.parse_args()
    meta = json.loads((args.run / "run.json").read_text())
    methods = [m["name"] for m in meta["methods"]]
    table = family_table(read_trials(args.run / "trials.csv"), methods)
    text = (
        f"# Success per YCB family ({args.run})\n\n"
        f"Command: `python scripts/experiments/all_ycb.py --run {args.run}`; the run: "
        f"`{' '.join(meta['command'][1:]) if meta['command'] else ''}` (seed {meta['seed']}, "
        f"{meta.get('wall_s', float('nan')) / 60:.0f} min wall). Cells: success rate "
        "(successes/trials); for the other methods, trials only gpd won / only the method won "
        "and the exact McNemar p, paired by pose.\n\n" + family_markdown(table, methods)
    )
    (args.run / "families.md").write_text(text)
    table.to_csv(args.run / "families.csv", index=False, float_format="%.6g")
    print(text)


if __name__ == "__main__":
    main()
