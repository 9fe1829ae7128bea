#!/usr/bin/env python3
"""Time per co-design search and the part of it spent in the inner spring LP.

Runs ``pyankle.codesign`` with its defaults (degree 3, 5 mixes x 4 scales, 9 x 9 grid + 4
levels, 3 drives, 1000 samples) on the shipped Moore et al. 2015 data at 0.8, 1.2 and 1.6 m/s
(default trial of each speed, scaled to 80 kg; no knee, so no ET) and prints, best of
``--repeat`` runs (wall time; the machine may be shared, so compare rows of one run, or runs
on an idle machine): the whole search, the Clarabel time summed over the spring LPs
(``springs[i]["solve_time_s"]``, one entry per (degree, mix, scale): each LP counted once), and
the rest (MACCEPA tracking, motor model, cams, Pareto).

``python benches/codesign_inner_lp.py [--repeat 3] [--speeds 0.8,1.2,1.6]`` with pyankle built
(``maturin develop --release``).
"""

from __future__ import annotations

import argparse
import time

import pyankle
from pyankle import datasets


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--speeds", default="0.8,1.2,1.6")
    ap.add_argument("--mass-kg", type=float, default=80.0)
    a = ap.parse_args()
    speeds = [float(s) for s in a.speeds.split(",")]
    gaits = [datasets.load("moore2015", speed_m_s=s, subject_id=7, mass_kg=a.mass_kg) for s in speeds]
    configs = {
        "defaults": {},
        # The LPs and little else: no MACCEPA search, one drive, each LP spring once.
        "springs only": dict(maccepa=False, drives=["ec4pole30_14"], spring_scales=[1.0]),
    }
    for name, kw in configs.items():
        best = None
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            r = pyankle.codesign(gaits, **kw)
            wall = time.perf_counter() - t0
            # One LP per (degree, mix, ET); each scale repeats the LP's time in its entry.
            lp = {}
            for s in r.springs:
                lp[(s["degree"], s["mix"], s["et"])] = s.get("solve_time_s", float("nan"))
            lp_s = sum(lp.values())
            if best is None or wall < best[0]:
                best = (wall, lp_s, len(lp), r.n_designs)
        wall, lp_s, n_lp, n_designs = best
        print(f"{name}: {len(speeds)} strides, {n_designs} designs, {n_lp} spring LPs")
        print(f"  whole search   {wall * 1e3:9.1f} ms")
        print(f"  spring LPs     {lp_s * 1e3:9.1f} ms  ({lp_s / n_lp * 1e3:.2f} ms per LP, Clarabel time)")
        print(f"  the rest       {(wall - lp_s) * 1e3:9.1f} ms")


if __name__ == "__main__":
    main()
