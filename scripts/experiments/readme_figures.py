"""The README's pictures: the scene from outside, and the wrist depth image with the segmentation.

    python scripts/experiments/readme_figures.py [--object drill_box] [--pose 0] [--out docs/img]

The default object is the project's own drill_box proxy, so the committed pictures contain no
YCB-derived geometry (the YCB meshes are downloaded, never redistributed).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from benchmark.results.files import write_rgb_png
from benchmark.sim.objects import resolve_and_build
from benchmark.sim.world import World
from benchmark.viz.perception_figure import render_overview, save_perception_figure


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--object", default="drill_box")
    parser.add_argument("--pose", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("docs/img"))
    args = parser.parse_args()

    args.out.mkdir(parents=True, exist_ok=True)
    _, built = resolve_and_build(args.object)
    with World(built) as world:
        snap = world.snapshot(args.pose, seed=0, with_rgb=True)
        overview = render_overview(world.scene.model, world.scene.data)
    write_rgb_png(args.out / "scene.png", overview)
    save_perception_figure(args.out / "perception.png", snap.observation, snap.perception)
    print(f"wrote {args.out / 'scene.png'} and {args.out / 'perception.png'}")


if __name__ == "__main__":
    main()
