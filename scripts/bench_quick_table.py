#!/usr/bin/env python3
"""Markdown table of `kdray bench --quick` runs side by side.

Usage: bench_quick_table.py BEFORE_DIR[,BEFORE_DIR...] AFTER_DIR[,AFTER_DIR...]

Each DIR is one run's `--out` folder (throughput.csv, build.csv,
render.csv). A cell lists every run's figure in run order and, for more
than two runs, their median: the machine's spread between runs of one
binary is the yardstick for a regression, so no figure is shown alone.
"""
import csv
import statistics
import sys
from pathlib import Path


def figures(d: Path) -> dict:
    f = {}
    for r in csv.DictReader(open(d / "throughput.csv")):
        f[f"{r['backend'].upper()} {r['kind'].replace('_', ' ')} Mrays/s"] = float(r["mrays_per_s_median"])
    for r in csv.DictReader(open(d / "build.csv")):
        f[f"build ms, {r['scene']}"] = float(r["build_ms_median"])
    for r in csv.DictReader(open(d / "render.csv")):
        for col, name in [("gpu_ms", "GPU"), ("cpu_ms", "CPU"), ("kernel_kd_ms", "CPU ray kernel")]:
            if r[col]:
                f[f"render ms {name}, {r['scene']}"] = float(r[col])
    return f


def cell(vals: list) -> str:
    s = " / ".join(f"{v:.2f}" for v in vals)
    return f"{s} (median {statistics.median(vals):.2f})" if len(vals) > 2 else s


def main() -> None:
    before, after = ([Path(p) for p in a.split(",")] for a in sys.argv[1:3])
    fb, fa = [figures(d) for d in before], [figures(d) for d in after]
    print(f"| figure | before ({len(fb)} runs) | after ({len(fa)} runs) |")
    print("|---|---|---|")
    for k in fb[0]:
        if all(k in f for f in fb + fa):
            print(f"| {k} | {cell([f[k] for f in fb])} | {cell([f[k] for f in fa])} |")


if __name__ == "__main__":
    main()
