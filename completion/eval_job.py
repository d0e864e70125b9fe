"""Completion evaluation files like 3DSGrasp's Table I: seen (holdout views) vs unseen (holdout
models), for `bench completion eval`.

Step 1, `write_rows`: per method and split, <out>/rows/<split>__<method>.csv with one row per view
(metrics of completion/view_metrics.py), headed by the command that made it. Methods can run in
separate processes. Step 2, `write_table`: <out>/table.md and table.csv from every rows file
present: mean over objects of the per-object mean, the median over objects, the network against
each baseline, and per-object tables.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from completion.completer import NetworkCompleter
from completion.eval_columns import METRICS, TRAINED_FRAME_CD
from completion.metrics import ACCURACY_FIELDS
from completion.normalize import GtNormMode
from completion.training import load_checkpoint
from completion.view_metrics import (
    Method,
    completer_method,
    evaluate,
    mean_over_objects,
    mirror_method,
    no_completion,
    per_object,
)

SPLITS = {"holdout_views": "seen (holdout views)", "holdout_models": "unseen (holdout models)"}
METHODS = ("none", "mirror", "network")
METRIC_NAMES = {
    "cd_l2_x1000": "L2 CD x1000",
    "cd_l1_x1000": "L1 CD x1000",
    "fscore_0.01": "F@0.01",
    "completion_p50_mm": "p50 mm",
    "completion_p90_mm": "p90 mm",
    "completion_coverage_5mm": "coverage@5mm",
}


def trained_norm(checkpoint: Path) -> GtNormMode:
    """The GT normalisation a checkpoint was trained with (checkpoints before the Table III
    switch: "paper")."""
    mode: GtNormMode = load_checkpoint(checkpoint).get("train_config", {}).get("norm_mode", "paper")
    return mode


def make_methods(names: Sequence[str], checkpoint: Path | None) -> dict[str, Method]:
    """name -> Method for names in METHODS; "network" loads `checkpoint`."""
    methods: dict[str, Method] = {}
    for name in names:
        if name == "none":
            methods[name] = no_completion
        elif name == "mirror":
            methods[name] = mirror_method
        elif name == "network":
            if checkpoint is None:
                raise ValueError("the network method needs a checkpoint")
            methods[name] = completer_method(NetworkCompleter.from_checkpoint(checkpoint))
        else:
            raise ValueError(f"unknown method {name!r}: choose from {', '.join(METHODS)}")
    return methods


def write_rows(
    data: Path | Sequence[Path],
    methods: dict[str, Method],
    out: Path,
    command: str,
    splits: Sequence[str] = tuple(SPLITS),
    max_views_per_object: int | None = None,
    progress: bool = True,
    trained_norms: Mapping[str, GtNormMode] | None = None,
) -> list[Path]:
    """Evaluate each method on <data>/<split> for each split (the views of several data folders
    pooled); returns the rows files written. `trained_norms`: as `evaluate`'s."""
    folders = [data] if isinstance(data, Path) else list(data)
    rows_dir = out / "rows"
    rows_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, method in methods.items():
        for split in splits:
            rows = [
                row
                for folder in folders
                for row in evaluate(
                    folder / split, {name: method}, max_views_per_object, progress, trained_norms
                )
            ]
            path = rows_dir / f"{split}__{name}.csv"
            with path.open("w", newline="") as f:
                f.write(f"# {command}\n")
                fields = ["object_id", "method", "view", *METRICS, TRAINED_FRAME_CD]
                writer = csv.DictWriter(f, fieldnames=fields)
                writer.writeheader()
                writer.writerows(rows)
            paths.append(path)
    return paths


def _read_rows(path: Path) -> tuple[str, list[dict[str, str]]]:
    with path.open() as f:
        command = f.readline().removeprefix("# ").strip()
        return command, list(csv.DictReader(f))


def _fmt(metric: str, value: float) -> str:
    if np.isnan(value):
        return "-"
    return (
        f"{value:.3f}" if metric in ("fscore_0.01", "completion_coverage_5mm") else f"{value:.2f}"
    )


# One split's per-object means, (method, object_id) -> metric -> value (per_object), and its
# means over objects, method -> metric -> value (mean_over_objects).
_ObjectMeans = dict[tuple[str, str], dict[str, float]]
_MethodMeans = dict[str, dict[str, float]]

_TITLE = (
    "# Completion, Table I style (seen = holdout views of training objects, "
    "unseen = holdout models)"
)
_ABOUT = (
    "Completion on the simulator's data, metrics in the partial's normalised frame (GT and "
    "proposal mapped with the partial's T_p, S_p), mean over objects of the per-object mean. "
    "F@0.01: threshold 0.01 normalised units = 1% of the partial's max radius (sub-mm to "
    "~1.5 mm here), so the observed points themselves (none) score well on it. Proposals: "
    "none = the 2048-point partial; mirror = mirrored + observed; network = 6144 predicted + "
    "2048 observed (the paper's PC)."
)
# The cells of the per-object tables, "/"-separated.
_OBJECT_CELL = ("cd_l2_x1000", "fscore_0.01", *ACCURACY_FIELDS[1:])
_CSV_FIELDS = (
    "split",
    "object_id",
    "method",
    *METRICS,
    "cd_l2_x1000_median",
    "n_views",
    "n_objects",
)


