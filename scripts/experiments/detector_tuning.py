"""Choose the detector's arm rules on objects the benchmark never scores (results/detector_tuning).

Every variant of the arm rules (approach cone, the robot body above the table, distinct top 5) is
run on the partial cloud and on the true visual surface of eight YCB objects outside the
benchmark's ten, at seed 7 (no committed table uses it), with the same trial code as `bench run`.
The variants were written down before the run (70 deg was the a-priori guess); the benchmark uses
the best one on these objects (benchmark.methods.registry: 55 deg, the body rule and the
separation).
Writes <out>/trials.csv (via bench run), <out>/summary.md and <out>/tuning.md (success and
`infeasible` per variant, with this command line).

    MENAGERIE_ROOT=../shared/menagerie YCB_ROOT=../shared/ycb MUJOCO_GL=egl \
        python -m scripts.experiments.detector_tuning --out results/detector_tuning
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import math
import shlex
import sys
from pathlib import Path

from benchmark.methods.registry import (
    ARM_APPROACH_DIRECTION,
    MIN_SEPARATION_M,
    MIN_SEPARATION_RAD,
    Method,
    OracleCompleter,
    classifier_weights,
    detector_config,
)
from benchmark.results.trials import read_trials
from benchmark.run.config import RunConfig
from benchmark.run.runner import run_benchmark
from grasping.detector import GPDDetector

# Non-benchmark YCB objects of different shapes (boxes, cans, a bottle, a cup, a clamp, a ball).
OBJECTS = (
    "003_cracker_box,004_sugar_box,005_tomato_soup_can,011_banana,022_windex_bottle,"
    "051_large_clamp,065-g_cups,054_softball"
)
SEED = 7
POSES = 5

# The arm rules were chosen with GPD's hand search, before issue #26's.
_FULL = detector_config("gpd")
_OFF = dataclasses.replace(
    _FULL, approach_direction=None, arm_body=None, min_separation_m=0.0, min_separation_rad=0.0
)
_BODY = dataclasses.replace(_OFF, arm_body=_FULL.arm_body)
_SEPARATE = dataclasses.replace(
    _BODY, min_separation_m=MIN_SEPARATION_M, min_separation_rad=MIN_SEPARATION_RAD
)
# name -> detector config; "approach55" is the benchmark's
# (benchmark.methods.registry.detector_config)
_AT70 = dataclasses.replace(_FULL, approach_thresh_rad=math.radians(70.0))
VARIANTS = {
    "off": _OFF,
    "body": _BODY,
    "body_sep": _SEPARATE,
    "approach55": _FULL,
    "approach70": _AT70,
    "approach85": dataclasses.replace(_FULL, approach_thresh_rad=math.radians(85.0)),
    "approach70_nosep": dataclasses.replace(_AT70, min_separation_m=0.0, min_separation_rad=0.0),
}
assert _FULL.approach_direction == ARM_APPROACH_DIRECTION


@functools.cache
def _detector(variant: str) -> GPDDetector:
    from grasping.classifier import default_classifier

    classifier = default_classifier() if classifier_weights() is not None else None
    return GPDDetector(VARIANTS[variant], classifier)


def _method(variant: str, cloud: str) -> Method:
    completer = None if cloud == "partial" else functools.partial(OracleCompleter)
    return Method(f"{variant}-{cloud}", functools.partial(_detector, variant), completer)


# bench run's plug-in form NAME=module:factory needs module-level factories.
for _variant in VARIANTS:
    for _cloud in ("partial", "oracle"):
        globals()[f"{_variant}_{_cloud}"] = functools.partial(_method, _variant, _cloud)


def _table(out: Path, command: str) -> str:
    rows = read_trials(out / "trials.csv")
    rows = rows[rows["reason"] != "error"]
    lines = [
        "# Detector arm rules, chosen outside the benchmark",
        "",
        f"Command: `{command}`",
        "",
        f"Objects: {OBJECTS.replace(',', ', ')}; seed {SEED}, poses 0-{POSES - 1}; every variant "
        "on the same settled scenes, the refined collision hulls, and the LeNet shipped before "
        "this run (GPD's widths, trained on partial views only; the new one was trained after "
        "the values were frozen). Success in % of the trials, and trials whose five grasps all "
        "failed the IK check (`infeasible`).",
        "",
        "| variant | partial: success | partial: infeasible | oracle: success | "
        "oracle: infeasible |",
        "|---|---|---|---|---|",
    ]
    for variant in VARIANTS:
        cells = []
        for cloud in ("partial", "oracle"):
            m = rows[rows["method"] == f"{variant}-{cloud}"]
            n = len(m)
            cells += [
                f"{100 * m['success'].mean():.0f}% of {n}" if n else "-",
                f"{(m['reason'] == 'infeasible').sum()}" if n else "-",
            ]
        lines.append(f"| {variant} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    methods = tuple(
        f"{v}-{c}=scripts.experiments.detector_tuning:{v}_{c}"
        for v in VARIANTS
        for c in ("partial", "oracle")
    )
    config = RunConfig(
        objects=OBJECTS,
        trials=POSES,
        methods=methods,
        seed=SEED,
        workers=args.workers,
        save_artifacts=False,
    )
    run_benchmark(args.out, config, progress=True)
    command = shlex.join(["python", "-m", "scripts.experiments.detector_tuning", *sys.argv[1:]])
    (args.out / "tuning.md").write_text(_table(args.out, command))
    print((args.out / "tuning.md").read_text())


if __name__ == "__main__":
    main()
