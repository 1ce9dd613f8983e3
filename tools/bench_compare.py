"""Old against new: the GPU ms of every case in `mspp bench` CSVs of two code versions.

    .venv/bin/python tools/bench_compare.py --old old-1.csv old-2.csv --new new-1.csv new-2.csv

Each version's runs are averaged per (table, case, slice count) (run the versions alternately
on the same machine, e.g. the old one from a ``git worktree`` with ``PYTHONPATH=OLD/src``);
prints a Markdown table of old ms, new ms and new / old, and the geometric mean of the ratios
per table. A benchmark, not a test: nothing is asserted.
"""

from __future__ import annotations

import argparse
import csv
import math
from collections import defaultdict
from pathlib import Path


def load(paths: list[Path], column: str) -> dict[tuple, float]:
    runs: dict[tuple, list[float]] = defaultdict(list)
    meta: dict[tuple, str] = {}
    for path in paths:
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                if row.get("renderer", "mspp") != "mspp" or row.get(column, "") == "":
                    continue
                key = (row["table"], row["label"], int(row["slices"]))
                runs[key].append(float(row[column]))
                meta[key] = row["description"]
    return {k: (sum(v) / len(v), meta[k]) for k, v in runs.items()}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--old", nargs="+", type=Path, required=True)
    p.add_argument("--new", nargs="+", type=Path, required=True)
    p.add_argument("--column", default="gpu_ms_median", help="CSV column (default gpu_ms_median)")
    a = p.parse_args()
    old, new = load(a.old, a.column), load(a.new, a.column)
    keys = sorted(set(old) & set(new), key=lambda k: (k[0], k[1], k[2]))
    print("| table | case | slices | old ms | new ms | new / old |")
    print("|---|---|---:|---:|---:|---:|")
    logs: dict[str, list[float]] = defaultdict(list)
    for k in keys:
        (o, desc), (n, _) = old[k], new[k]
        ratio = n / o
        logs[k[0]].append(math.log(ratio))
        print(f"| {k[0]} | {k[1]} {desc} | {k[2]} | {o:.1f} | {n:.1f} | {ratio:.3f} |")
    print()
    for table, values in logs.items():
        gm = math.exp(sum(values) / len(values))
        print(f"table {table}: geometric mean new / old {gm:.3f} over {len(values)} cells")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
