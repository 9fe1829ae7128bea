#!/usr/bin/env python3
"""The parallel-spring LP (Realmuto Eq 8): ankle-core against CVXPY + Clarabel, side by side.

    python3 benches/spring_vs_cvxpy.py [--repeats 15] [--sizes 250,1000,4000] [--degrees 2,3,5]

What it does, in one run:
1. makes a venv (``target/cvxpy-venv``) and ``pip install cvxpy numpy`` into it if missing, then
   re-runs itself there;
2. runs ``cargo run --release -p ankle-benches --bin spring_solve_times``, which writes each
   stride (Winter 1991, 80 kg, 1 stride/s, resampled to p samples) to a CSV and times ankle-core's
   solve with each LP method (the full LP with Clarabel's defaults = the solver before the
   working set; the full LP with lean settings; the working set with default settings; the
   working set with lean settings = the default) — ``repeats`` fresh solves each;
3. solves the same strides with CVXPY + Clarabel: a fresh ``cp.Problem`` each call, ``solve()``
   timed whole (canonicalisation included, no warm start), ``repeats`` calls;
4. prints, per (p, degree): best wall time and best CPU time of each, the speed-up of each method
   over CVXPY, and Eq 8 re-evaluated with numpy at each solver's coefficients (the objective the
   comparison is made on; an LP optimum need not be unique, its value is).

Best-of-N, and the CPU time beside the wall time: the machine may be shared, and the best call is
the one least disturbed by other processes. CPU time is the process's (``time.process_time``) for
CVXPY, the thread's for ankle-core; BLAS threads are pinned to 1.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VENV = os.path.join(ROOT, "target", "cvxpy-venv")
VPY = os.path.join(VENV, "bin", "python")


def ensure_venv() -> None:
    if os.path.realpath(sys.prefix) == os.path.realpath(VENV):
        return
    if not os.path.exists(VPY):
        subprocess.run([sys.executable, "-m", "venv", VENV], check=True)
    probe = subprocess.run([VPY, "-c", "import cvxpy, numpy"], capture_output=True)
    if probe.returncode != 0:
        subprocess.run([VPY, "-m", "pip", "install", "-q", "cvxpy", "numpy"], check=True)
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    os.execve(VPY, [VPY, os.path.abspath(__file__)] + sys.argv[1:], env)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--sizes", default="250,1000,4000")
    ap.add_argument("--degrees", default="2,3,5")
    args = ap.parse_args()
    ensure_venv()

    import cvxpy as cp
    import numpy as np

    from eq8_cvxpy import cvxpy_solve, eq8

    tmp = tempfile.TemporaryDirectory(prefix="spring-vs-cvxpy-")
    out = tmp.name
    cmd = [
        "cargo", "run", "--quiet", "--release", "-p", "ankle-benches", "--bin", "spring_solve_times", "--",
        "--out", out, "--repeats", str(args.repeats), "--sizes", args.sizes, "--degrees", args.degrees,
    ]
    rust = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout
    rows = {}
    for line in rust.strip().splitlines():
        f = line.split("\t")
        p, n = int(f[0]), int(f[1])
        w = (float(f[2]), float(f[3]), float(f[4]))
        rows.setdefault((p, n, w), []).append(
            dict(method=f[5], best_ms=float(f[6]), median_ms=float(f[7]), cpu_ms=float(f[8]), k=np.array([float(x) for x in f[11:]]))
        )
    print(f"CVXPY {cp.__version__}, numpy {np.__version__}; best of {args.repeats} fresh solves each.")
    print("| p | n | solver | best wall ms | best CPU ms | CVXPY best wall / this | CVXPY best CPU / this | Eq 8 objective | rel. diff to CVXPY |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (p, n, w), methods in rows.items():
        data = np.loadtxt(os.path.join(out, f"stride_p{p}.csv"), delimiter=",", skiprows=2)
        with open(os.path.join(out, f"stride_p{p}.csv")) as fh:
            dt = float(fh.readline().split("=")[1])
        th, thd, tq = data[:, 0], data[:, 1], data[:, 2]
        walls, cpus, k = [], [], None
        for _ in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            k = cvxpy_solve(th, thd, tq, dt, n, w)
            walls.append((time.perf_counter() - t0) * 1e3)
            cpus.append((time.process_time() - c0) * 1e3)
        ref = eq8(th, thd, tq, dt, k, w)
        cw, cc = min(walls), min(cpus)
        print(f"| {p} | {n} | CVXPY + Clarabel | {cw:.2f} | {cc:.2f} | 1.00 | 1.00 | {ref:.10f} | |")
        for m in methods:
            o = eq8(th, thd, tq, dt, m["k"], w)
            print(
                f"| {p} | {n} | ankle-core {m['method']} | {m['best_ms']:.2f} | {m['cpu_ms']:.2f} | "
                f"{cw / m['best_ms']:.2f} | {cc / m['cpu_ms']:.2f} | {o:.10f} | {(o - ref) / abs(ref):+.1e} |"
            )
        sys.stdout.flush()
    tmp.cleanup()


if __name__ == "__main__":
    main()
