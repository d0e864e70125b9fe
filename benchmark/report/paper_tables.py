"""The paper's Tables I-III on this project's data: the leaderboard networks' L2 Chamfer x 1000
(in the partial's normalised frame, as the paper reports it) on the held-out views of the
training objects ("seen") and on the held-out objects ("unseen"), per training seed, and whether
the paper's order holds.

Input: <accuracy>/<export folder>/rows/<split>__network.csv of every network and seed
(`bench completion eval rows`, the folders `bench leaderboard commands` names).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from benchmark.results.files import markdown_table
from completion.eval_columns import TRAINED_FRAME_CD

PAPER_TABLES_MD = "paper_tables.md"
LOSS_CURVES_PNG = "loss_curves.png"
SPLITS = {"holdout_views": "seen", "holdout_models": "unseen"}
# The two Chamfer columns of the rows files: placed in the partial's frame (what a grasp gets),
# and in the frame the network was trained to predict in (the GT's own for the baseline
# normalisation: the paper's Table III).
FRAMES = {"cd_l2_x1000": "", TRAINED_FRAME_CD: " trained frame"}
# The paper's numbers (L2 CD x 1000, its data): Table I, II, III.
PAPER = {
    "foldingnet": 2.28,
    "pcn": 2.07,
    "pointr": 1.15,
    "3dsgrasp-d": 0.92,
    "3dsgrasp-b": 1.02,
    "3dsgrasp-c": 0.98,
    "3dsgrasp-d-basenorm": 1.44,
    "pcn-basenorm": 2.59,
}
# Orders the paper reports, worst first (higher CD first).
ORDERS = {
    "Table I (rivals)": ("foldingnet", "pcn", "pointr", "3dsgrasp-d"),
    "Table II (A > B > C > D)": ("pointr", "3dsgrasp-b", "3dsgrasp-c", "3dsgrasp-d"),
    "Table III, 3DSGrasp (baseline > ours)": ("3dsgrasp-d-basenorm", "3dsgrasp-d"),
    "Table III, PCN (baseline > ours)": ("pcn-basenorm", "pcn"),
}


@dataclass(frozen=True)
class Trained:
    """A leaderboard network: its name and the export folder name of each training seed."""

    name: str
    folders: tuple[str, ...]


def mean_cd(path: Path) -> dict[str, float]:
    """Per column of FRAMES, the mean over objects of each object's mean in one rows file (NaN
    where the file or the column is missing)."""
    rows = pd.read_csv(path, comment="#") if path.is_file() else pd.DataFrame()
    return {
        column: float(rows.groupby("object_id")[column].mean().mean())
        if column in rows
        else float("nan")
        for column in FRAMES
    }


def cd_table(networks: Sequence[Trained], root: Path) -> pd.DataFrame:
    """One row per network: per split and frame (`<split><frame>`, FRAMES) the number of seeds
    measured, their mean and half range."""
    out = {}
    for net in networks:
        row: dict[str, object] = {"paper": PAPER.get(net.name, float("nan"))}
        for split, label in SPLITS.items():
            means = [mean_cd(root / f / "rows" / f"{split}__network.csv") for f in net.folders]
            for column, frame in FRAMES.items():
                done = [m[column] for m in means if np.isfinite(m[column])]
                key = label + frame
                row[f"{key} seeds"] = len(done)
                row[f"{key} mean"] = float(np.mean(done)) if done else float("nan")
                row[f"{key} half range"] = (max(done) - min(done)) / 2 if len(done) > 1 else 0.0
        out[net.name] = row
    return pd.DataFrame.from_dict(out, orient="index")


def order_holds(table: pd.DataFrame, order: Sequence[str], key: str) -> str:
    """Whether an order (worst first) holds in the means of `<key> mean`: 'holds', 'holds in
    the means; ... within the seeds' spread' (two neighbours closer than the sum of their half
    ranges over training seeds), 'does not hold (...)' or 'not measured'."""
    column = f"{key} mean"
    if any(name not in table.index or not np.isfinite(table.loc[name, column]) for name in order):
        return "not measured"
    values = [float(table.loc[name, column]) for name in order]
    if not all(a > b for a, b in zip(values, values[1:], strict=False)):
        ranked = sorted(zip(values, order, strict=True), reverse=True)
        return f"does not hold (here: {' > '.join(name for _, name in ranked)})"
    spread = [float(table.loc[name, f"{key} half range"]) for name in order]
    close = [
        f"{order[k]} vs {order[k + 1]}"
        for k in range(len(order) - 1)
        if values[k] - values[k + 1] <= spread[k] + spread[k + 1]
    ]
    if close:
        return f"holds in the means; {', '.join(close)} within the seeds' spread"
    return "holds"


def paper_tables_markdown(table: pd.DataFrame, command: str) -> str:
    rows = [
        [
            f"`{name}`",
            f"{row['paper']:.2f}",
            *(_mean(row, label + frame) for frame in FRAMES.values() for label in SPLITS.values()),
            str(int(row["seen seeds"])),
        ]
        for name, row in table.iterrows()
    ]
    header = [
        "network", "paper (its data)", "seen views", "unseen objects",
        "seen views, trained frame", "unseen objects, trained frame", "seeds",
    ]  # fmt: skip
    orders = []
    for title, order in ORDERS.items():
        # Table III compares normalisations: in the partial's frame too (where a grasp needs
        # the shape); the others train in that frame alone.
        frames = FRAMES.values() if title.startswith("Table III") else [" trained frame"]
        for frame in frames:
            where = {"": ", placed by the partial's frame", " trained frame": ""}[frame]
            orders.append(
                f"- {title}{where}: seen {order_holds(table, order, 'seen' + frame)}; "
                f"unseen {order_holds(table, order, 'unseen' + frame)}"
            )
    return "\n".join(
        [
            "# The paper's Tables I-III on this project's data (L2 CD x 1000)",
            "",
            f"Command: `{command}`",
            "",
            "Mean over objects of the per-object mean; ± half the range over training seeds. "
            "Seen: held-out views of the training objects; unseen: the objects no network "
            "trained on. In the partial's normalised frame (as the paper reports CD), the "
            "prediction placed as at inference; trained frame: in the frame the network learnt "
            "to predict in (the GT's own for the baseline normalisation, which the paper's "
            "Table III reports; the same as the first for the others).",
            "",
            markdown_table(pd.DataFrame(rows, columns=header), index=False),
            "",
            *orders,
            "",
        ]
    )


def _mean(row: pd.Series, label: str) -> str:
    mean = row[f"{label} mean"]
    if not np.isfinite(mean):
        return ""
    spread = row[f"{label} half range"]
    return f"{mean:.2f}" + (f" ± {spread:.2f}" if row[f"{label} seeds"] > 1 else "")


def curve_table(logs: dict[str, Path]) -> pd.DataFrame:
    """Per exported network (label -> log.csv; missing skipped): epochs, the last held-out dense
    loss and its relative change over the last epoch and the last two (flat: near 0)."""
    out = {}
    for label, log in logs.items():
        if not log.is_file():
            continue
        rows = pd.read_csv(log)
        val = rows.get("val_loss_dense", pd.Series(dtype=float)).dropna().tolist()
        last = val[-1] if val else float("nan")
        out[label] = {
            "epochs": len(rows),
            "held-out dense loss": last,
            "last epoch %": 100 * (last / val[-2] - 1) if len(val) > 1 else float("nan"),
            "last two epochs %": 100 * (last / val[-3] - 1) if len(val) > 2 else float("nan"),
        }
    return pd.DataFrame.from_dict(out, orient="index")


def curve_markdown(curves: pd.DataFrame) -> list[str]:
    """The curves' table as markdown lines (nothing when no network is exported)."""
    if curves.empty:
        return []
    rows = [
        [f"`{label}`", str(int(r["epochs"])), f"{r['held-out dense loss']:.4f}",
         f"{r['last epoch %']:+.1f}", f"{r['last two epochs %']:+.1f}"]
        for label, r in curves.iterrows()
    ]  # fmt: skip
    header = ["export", "epochs", "held-out dense L1", "change, last epoch %", "last two %"]
    return [
        f"## Where training flattens ([{LOSS_CURVES_PNG}]({LOSS_CURVES_PNG}))",
        "",
        markdown_table(pd.DataFrame(rows, columns=header), index=False),
        "",
    ]


