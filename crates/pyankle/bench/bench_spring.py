"""pyankle's Eq 8 optimiser against CVXPY + Clarabel on the same data; prints a table.

Data: Winter 1991 at 80 kg and 1 stride/s, resampled to p samples; n = 3, w = [1 1 1].
Timing: `repeats` fresh solves each (a new cp.Problem each time, canonicalisation included, no warm
start), median and 10th/90th percentiles of wall time. The objective column is Eq 8 re-evaluated
at each solver's k with numpy, so the two are compared on the same footing.

    python crates/pyankle/bench/bench_spring.py [--repeats 15]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import pyankle

# Eq 8 and its CVXPY LP, shared with benches/spring_vs_cvxpy.py.
sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "benches"))
from eq8_cvxpy import cvxpy_solve, eq8  # noqa: E402


def data(p: int):
    g = pyankle.GaitCycle.winter1991().scaled(mass_kg=80, stride_s=1.0).resampled(p)
    return g.ankle_angle_rad, g.ankle_velocity_rad_s, g.ankle_torque_nm, 1.0 / p


def timed(f, repeats):
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t0)
    return np.array(ts), out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()
    n, w = 3, (1.0, 1.0, 1.0)
    print("| p | solver | median ms | p10 ms | p90 ms | Eq 8 objective |")
    print("|---|---|---|---|---|---|")
    for p in (50, 1000):
        th, thd, tq, dt = data(p)
        ts, r = timed(lambda: pyankle.optimize_parallel_spring(th, thd, tq, dt, n, w), args.repeats)
        ours = eq8(th, thd, tq, dt, r.coefficients, w)
        ts2, k = timed(lambda: cvxpy_solve(th, thd, tq, dt, n, w), args.repeats)
        ref = eq8(th, thd, tq, dt, k, w)
        for name, t, o in (("pyankle (Rust Clarabel)", ts, ours), ("CVXPY + Clarabel", ts2, ref)):
            q = np.percentile(t * 1e3, [50, 10, 90])
            print(f"| {p} | {name} | {q[0]:.2f} | {q[1]:.2f} | {q[2]:.2f} | {o:.9f} |")
        print(f"| {p} | relative objective difference | | | | {abs(ours - ref) / ref:.1e} |")


if __name__ == "__main__":
    main()
