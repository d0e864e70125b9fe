"""The all-YCB tables by object family and by object group, with issue #26's goals checked.

The runs (every YCB object the catalogue builds, 10 poses, seeds 0 and 1; wall time in their
run.json), pooled, then this script:

    bench run --objects ycb --trials 10 --methods gpd,gpd+completion,gpd+oracle,gpd+oracle@2mm \
        --workers 2 --no-save-artifacts --out results/all_ycb
    bench run ... --seed 1 --out results/all_ycb_seed1
    bench pool --runs results/all_ycb results/all_ycb_seed1 --out results/all_ycb_pooled
    python -m scripts.experiments.all_ycb --runs results/all_ycb results/all_ycb_seed1 \
        --out results/all_ycb_pooled

writes into --out families.md / .csv (success per YCB family and method, paired against gpd:
benchmark/report/families.py), groups.md / .csv (the ten, the objects the hand search was tuned
on, the objects kept out of the tuning, the rest) and, in groups.md, the goals of issue #26 (a)-(c)
with the objects that no method grasped in any pose.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

import pandas as pd

from benchmark.report.families import family_markdown, family_table, group_table
from benchmark.report.tables import BASELINE
from benchmark.results.trials import read_trials
from benchmark.sim.objects import resolve_objects
from scripts.experiments.hand_search_variants import KEPT_OUT, OBJECTS

ORACLE, COMPLETION = "gpd+oracle", "gpd+completion"


def _groups(object_ids: set[str]) -> dict[str, set[str]]:
    ten = {s.id for s in resolve_objects("all")} & object_ids
    tuned = set(OBJECTS.split(",")) & object_ids
    kept_out = set(KEPT_OUT.split(",")) & object_ids
    return {
        "all objects": object_ids,
        "the ten (YCB ids)": ten,
        "not the ten": object_ids - ten,
        "hand search tuned on": tuned,
        "kept out of the tuning": kept_out,
        "the rest (LeNet data, other)": object_ids - ten - tuned - kept_out,
    }


def _gain(table: pd.DataFrame, group: str, method: str) -> tuple[float, float]:
    """(points above gpd, McNemar p) of `method` in `group`."""
    by = table[table["group"] == group].set_index("method")
    return 100 * (by.loc[method, "rate"] - by.loc[BASELINE, "rate"]), float(by.loc[method, "p"])


def goals(trials: pd.DataFrame, groups: pd.DataFrame, families: pd.DataFrame) -> list[str]:
    """Issue #26's goals (a)-(c) on the all-YCB trials, one line each, met or missed by how much."""
    lines = []
    for method, points in ((ORACLE, 8.0), (COMPLETION, 4.0)):
        gain, p = _gain(groups, "all objects", method)
        kept, kept_p = _gain(groups, "kept out of the tuning", method)
        met = gain >= points and p < 0.05 and kept > 0
        lines.append(
            f"- (a) `{method}` >= `gpd` + {points:g} points, p < 0.05, and ahead on the objects "
            f"kept out: {gain:+.1f} points, p = {p:.2g}; kept out {kept:+.1f} (p = {kept_p:.2g}). "
            f"**{'met' if met else 'missed'}**"
        )
    ok = trials[trials["reason"] != "error"]
    grasped = ok.groupby("object_id")["success"].apply(lambda s: s.astype(bool).any())
    never = sorted(grasped.index[~grasped])
    methods = list(groups["method"].unique())
    rest = group_table(trials, methods, {"rest": set(grasped.index[grasped])}).set_index("method")
    every = groups[groups["group"] == "all objects"].set_index("method")
    for method in methods:
        share = 100 * every.loc[method, "infeasible"] / every.loc[method, "n"]
        share_rest = 100 * rest.loc[method, "infeasible"] / rest.loc[method, "n"]
        lines.append(
            f"- (b) `{method}` infeasible <= 5%: {share:.1f}% of {every.loc[method, 'n']} trials, "
            f"{share_rest:.1f}% without the objects no method grasped. "
            f"**{'met' if share_rest <= 5.0 else 'missed'}**"
        )
    by = families.set_index(["family", "method"])["rate"]
    worst = min(
        (100 * (by[(f, ORACLE)] - by[(f, BASELINE)]), f) for f in families["family"].unique()
    )
    lines.append(
        f"- (c) no family where `{ORACLE}` is more than 3 points below `gpd`: the lowest is "
        f"{worst[1]} at {worst[0]:+.1f}. **{'met' if worst[0] >= -3.0 else 'missed'}**"
    )
    lines.append(
        "- Objects that no method grasped in any pose: "
        + (", ".join(f"`{o}`" for o in never) if never else "none")
    )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, nargs="+", required=True, help="finished run folders")
    parser.add_argument("--out", type=Path, required=True, help="folder for the tables")
    args = parser.parse_args()
    metas = [json.loads((run / "run.json").read_text()) for run in args.runs]
    methods = [m["name"] for m in metas[0]["methods"]]
    trials = pd.concat([read_trials(run / "trials.csv") for run in args.runs], ignore_index=True)
    families = family_table(trials, methods)
    groups = group_table(trials, methods, _groups(set(trials["object_id"])))
    command = shlex.join(["python", "-m", "scripts.experiments.all_ycb", *sys.argv[1:]])
    runs = "; ".join(
        f"`{shlex.join(m['command'][1:])}` (seed {m['seed']}, "
        f"{m.get('wall_s', float('nan')) / 60:.0f} min wall)"
        for m in metas
    )
    head = (
        f"Command: `{command}`; the runs: {runs}. Cells: success rate (successes/trials, error "
        "trials left out); for the other methods, trials only gpd won / only the method won and "
        "the exact McNemar p, paired by object, pose and seed.\n\n"
    )
    args.out.mkdir(parents=True, exist_ok=True)
    text = "# Success per YCB family\n\n" + head + family_markdown(families, methods)
    (args.out / "families.md").write_text(text)
    families.to_csv(args.out / "families.csv", index=False, float_format="%.6g")
    infeasible = groups.pivot(index="group", columns="method", values="infeasible")
    n = groups.pivot(index="group", columns="method", values="n")
    share = (100 * infeasible / n).loc[list(dict.fromkeys(groups["group"])), methods]
    share_lines = ["| group | " + " | ".join(methods) + " |", "|---" * (len(methods) + 1) + "|"]
    share_lines += [
        f"| {group} | " + " | ".join(f"{v:.1f}" for v in row) + " |"
        for group, row in share.iterrows()
    ]
    text_groups = (
        "# Success per group of objects, and issue #26's goals\n\n"
        + head
        + "Groups: the benchmark's ten (those with a YCB id: not the proxies); the objects the "
        "hand search was tuned on (scripts/experiments/hand_search_variants.py OBJECTS); those "
        "kept out of every tuning (KEPT_OUT there); the rest (the LeNet's training objects and "
        "any other).\n\n"
        + family_markdown(groups, methods, column="group")
        + "\n`infeasible` (no candidate passed the IK check, or none was found), % of the "
        "trials:\n\n"
        + "\n".join(share_lines)
        + "\n\n## Goals (issue #26)\n\n"
        + "\n".join(goals(trials, groups, families))
        + "\n"
    )
    (args.out / "groups.md").write_text(text_groups)
    groups.to_csv(args.out / "groups.csv", index=False, float_format="%.6g")
    print(text + "\n" + text_groups)


if __name__ == "__main__":
    main()
