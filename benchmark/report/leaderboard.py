"""The completion leaderboard: every completer's accuracy beside the grasp success it buys.

Inputs, all committed (`bench leaderboard commands` prints what makes them):
- accuracy on the leaderboard's held-out views: <accuracy>/<name>/rows/<split>__<method>.csv
  (`bench completion eval rows`): the mean over objects of each object's mean, for the ten
  benchmark objects and for the other training objects (split holdout_views: other views of
  objects the networks trained on) and for the held-out objects (split holdout_models);
- grasp success: the `bench run` folders <runs>/ten-seed<S> and <runs>/ycb-seed<S>, every method
  on the same scenes: success with its 95% Wilson interval, the paired gain over `gpd` with its
  95% interval (benchmark.report.tables), and the completion's p90 mm on those trials.

Beside the table: Spearman's rank correlation between the completers' p90 on the all-YCB trials
and their all-YCB success, with a 95% interval (Fisher's z with the variance 1.06 / (n - 3) of
Fieller, Hartley and Pearson, Biometrika 1957).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.stats import norm, spearmanr

from benchmark.report.tables import BASELINE, paired_tests, summarize
from benchmark.results.files import markdown_table
from benchmark.results.run_folder import TRIALS_CSV
from benchmark.results.trials import read_trials

LEADERBOARD_MD = "leaderboard.md"
LEADERBOARD_CSV = "leaderboard.csv"
# The generated blocks (benchmark.report.doc_blocks) of README.md (leaderboard_summary) and of
# docs/results.md (leaderboard_tables at level ###).
SUMMARY_BLOCK, TABLES_BLOCK = "bench leaderboard table: summary", "bench leaderboard table"
ACCURACY_METRICS = {
    "cd_l2_x1000": "L2 CD x1000",
    "completion_p50_mm": "p50 mm",
    "completion_p90_mm": "p90 mm",
    "completion_coverage_5mm": "cov@5mm",
}
# Accuracy groups: (label, split of the eval rows, whether the object is one of the ten).
GROUPS = (
    ("ten", "holdout_views", True),
    ("other", "holdout_views", False),
    ("held-out objects", "holdout_models", None),
)


@dataclass(frozen=True)
class Entry:
    """One leaderboard row: the `bench run` method, and where its accuracy rows are (folder
    under the accuracy root and the method name inside the rows files; None: not evaluated on
    the views, e.g. the oracles)."""

    method: str
    accuracy_folder: str | None = None
    accuracy_method: str = "network"
    learned: bool = False


def read_accuracy(root: Path, entry: Entry, ten: set[str]) -> dict[str, float]:
    """`group metric` -> value (the mean over objects of per-object means) for one entry."""
    out: dict[str, float] = {}
    if entry.accuracy_folder is None:
        return out
    for label, split, in_ten in GROUPS:
        path = root / entry.accuracy_folder / "rows" / f"{split}__{entry.accuracy_method}.csv"
        if not path.is_file():
            continue
        rows = pd.read_csv(path, comment="#")
        if in_ten is not None:
            rows = rows[rows["object_id"].isin(ten) == in_ten]
        per_object = rows.groupby("object_id")[list(ACCURACY_METRICS)].mean()
        for metric, value in per_object.mean().items():
            out[f"{label} {metric}"] = float(value)
    return out


def _folders(runs: Path, tag: str) -> list[Path]:
    return sorted(p for p in runs.glob(f"{tag}-seed*") if (p / TRIALS_CSV).is_file())


def read_runs(runs: Path, tag: str) -> pd.DataFrame:
    """Every trial of the <runs>/<tag>-seed* folders."""
    folders = _folders(runs, tag)
    if not folders:
        return pd.DataFrame()
    return pd.concat([read_trials(f / TRIALS_CSV) for f in folders], ignore_index=True)


def success_columns(trials: pd.DataFrame, methods: Sequence[str], tag: str) -> pd.DataFrame:
    """Per method: `<tag> rate|low|high|gain|gain_low|gain_high|pairs|p90` (fractions, mm)."""
    if trials.empty:
        return pd.DataFrame(index=list(methods))
    present = [m for m in methods if m in set(trials["method"])]
    avg = summarize(trials, present, []).set_index("method")
    tests = {t.method: t for t in paired_tests(trials, present)}
    rows = {}
    for method in present:
        mine = trials[(trials["method"] == method) & (trials["reason"] != "error")]
        p90 = pd.to_numeric(mine["completion_p90_mm"], errors="coerce")
        row = {
            f"{tag} rate": avg.loc[method, "rate"],
            f"{tag} low": avg.loc[method, "ci_low"],
            f"{tag} high": avg.loc[method, "ci_high"],
            f"{tag} p90": float(p90.median()) if p90.notna().any() else math.nan,
        }
        test = tests.get(method)
        if test is not None:
            low, high = test.gain_interval
            row |= {
                f"{tag} gain": test.gain,
                f"{tag} gain_low": low,
                f"{tag} gain_high": high,
                f"{tag} pairs": test.n_pairs,
            }
        rows[method] = row
    return pd.DataFrame.from_dict(rows, orient="index").reindex(list(methods))


def spearman_interval(x: Sequence[float], y: Sequence[float]) -> tuple[float, float, float, int]:
    """(rho, low, high, n) of Spearman's rank correlation with its 95% interval (Fisher's z,
    variance 1.06 / (n - 3)); NaNs dropped; (nan, nan, nan, n) below 4 pairs."""
    xy = np.array([(a, b) for a, b in zip(x, y, strict=True) if np.isfinite(a) and np.isfinite(b)])
    n = len(xy)
    if n < 4:
        return math.nan, math.nan, math.nan, n
    rho = float(spearmanr(xy[:, 0], xy[:, 1]).statistic)
    if abs(rho) >= 1.0:
        return rho, rho, rho, n
    z, half = math.atanh(rho), float(norm.ppf(0.975)) * math.sqrt(1.06 / (n - 3))
    return rho, math.tanh(z - half), math.tanh(z + half), n


def rank_inversions(table: pd.DataFrame, ratio: float = 1.5) -> list[tuple[str, str]]:
    """(worse, better) pairs of learned completers where `worse` has at least `ratio` times the
    all-YCB p90 of `better` and yet a success rate above `better`'s by more than its interval
    (its 95% lower bound above better's rate)."""
    learned = table[table["learned"]]
    if "ycb p90" not in learned or "ycb low" not in learned:
        return []
    pairs = []
    for worse, w in learned.iterrows():
        for better, b in learned.iterrows():
            if w["ycb p90"] >= ratio * b["ycb p90"] and w["ycb low"] > b["ycb rate"]:
                pairs.append((str(worse), str(better)))
    return pairs


def leaderboard(
    entries: Sequence[Entry], accuracy_root: Path, runs: Path, ten: set[str]
) -> pd.DataFrame:
    """One row per entry: accuracy by group (`ten`: the object ids of the benchmark's ten),
    success and gain on the ten and on all YCB."""
    methods = [e.method for e in entries]
    ten_trials, ycb_trials = read_runs(runs, "ten"), read_runs(runs, "ycb")
    accuracy = pd.DataFrame.from_dict(
        {e.method: read_accuracy(accuracy_root, e, ten) for e in entries}, orient="index"
    ).reindex(methods)
    table = pd.concat(
        [
            accuracy,
            success_columns(ten_trials, methods, "ten"),
            success_columns(ycb_trials, methods, "ycb"),
        ],
        axis=1,
    )
    table.insert(0, "learned", [e.learned for e in entries])
    table.index.name = "method"
    return table


def _num(value: float, digits: int) -> str:
    return "" if value is None or not np.isfinite(value) else f"{value:.{digits}f}"


def _rate(row: pd.Series, tag: str) -> str:
    rate = row.get(f"{tag} rate", math.nan)
    if not np.isfinite(rate):
        return ""
    return f"{100 * rate:.1f} [{100 * row[f'{tag} low']:.1f}, {100 * row[f'{tag} high']:.1f}]"


def _gain(row: pd.Series, tag: str) -> str:
    gain = row.get(f"{tag} gain", math.nan)
    if not np.isfinite(gain):
        return ""
    low, high = row[f"{tag} gain_low"], row[f"{tag} gain_high"]
    return f"{100 * gain:+.1f} [{100 * low:+.1f}, {100 * high:+.1f}]"


def _accuracy_cells(row: pd.Series) -> list[str]:
    """CD, p50, p90, coverage on the ten and on the other objects; CD and p90 on the held-out
    objects."""
    digits = {"cd_l2_x1000": 2, "completion_p50_mm": 2, "completion_p90_mm": 2}
    cells = []
    for label, metrics in (
        ("ten", ACCURACY_METRICS),
        ("other", ACCURACY_METRICS),
        ("held-out objects", ("cd_l2_x1000", "completion_p90_mm")),
    ):
        for metric in metrics:
            cells.append(_num(row.get(f"{label} {metric}", math.nan), digits.get(metric, 3)))
    return cells


def ranked(table: pd.DataFrame) -> pd.DataFrame:
    """The rows by all-YCB success, then success on the ten, best first; unmeasured last, in
    their order."""
    keys = [c for c in ("ycb rate", "ten rate") if c in table]
    if not keys:
        return table
    return table.sort_values(keys, ascending=False, na_position="last", kind="stable")


def _accuracy_table(table: pd.DataFrame) -> str:
    per_group = list(ACCURACY_METRICS.values())
    header = [
        "method",
        *(f"ten {m}" for m in per_group),
        *(f"other {m}" for m in per_group),
        "held-out objects L2 CD x1000", "held-out objects p90 mm",
    ]  # fmt: skip
    rows = [[f"`{method}`", *_accuracy_cells(row)] for method, row in ranked(table).iterrows()]
    return markdown_table(pd.DataFrame(rows, columns=header), index=False)


def _success_table(table: pd.DataFrame, with_accuracy: bool = False) -> str:
    """Success and gain on the ten and on all YCB; `with_accuracy`: the ten's held-out p90 first
    (the README's one table)."""
    header = [
        "method", "ten success % [95%]", "ten gain over gpd [95%]", "all-YCB trials p90 mm",
        "all-YCB success % [95%]", "all-YCB gain over gpd [95%]",
    ]  # fmt: skip
    if with_accuracy:
        header.insert(1, "ten held-out views p90 mm")
    rows = []
    for method, row in ranked(table).iterrows():
        cells = [
            f"`{method}`",
            _rate(row, "ten"),
            "" if method == BASELINE else _gain(row, "ten"),
            _num(row.get("ycb p90", math.nan), 2),
            _rate(row, "ycb"),
            "" if method == BASELINE else _gain(row, "ycb"),
        ]
        if with_accuracy:
            cells.insert(1, _num(row.get("ten completion_p90_mm", math.nan), 2))
        rows.append(cells)
    return markdown_table(pd.DataFrame(rows, columns=header), index=False)


def _checks(table: pd.DataFrame) -> str:
    """Spearman's rho with its interval, then the 1.5x-p90 rank check, one line each."""
    learned = table[table["learned"]]
    rho, low, high, n = spearman_interval(
        learned.get("ycb p90", pd.Series(dtype=float)).tolist(),
        learned.get("ycb rate", pd.Series(dtype=float)).tolist(),
    )
    spearman = (
        f"Spearman's rho between the learned completers' p90 on the all-YCB trials and their "
        f"all-YCB success: {_num(rho, 2)} [{_num(low, 2)}, {_num(high, 2)}] over {n} completers "
        "(a negative rho: the more accurate, the more grasps succeed)."
        if np.isfinite(rho)
        else f"Spearman's rho: needs 4 or more learned completers with all-YCB runs ({n} so far)."
    )
    inversions = rank_inversions(table)
    inverted = (
        "Completers with 1.5x the p90 of another ranked above it by more than their interval: "
        + (", ".join(f"`{w}` above `{b}`" for w, b in inversions) or "none")
        + "."
    )
    return f"{spearman}\n{inverted}"


def leaderboard_tables(table: pd.DataFrame, heading: str = "##") -> str:
    """Accuracy on the held-out views, then success and gain on the same rows, best first
    (all-YCB success, then success on the ten; the plan's order where neither is measured);
    Spearman and the rank check beneath. `heading`: the markdown level of the two titles."""
    return "\n".join(
        [
            f"{heading} Accuracy on the held-out views (mean over objects of each object's mean)",
            "",
            _accuracy_table(table),
            "",
            f"{heading} Grasp success (every method on the same scenes; gain: paired, over `gpd`)",
            "",
            _success_table(table),
            "",
            _checks(table),
        ]
    )


def leaderboard_summary(table: pd.DataFrame) -> str:
    """The README's table: each method's held-out p90 on the ten beside its success and gain,
    best first, and the two checks."""
    return f"{_success_table(table, with_accuracy=True)}\n\n{_checks(table)}"


def leaderboard_markdown(table: pd.DataFrame, command: str) -> str:
    """leaderboard.md: its title and command, then leaderboard_tables."""
    return f"# Completion leaderboard\n\nCommand: `{command}`\n\n{leaderboard_tables(table)}\n"


def read_leaderboard(path: Path) -> pd.DataFrame:
    """A leaderboard.csv as `leaderboard` returned it."""
    return pd.read_csv(path, index_col="method")


def write_leaderboard(
    entries: Sequence[Entry],
    accuracy_root: Path,
    runs: Path,
    ten: set[str],
    out: Path,
    command: str,
) -> Path:
    """<out>/leaderboard.md and leaderboard.csv; returns the markdown's path."""
    table = leaderboard(entries, accuracy_root, runs, ten)
    out.mkdir(parents=True, exist_ok=True)
    table.to_csv(out / LEADERBOARD_CSV)
    path = out / LEADERBOARD_MD
    path.write_text(leaderboard_markdown(table, command))
    return path
