"""Realmuto Eq 8 with numpy and its LP built by CVXPY + Clarabel: the reference both spring
benchmarks compare ankle-core against (`benches/spring_vs_cvxpy.py`,
`crates/pyankle/bench/bench_spring.py`). No pyankle import: the first runs in a venv without it.

Eq 8: J = w1·E⁺ + w2·P⁺ + w3·T_peak over the active torque T_a = T + Σ k_i θ^i (N·m) and power
P_a = T_a·θ̇ (W), E⁺ = Σ max(P_a, 0)·dt (J).
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np


def eq8(th, thd, tq, dt, k, w):
    ta = tq + np.polynomial.polynomial.polyval(th, k)
    pa = ta * thd
    return w[0] * np.sum(np.maximum(pa, 0)) * dt + w[1] * max(np.max(pa), 0) + w[2] * np.max(np.abs(ta))


def cvxpy_solve(th, thd, tq, dt, n, w):
    # The same scaling as ankle-core (u = θ/max|θ|), the same Eq 8; CVXPY builds the epigraphs.
    scale = float(np.max(np.abs(th)))
    k = cp.Variable(n + 1)
    ta = tq + np.vander(th / scale, n + 1, increasing=True) @ k
    pa = cp.multiply(thd, ta)
    obj = w[0] * dt * cp.sum(cp.pos(pa)) + w[1] * cp.max(cp.pos(pa)) + w[2] * cp.max(cp.abs(ta))
    cp.Problem(cp.Minimize(obj)).solve(solver="CLARABEL")
    return k.value / scale ** np.arange(n + 1)
