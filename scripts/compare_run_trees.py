#!/usr/bin/env python3
"""Are two trees of run folders the same results? For refactors that must not change a number (issue 27).

Run the same commands with the same seeds from two commits (each from its own git worktree) into two folders, then

    python scripts/compare_run_trees.py OLD_TREE NEW_TREE

compares, at the same relative paths: every ``metrics.jsonl`` row (without the wall-clock keys the resume tests
drop too, ``tests/run_outputs.TIMING_KEYS``), every array of every ``.npz`` (``np.array_equal``, so bit for bit) and every
``table1.md`` without its Minutes columns. Prints what it checked and ``ALL IDENTICAL`` or each difference;
exits 1 on a difference.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

# the tests' definition of a run's wall-clock fields, so this check and theirs drop the same keys
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from run_outputs import timeless  # noqa: E402


def files_named(root: Path, keep) -> set[str]:
    return {os.path.relpath(os.path.join(d, f), root) for d, _, names in os.walk(root) for f in names if keep(f)}


def table_rows(path: Path) -> list[str]:
    """Every markdown table row of the file, each table without its Minutes column."""
    rows, drop = [], []
    for line in path.read_text().splitlines():
        if not line.startswith("|"):
            drop = []
            continue
        cells = line.split("|")
        if not drop and any("minute" in c.lower() for c in cells):
            drop = [i for i, c in enumerate(cells) if "minute" in c.lower()]
        rows.append("|".join(c for i, c in enumerate(cells) if i not in drop))
    return rows


def compare(a: Path, b: Path) -> tuple[dict, list[str]]:
    checked = {"metrics files": 0, "rows": 0, "npz files": 0, "arrays": 0, "tables": 0}
    diffs: list[str] = []

    def paired(keep, what):
        fa, fb = files_named(a, keep), files_named(b, keep)
        if fa != fb:
            diffs.append(f"{what} only on one side: {sorted(fa ^ fb)}")
        return sorted(fa & fb)

    for rel in paired(lambda f: f == "metrics.jsonl", "metrics.jsonl"):
        ra, rb = ([timeless(json.loads(line)) for line in open(root / rel) if line.strip()] for root in (a, b))
        checked["metrics files"] += 1
        checked["rows"] += len(ra)
        if len(ra) != len(rb):
            diffs.append(f"{rel}: {len(ra)} rows against {len(rb)}")
        for i, (x, y) in enumerate(zip(ra, rb)):
            if x != y:
                keys = sorted(k for k in set(x) | set(y) if x.get(k) != y.get(k))
                diffs.append(f"{rel} row {i}: " + ", ".join(f"{k}: {x.get(k)!r} -> {y.get(k)!r}" for k in keys[:5]))
    for rel in paired(lambda f: f.endswith(".npz"), ".npz"):
        za, zb = np.load(a / rel, allow_pickle=False), np.load(b / rel, allow_pickle=False)
        checked["npz files"] += 1
        if set(za.files) != set(zb.files):
            diffs.append(f"{rel}: arrays only on one side: {sorted(set(za.files) ^ set(zb.files))}")
        for k in sorted(set(za.files) & set(zb.files)):
            checked["arrays"] += 1
            if za[k].shape != zb[k].shape or not np.array_equal(za[k], zb[k]):
                diffs.append(f"{rel}: array {k} differs")
    for rel in paired(lambda f: f == "table1.md", "table1.md"):
        checked["tables"] += 1
        ta, tb = table_rows(a / rel), table_rows(b / rel)
        diffs += [f"{rel}:\n  - {x}\n  + {y}" for x, y in zip(ta, tb) if x != y]
        if len(ta) != len(tb):
            diffs.append(f"{rel}: {len(ta)} table rows against {len(tb)}")
    return checked, diffs


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("old", type=Path, help="tree of run folders from the first commit")
    p.add_argument("new", type=Path, help="the same commands' tree from the second commit")
    args = p.parse_args(argv)
    for d in (args.old, args.new):
        if not d.is_dir():
            sys.exit(f"error: {d} is not a folder; pass the two trees of run folders to compare")
    checked, diffs = compare(args.old, args.new)
    print("checked:", ", ".join(f"{v} {k}" for k, v in checked.items()))
    print("ALL IDENTICAL" if not diffs else "DIFFERENCES:\n" + "\n".join(diffs))
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