def save_loss_curves(logs: dict[str, Path], path: Path) -> int:
    """Training (solid) and held-out (dashed) dense Chamfer loss per epoch of every exported
    network's log.csv in `logs` (label -> file; missing files skipped); returns how many."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 5))
    ax = fig.subplots()
    drawn = 0
    for i, (label, log) in enumerate(logs.items()):
        if not log.is_file():
            continue
        rows = pd.read_csv(log)
        colour = f"C{i % 10}"
        ax.plot(rows["epoch"] + 1, rows["loss_dense"], color=colour, label=label)
        if "val_loss_dense" in rows:
            ax.plot(rows["epoch"] + 1, rows["val_loss_dense"], color=colour, linestyle="--")
        drawn += 1
    ax.set_xlabel("epoch")
    ax.set_ylabel("dense L1 Chamfer (normalised units); dashed: held-out views")
    ax.set_yscale("log")
    if drawn:
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return drawn


def write_paper_tables(
    networks: Sequence[Trained], root: Path, out: Path, command: str, logs: dict[str, Path]
) -> Path:
    """<out>/paper_tables.md and <out>/loss_curves.png (from `logs`); returns the markdown."""
    table = cd_table(networks, root)
    out.mkdir(parents=True, exist_ok=True)
    save_loss_curves(logs, out / LOSS_CURVES_PNG)
    path = out / PAPER_TABLES_MD
    text = paper_tables_markdown(table, command)
    path.write_text("\n".join([text, *curve_markdown(curve_table(logs))]))
    return path
