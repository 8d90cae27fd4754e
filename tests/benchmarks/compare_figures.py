#!/usr/bin/env python
"""Compare every figure's data (CSV) of two builds, numbers to a relative tolerance.

Usage::

    python tests/benchmarks/compare_figures.py OLD/figures NEW/figures [--rtol 1e-9] [--ignore-columns REGEX]

Each ``<label>.csv`` (or ``.csv.gz``) of OLD is read next to NEW's (either form); the provenance comment
lines (``#``) are compared separately and only reported.  Prints one line per figure (equal,
the largest relative difference, or what differs) and exits 1 when a figure's numbers differ
beyond ``rtol`` (relative to max(|old|, |new|, atol)) or a figure is missing.  Columns matching
``--ignore-columns`` (default: measured wall times, ``^wall_``) are skipped.
"""

from __future__ import annotations

import argparse
import csv
import gzip
import io
import math
import re
import sys
from pathlib import Path


def _read(path: Path):
    raw = gzip.decompress(path.read_bytes()).decode() if path.suffix == ".gz" else path.read_text()
    meta = [line for line in raw.splitlines() if line.startswith("#")]
    rows = list(csv.reader(io.StringIO("\n".join(line for line in raw.splitlines() if not line.startswith("#")))))
    return meta, rows


def _number(cell: str):
    try:
        return float(cell)
    except ValueError:
        return None


def compare(old: Path, new: Path, rtol: float, atol: float, ignore=None):
    meta_o, rows_o = _read(old)
    meta_n, rows_n = _read(new)
    if len(rows_o) != len(rows_n) or (rows_o and rows_o[0] != rows_n[0]):
        return math.inf, "columns or row count differ", meta_o != meta_n
    worst, where = 0.0, ""
    for i, (ro, rn) in enumerate(zip(rows_o, rows_n)):
        if len(ro) != len(rn):
            return math.inf, f"row {i} has {len(ro)} vs {len(rn)} cells", meta_o != meta_n
        for j, (a, b) in enumerate(zip(ro, rn)):
            if ignore is not None and ignore.search(rows_o[0][j]):
                continue
            x, y = _number(a), _number(b)
            if x is None or y is None:
                if a != b:
                    return math.inf, f"row {i}, column {rows_o[0][j]!r}: {a!r} vs {b!r}", meta_o != meta_n
                continue
            if math.isnan(x) and math.isnan(y) or x == y:
                continue
            rel = abs(x - y) / max(abs(x), abs(y), atol)
            if rel > worst:
                worst, where = rel, f"row {i}, column {rows_o[0][j]!r}: {a} vs {b}"
    return worst, where, meta_o != meta_n


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--rtol", type=float, default=1e-9)
    ap.add_argument("--atol", type=float, default=1e-300, help="floor of the relative scale")
    ap.add_argument("--ignore-columns", default=r"^wall_", help="regular expression of columns not compared")
    args = ap.parse_args(argv)
    bad = 0

    def by_label(folder):   # <label>.csv or <label>.csv.gz: a figure's data may ship compressed in one build only
        return {p.name.split(".csv")[0]: p for p in folder.glob("*.csv*")}
    olds, news = by_label(args.old), by_label(args.new)
    for label, old in sorted(olds.items()):
        new = news.get(label)
        if new is None:
            print(f"MISSING  {old.name}")
            bad += 1
            continue
        worst, where, meta = compare(old, new, args.rtol, args.atol, re.compile(args.ignore_columns) if args.ignore_columns else None)
        tag = "equal" if worst == 0 else ("within" if worst <= args.rtol else "DIFFERS")
        bad += tag == "DIFFERS"
        print(f"{tag:8} {old.name:45} max rel {worst:.3g}  {where}" + ("  (provenance differs)" if meta else ""))
    for label in sorted(set(news) - set(olds)):
        print(f"NEW      {news[label].name}")
    print(f"{bad} figure(s) differ beyond rtol {args.rtol:g}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
