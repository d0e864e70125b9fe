"""Generate the grasp classifier's training / held-out data in simulation (benchmark.grasp_data).

Run (the commands behind the shipped classifier: four processes side by side, ~30 min on 2 busy
cores; the train split was made by two processes to finish in time: A stopped after
036_wood_block, B made the rest in its own folder, whose duplicate 036_wood_block was removed):
  python scripts/tools/generate_grasp_data.py --split train --views 5                      # A
  python scripts/tools/generate_grasp_data.py --split train --views 5 \
      --out ~/.cache/sim3dsgrasp/grasp_data/train_b_root \
      --objects 051_large_clamp,050_medium_clamp,044_flat_screwdriver,042_adjustable_wrench,\
040_large_marker,038_padlock                                                         # B
  python scripts/tools/generate_grasp_data.py --split heldout_objects --views 4
  python scripts/tools/generate_grasp_data.py --split heldout_views --views 2 --objects \
      004_sugar_box,007_tuna_fish_can,008_pudding_box,013_apple,016_pear,022_windex_bottle,\
026_sponge,036_wood_block,038_padlock,040_large_marker,042_adjustable_wrench,\
044_flat_screwdriver,050_medium_clamp,051_large_clamp
(the held-out views skip the four slowest-settling round training objects to save time).

Objects default to benchmark.grasp_data.TRAIN_OBJECTS (train, heldout_views) or HELDOUT_OBJECTS
(heldout_objects); the seed defaults to SPLIT_SEEDS[split]. Output: --out (default
~/.cache/sim3dsgrasp/grasp_data)/<split>/*.npz + manifest.json.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from benchmark.threads import limit_threads


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--split", required=True, choices=("train", "heldout_views", "heldout_objects")
    )
    parser.add_argument("--views", type=int, required=True, help="views (poses) per object")
    parser.add_argument("--objects", default=None, help="comma-separated YCB ids (default: above)")
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--max-per-view", type=int, default=200)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    limit_threads(args.threads)
    from benchmark import grasp_data as gd

    if args.objects:
        objects = args.objects.split(",")
    else:
        objects = gd.HELDOUT_OBJECTS if args.split == "heldout_objects" else gd.TRAIN_OBJECTS
    seed = gd.SPLIT_SEEDS[args.split] if args.seed is None else args.seed
    manifest = gd.generate(
        args.out or gd.default_data_dir(),
        objects,
        args.views,
        seed,
        args.split,
        gd.GraspDataConfig(max_per_view=args.max_per_view),
        progress=True,
    )
    pos = sum(m["positives"] for m in manifest["objects"].values())
    neg = sum(m["negatives"] for m in manifest["objects"].values())
    print(f"{args.split}: {pos} positives, {neg} negatives kept")


if __name__ == "__main__":
    main()