def write_table(out: Path, command: str) -> Path:
    """table.md + table.csv in `out` from out/rows/*.csv (the splits that have rows; at least one,
    FileNotFoundError otherwise); `command` (this step's) joins the rows' commands in the header.
    Returns table.md."""
    objects, means, commands = _read_splits(out)
    # The methods of the first split, in METHODS order, make every table's columns.
    methods = [m for m in METHODS if m in next(iter(means.values()))]
    lines = _summary_lines(means, methods, [*commands, command])
    for split in means:
        lines += _per_object_lines(split, objects[split], means[split], methods)
    (out / "table.md").write_text("\n".join(lines) + "\n")
    _write_csv(out / "table.csv", commands, _csv_rows(objects, means, methods))
    return out / "table.md"


def _read_splits(out: Path) -> tuple[dict[str, _ObjectMeans], dict[str, _MethodMeans], list[str]]:
    """The per-object means and the means over objects of each split (in SPLITS order) that has
    rows files in out/rows, and the rows' commands, each once, in reading order."""
    objects: dict[str, _ObjectMeans] = {}
    means: dict[str, _MethodMeans] = {}
    commands: list[str] = []
    for split in SPLITS:
        rows: list[dict] = []
        for path in sorted((out / "rows").glob(f"{split}__*.csv")):
            row_command, r = _read_rows(path)
            rows += r
            commands.append(row_command)
        if rows:
            objects[split] = per_object(rows)
            means[split] = mean_over_objects(objects[split])
    if not means:
        raise FileNotFoundError(f"no {out}/rows/<split>__*.csv: run the rows step first")
    return objects, means, list(dict.fromkeys(commands))


def _summary_lines(
    means: dict[str, _MethodMeans], methods: list[str], commands: list[str]
) -> list[str]:
    """Title, commands, the mean table (a row per method, a column per split and metric), the
    medians and the network against each baseline."""
    lines = [
        _TITLE,
        "",
        _ABOUT,
        "",
        "Commands:",
        "",
        *[f"    {c}" for c in commands],
        "",
        "| Method | "
        + " | ".join(f"{SPLITS[s]} {METRIC_NAMES[m]}" for s in means for m in METRICS)
        + " |",
        "|---|" + "---|" * (len(means) * len(METRICS)),
    ]
    for method in methods:
        cells = [_fmt(m, means[s][method][m]) for s in means for m in METRICS]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Median over objects of the per-object mean L2 CD x1000 (robust to a few failures): "
        + "; ".join(
            f"{SPLITS[s]}: "
            + ", ".join(f"{m} {means[s][m]['cd_l2_x1000_median']:.2f}" for m in methods)
            for s in means
        ),
        "",
        "Network vs baselines, mean L2 CD x1000 (lower is better):",
        "",
    ]
    if "network" in methods:
        lines += _network_vs_baselines(means)
    return lines


def _network_vs_baselines(means: dict[str, _MethodMeans]) -> list[str]:
    """One line per split and baseline (none, mirror) that has rows: the network's mean L2 CD
    against the baseline's."""
    lines = []
    for s in means:
        net = means[s]["network"]["cd_l2_x1000"]
        for base in ("none", "mirror"):
            if base in means[s]:
                b = means[s][base]["cd_l2_x1000"]
                lines.append(
                    f"- {SPLITS[s]}: network {net:.2f} vs {base} {b:.2f} "
                    f"({100.0 * (b - net) / b:+.1f}% {'better' if net < b else 'WORSE'})"
                )
    return lines


def _object_ids(objects: _ObjectMeans) -> list[str]:
    """The objects of one split, in table order."""
    return sorted({o for (_, o) in objects})


def _per_object_lines(
    split: str,
    objects: _ObjectMeans,
    means: _MethodMeans,
    methods: list[str],
) -> list[str]:
    """One split's per-object table: a row per object, a column per method ("-" where the
    method has no rows for that object)."""
    n_obj = int(means[methods[0]]["n_objects"])
    lines = [
        "",
        f"## Per object, {SPLITS[split]} ({n_obj} objects), L2 CD x1000 / F@0.01 / "
        "p90 mm / coverage@5mm",
        "",
        "| Object | views | " + " | ".join(methods) + " |",
        "|---|---|" + "---|" * len(methods),
    ]
    for obj in _object_ids(objects):
        vals = [objects.get((m, obj)) for m in methods]
        n = int(vals[0]["n_views"]) if vals[0] else 0
        cells = [" / ".join(_fmt(m, v[m]) for m in _OBJECT_CELL) if v else "-" for v in vals]
        lines.append(f"| {obj} | {n} | " + " | ".join(cells) + " |")
    return lines


def _csv_rows(
    objects: dict[str, _ObjectMeans], means: dict[str, _MethodMeans], methods: list[str]
) -> list[dict]:
    """table.csv's rows: per split, each (object, method) that has rows, then each method's
    means over objects (object_id MEAN)."""
    rows = []
    for s in means:
        for obj in _object_ids(objects[s]):
            for m in methods:
                if v := objects[s].get((m, obj)):
                    rows.append({"split": s, "object_id": obj, "method": m, **v})
        for m in methods:
            rows.append({"split": s, "object_id": "MEAN", "method": m, **means[s][m]})
    return rows


def _write_csv(path: Path, commands: list[str], rows: list[dict]) -> None:
    """The rows under a header of the rows' commands (one "# " line each)."""
    with path.open("w", newline="") as f:
        for c in commands:
            f.write(f"# {c}\n")
        writer = csv.DictWriter(f, fieldnames=_CSV_FIELDS)
        writer.writeheader()
        writer.writerows(rows)
