"""CPU inference time of the completion network per cloud (batch 1), small and paper configs.

Usage (MENAGERIE_ROOT, YCB_ROOT, MUJOCO_GL=egl set as for `bench`):
  python scripts/timing/completion_inference.py --threads 1,2 --runs 15 \
      --objects mustard_bottle,drill_box --out results/completion/inference.md --note "..."
Clouds: the benchmark's own segmented wrist-camera cloud of each object (benchmark_views, pose 0,
seed 0: what `bench run` feeds the completer). Per config and torch thread count, the median of
--runs calls of
- network: the forward pass alone on that cloud's normalised 2048-point FPS sample (eval mode,
  torch.no_grad; includes the network's internal FPS and kNN),
- full call: NetworkCompleter(points_world): FPS to 2048 + normalise + network + map back + merge,
- input FPS: the full call's first step alone, and the torch loop it replaced (3 runs).
small = the trained checkpoint completion/checkpoints/small/model.pt; paper = untrained weights
(seed 0; timing does not depend on the weights). Target: small full call <= 100 ms. Writes a
markdown file with the command, the machine's load average before and after, and --note.
"""

from __future__ import annotations

import argparse
import os
import shlex
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from completion.completer import NetworkCompleter, sample_input
from completion.config import CompletionConfig
from completion.model import CompletionNet, count_parameters
from completion.normalize import fit_partial
from completion.pointops import farthest_point_loop, farthest_point_sample

SMALL_CHECKPOINT = Path("completion/checkpoints/small/model.pt")


def _median_ms(fn: Callable[[], object], runs: int) -> float:
    fn()  # warm-up (allocator, kernels)
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1000.0 * statistics.median(times)


def _clouds(selector: str) -> dict[str, np.ndarray]:
    """object name -> segmented cloud (N, 3) world frame, pose 0, seed 0."""
    from benchmark.sim.views import benchmark_views

    return {view.spec.name: view.points_world for view in benchmark_views(selector, [0], seed=0)}


def _completers() -> dict[str, tuple[str, NetworkCompleter]]:
    torch.manual_seed(0)
    paper = NetworkCompleter(CompletionNet(CompletionConfig.paper()))
    return {
        "small": (
            f"trained ({SMALL_CHECKPOINT})",
            NetworkCompleter.from_checkpoint(SMALL_CHECKPOINT),
        ),
        "paper": ("untrained, seed 0", paper),
    }


def _network_input(cloud: np.ndarray, n_input: int) -> torch.Tensor:
    sample = sample_input(cloud, n_input, 64, np.random.default_rng(0))
    return torch.as_tensor(fit_partial(sample).apply(sample), dtype=torch.float32)[None]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", default="1,2", help="comma-separated torch thread counts")
    parser.add_argument("--runs", type=int, default=15)
    parser.add_argument("--objects", default="mustard_bottle,drill_box")
    parser.add_argument("--out", type=Path, default=None, help="write this markdown file")
    parser.add_argument("--note", default="", help="a line for the file (e.g. other load)")
    args = parser.parse_args()
    load_before = os.getloadavg()
    clouds = _clouds(args.objects)
    completers = _completers()
    torch.set_num_threads(1)
    counts = {name: count_parameters(c.model) for name, (_, c) in completers.items()}
    lines = [
        "| cloud (points) | config | weights | params in use | threads | network ms "
        "| full call ms |",
        "|---|---|---|---|---|---|---|",
    ]
    fps_lines = [
        "| cloud (points) | input FPS ms (completion.farthest_point) | torch loop ms (before) |"
    ]
    fps_lines.append("|---|---|---|")
    for threads in (int(t) for t in args.threads.split(",")):
        torch.set_num_threads(threads)
        for cloud_name, cloud in clouds.items():
            label = f"{cloud_name} ({len(cloud)})"
            for name, (weights, completer) in completers.items():
                x = _network_input(cloud, completer.model.cfg.n_input)

                def forward(net: CompletionNet = completer.model, x: torch.Tensor = x) -> None:
                    with torch.no_grad():
                        net(x)

                net_ms = _median_ms(forward, args.runs)
                call_ms = _median_ms(lambda c=completer, p=cloud: c(p), args.runs)
                row = f"| {label} | {name} | {weights} | {counts[name].in_use:,} | {threads} "
                lines.append(row + f"| {net_ms:.1f} | {call_ms:.1f} |")
                print(lines[-1], flush=True)
            if threads == 1:
                t = torch.as_tensor(cloud, dtype=torch.float64)[None]
                first = farthest_point_sample(t, 1)[0]
                new_ms = _median_ms(lambda t=t: farthest_point_sample(t, 2048), args.runs)
                old_ms = _median_ms(lambda t=t, f=first: farthest_point_loop(t, 2048, f), 3)
                fps_lines.append(f"| {label} | {new_ms:.1f} | {old_ms:.1f} |")
                print(fps_lines[-1], flush=True)
    load_after = os.getloadavg()
    command = shlex.join(["python", *sys.argv])
    text = "\n".join(
        [
            "# Completion inference time on CPU (batch 1)",
            "",
            f"Command: `{command}`",
            "",
            f"torch {torch.__version__}, {os.cpu_count()} CPUs; load average (1, 5, 15 min) "
            f"before {load_before[0]:.2f} {load_before[1]:.2f} {load_before[2]:.2f}, after "
            f"{load_after[0]:.2f} {load_after[1]:.2f} {load_after[2]:.2f}. Median of "
            f"{args.runs} calls each (scripts/timing/completion_inference.py docstring: what is "
            "timed). Clouds: the benchmark's segmented wrist-camera cloud, pose 0, seed 0.",
            *(["", args.note] if args.note else []),
            "",
            *lines,
            "",
            "Input FPS (N -> 2048 points, float64, 1 thread): `completion.farthest_point` selects "
            "the same indices as the torch loop it replaced (tests/test_completion_fps.py).",
            "",
            *fps_lines,
            "",
        ]
    )
    if args.out is not None:
        args.out.write_text(text)
        print(args.out)


if __name__ == "__main__":
    main()
