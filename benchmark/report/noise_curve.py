"""Grasp success vs completion error: the oracle with growing noise, and where real completers sit.

From `bench run` trials of `gpd`, the visual-mesh oracle at several noise levels (`gpd+oracle`,
`gpd+oracle@Xmm`) and any other completion methods, one row per method: success with its 95%
Wilson interval, the `missed` count, the median opening of the executed hands (GPD's width: the
object's extent between the fingers), and the completion accuracy of its trials (medians of p50 /
p90 mm and coverage@5mm, completion.metrics). The figure puts every method at its measured p90:
the oracle's points trace what GPD tolerates, the other methods are operating points on that
curve, `gpd` (no completion) is the horizontal band.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from benchmark.methods.names import oracle_noise_mm
from benchmark.report.tables import BASELINE, wilson_interval
from completion.metrics import ACCURACY_FIELDS

X_MAX_MM = 12.0  # the figure's x range: the curve and any completer worth plotting on it
CURVE_COLUMNS = (
    "method",
    "oracle_sigma_mm",
    "n",
    "successes",
    "rate",
    "ci_low",
    "ci_high",
    "missed",
    "grasp_width_mm",
    *ACCURACY_FIELDS,
)


def curve_table(trials: pd.DataFrame) -> pd.DataFrame:
    """One row per method of `trials` (error trials left out): the oracle's visual-surface noise
    levels first by sigma, then `gpd`, then the other methods in their order of appearance."""
    ok = trials[trials["reason"] != "error"]
    rows = []
    for method, group in ok.groupby("method", sort=False):
        n, k = len(group), int(group["success"].astype(int).sum())
        low, high = wilson_interval(k, n)
        accuracy = group[list(ACCURACY_FIELDS)].apply(pd.to_numeric, errors="coerce").median()
        rows.append(
            {
                "method": method,
                "oracle_sigma_mm": oracle_noise_mm(str(method)),
                "n": n,
                "successes": k,
                "rate": k / n,
                "ci_low": low,
                "ci_high": high,
                "missed": int((group["reason"] == "missed").sum()),
                "grasp_width_mm": 1000.0
                * pd.to_numeric(group["grasp_width_m"], errors="coerce").median(),
                **accuracy.to_dict(),
            }
        )
    table = pd.DataFrame(rows, columns=list(CURVE_COLUMNS))
    oracle = table[table["oracle_sigma_mm"].notna()].sort_values("oracle_sigma_mm", kind="stable")
    others = table[table["oracle_sigma_mm"].isna()]
    baseline = others[others["method"] == BASELINE]
    return pd.concat([oracle, baseline, others[others["method"] != BASELINE]], ignore_index=True)


def curve_markdown(table: pd.DataFrame) -> str:
    """The curve as a markdown table."""
    lines = [
        "| method | oracle noise sigma (mm/axis) | success [95% CI] (k/n) | missed | "
        "grasp width mm | p50 mm | p90 mm | coverage@5mm |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in table.itertuples(index=False):
        sigma = "" if pd.isna(r.oracle_sigma_mm) else f"{r.oracle_sigma_mm:g}"
        success = (
            f"{100 * r.rate:.0f}% [{100 * r.ci_low:.0f}-{100 * r.ci_high:.0f}] "
            f"({r.successes}/{r.n})"
        )
        acc = [getattr(r, f) for f in ACCURACY_FIELDS]
        cells = ["" if pd.isna(v) else f"{v:.2f}" for v in acc]
        width = "" if pd.isna(r.grasp_width_mm) else f"{r.grasp_width_mm:.1f}"
        lines.append(
            f"| {r.method} | {sigma} | {success} | {r.missed} | {width} | "
            + " | ".join(cells)
            + " |"
        )
    return "\n".join(lines) + "\n"


def plot_curve(table: pd.DataFrame, path: Path, title: str = "") -> None:
    """Success (%) vs median p90 completion error (mm), with Wilson intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2), layout="constrained")
    p90 = "completion_p90_mm"
    oracle = table[table["oracle_sigma_mm"].notna() & table[p90].notna()]
    measured = table[table["oracle_sigma_mm"].isna() & table[p90].notna()]
    baseline = table[table["method"] == BASELINE]

    def errorbars(frame: pd.DataFrame) -> list:
        return [100 * (frame["rate"] - frame["ci_low"]), 100 * (frame["ci_high"] - frame["rate"])]

    if not baseline.empty:
        b = baseline.iloc[0]
        ax.axhspan(100 * b["ci_low"], 100 * b["ci_high"], color="0.85", label="_band")
        ax.axhline(
            100 * b["rate"], color="0.4", linestyle="--", label=f"{BASELINE} (no completion)"
        )
    ax.errorbar(
        oracle[p90],
        100 * oracle["rate"],
        yerr=errorbars(oracle),
        marker="o",
        capsize=3,
        color="tab:blue",
        label="oracle (visual mesh) + Gaussian noise",
    )
    for r in oracle.itertuples(index=False):
        ax.annotate(
            f"{r.oracle_sigma_mm:g} mm",
            (getattr(r, p90), 100 * r.rate),
            textcoords="offset points",
            xytext=(5, 5),
            fontsize=8,
            color="tab:blue",
        )
    markers = iter("sD^vP*Xh<>")
    colors = iter(["tab:red", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink"])
    for r in measured.itertuples(index=False):
        x, label = getattr(r, p90), r.method
        if x > X_MAX_MM:  # far off the curve: drawn at the right edge, its value in the legend
            x, label = X_MAX_MM - 0.3, f"{r.method} (p90 {x:.0f} mm, off scale)"
        ax.errorbar(
            [x],
            [100 * r.rate],
            yerr=[[100 * (r.rate - r.ci_low)], [100 * (r.ci_high - r.rate)]],
            marker=next(markers, "o"),
            color=next(colors, "black"),
            markersize=8,
            capsize=3,
            linestyle="none",
            label=label,
        )
    ax.set_xlabel(
        "completion error: median over trials of the p90 distance to the true surface (mm)"
    )
    ax.set_ylabel("grasp success (%)")
    ax.set_ylim(0, 100)
    ax.set_xlim(0, X_MAX_MM)
    ax.set_title(title or "Grasp success vs completion error", fontsize=10)
    ax.legend(fontsize=7, loc="lower left")
    fig.savefig(path, dpi=130)
    plt.close(fig)
