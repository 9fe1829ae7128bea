#!/usr/bin/env python3
"""Benchmark of `python -m pyankle.report`: builds the report N times (default 3) into temporary
directories with the installed pyankle and prints each step's and the total wall-clock time, s
(best and median of the runs), and the page's size.

    .venv/bin/python scripts/bench-report.py [--runs N]

Run it after `maturin develop --release` (a debug build is several times slower)."""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

import matplotlib

matplotlib.use("Agg")

from pyankle import report  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3, help="number of builds (default 3)")
    a = ap.parse_args()
    if a.runs < 1:
        ap.error(f"--runs = {a.runs}; must be at least 1")
    totals: list = []
    steps: dict = {}
    size = 0
    for _ in range(a.runs):
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            page, r = report.write(d)
            totals.append(time.perf_counter() - t0)
            size = os.path.getsize(page)
            for k, v in r.seconds.items():
                steps.setdefault(k, []).append(v)
    print(f"pyankle.report: {a.runs} runs, page {size / 1024:.0f} KiB")
    print(f"{'step':<22} {'best s':>8} {'median s':>9}")
    for k, v in steps.items():
        print(f"{k:<22} {min(v):8.3f} {statistics.median(v):9.3f}")
    print(f"{'total (write)':<22} {min(totals):8.3f} {statistics.median(totals):9.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
