"""Do two `bench run` folders hold the same trials? For refactors and for determinism checks.

    python scripts/tools/same_trials.py RUN_A RUN_B

Compares trials.csv as text (rows matched by trial key, the timing columns t_* left out),
summary.md byte for byte, and run.json's fingerprint, method file hashes, objects, methods, seed,
status and poses per object (not the command line, wall times or versions). Prints what differs;
exit 1 when anything does.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

from benchmark.results.trials import KEY_COLUMNS

RUN_JSON_KEYS = (
    "fingerprint",
    "artefacts_sha256",
    "objects",
    "methods",
    "seed",
    "status",
    "trials_per_object",
)


def _rows(path: Path) -> tuple[list[str], dict[tuple[str, ...], dict[str, str]]]:
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        rows = {
            tuple(row[k] for k in KEY_COLUMNS): {
                k: v for k, v in row.items() if not k.startswith("t_")
            }
            for row in reader
        }
        return list(reader.fieldnames or []), rows


def differences(a: Path, b: Path) -> list[str]:
    found = []
    columns_a, rows_a = _rows(a / "trials.csv")
    columns_b, rows_b = _rows(b / "trials.csv")
    if columns_a != columns_b:
        found.append("trials.csv columns differ")
    for key in sorted(rows_a.keys() | rows_b.keys()):
        ra, rb = rows_a.get(key), rows_b.get(key)
        if ra is None or rb is None:
            found.append(f"trial {key} only in {'B' if ra is None else 'A'}")
        elif ra != rb:
            cols = [c for c in ra if ra[c] != rb.get(c)]
            found.append(f"trial {key} differs in {', '.join(cols)}")
    if (a / "summary.md").read_bytes() != (b / "summary.md").read_bytes():
        found.append("summary.md differs")
    meta_a = json.loads((a / "run.json").read_text())
    meta_b = json.loads((b / "run.json").read_text())
    found += [f"run.json {k} differs" for k in RUN_JSON_KEYS if meta_a.get(k) != meta_b.get(k)]
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", type=Path)
    parser.add_argument("b", type=Path)
    args = parser.parse_args()
    found = differences(args.a, args.b)
    for line in found:
        print(line)
    if found:
        sys.exit(1)
    n = len(_rows(args.a / "trials.csv")[1])
    print(f"same {n} trials (timing aside), summary.md and run.json")


if __name__ == "__main__":
    main()
