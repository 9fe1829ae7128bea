"""Parallel-spring metrics and the Eq 8 optimiser, checked against numpy and an independent solver.

The independent solver is CVXPY, given Eq 8 in its natural form (max, pos, abs — no hand-made
epigraph) on the raw Vandermonde matrix, and solved by HiGHS (a simplex/IPM code that shares
nothing with Clarabel) and by CVXPY's own Clarabel canonicalisation.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

import pyankle
from pyankle import GaitCycle, ParameterError

cp = pytest.importorskip("cvxpy")


def winter80() -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    g = GaitCycle.winter1991().scaled(mass_kg=80, stride_s=1.0)
    return g.ankle_angle_rad, g.ankle_velocity_rad_s, g.ankle_torque_nm, g.stride_s / len(g)


def synthetic(p: int = 240) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    t = np.arange(p) / p
    ph = 2 * np.pi * t
    th = 0.25 * np.sin(ph) + 0.05 * np.sin(2 * ph + 1.0)
    thd = 0.25 * 2 * np.pi * np.cos(ph) + 0.05 * 4 * np.pi * np.cos(2 * ph + 1.0)
    tq = -(5.0 + 90.0 * th + 250.0 * th**2 - 400.0 * th**3) + 12.0 * np.cos(ph) - 6.0 * np.sin(3 * ph)
    return th, thd, tq, 1.0 / p


def numpy_metrics(th, thd, tq, dt, k):
    ta = tq + np.polynomial.polynomial.polyval(th, k)
    pa = ta * thd
    return (
        float(np.sum(np.maximum(pa, 0)) * dt),
        float(np.sum(np.minimum(pa, 0)) * dt),
        float(max(np.max(pa), 0.0)),
        float(np.max(np.abs(ta))),
    )


def cvxpy_objective(th, thd, tq, dt, n, w, solver):
    # For HiGHS, non-binding bounds: without them CVXPY 1.9's bound propagation makes NaN bounds
    # (inf·0) and HiGHS reports this feasible LP infeasible. (Clarabel does worse with them.)
    # The monomials are taken on θ/max|θ| (a change of variables, k_i = k'_i / max|θ|^i): on the raw
    # Vandermonde matrix CVXPY+Clarabel stops at "optimal" up to 4e-4 above the optimum for n = 5
    # (HiGHS agrees with pyankle there either way).
    scale = float(np.max(np.abs(th)))
    k = cp.Variable(n + 1, bounds=[-1e7, 1e7]) if solver == "HIGHS" else cp.Variable(n + 1)
    v = np.vander(th / scale, n + 1, increasing=True)
    ta = tq + v @ k
    pa = cp.multiply(thd, ta)
    obj = w[0] * dt * cp.sum(cp.pos(pa)) + w[1] * cp.max(cp.pos(pa)) + w[2] * cp.max(cp.abs(ta))
    prob = cp.Problem(cp.Minimize(obj))
    # Tighter than Clarabel's 1e-8 defaults, so that the reference is not the looser of the two.
    opts = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10} if solver == "CLARABEL" else {}
    prob.solve(solver=solver, **opts)
    assert prob.status == "optimal", prob.status
    # Re-evaluate Eq 8 at the solver's k (not the solver's reported value).
    e, _, pp, tp = numpy_metrics(th, thd, tq, dt, k.value / scale ** np.arange(n + 1))
    return w[0] * e + w[1] * pp + w[2] * tp


@pytest.mark.parametrize("data", [winter80, synthetic], ids=["winter1991_80kg_1s", "synthetic"])
@pytest.mark.parametrize("n", [0, 1, 2, 3, 5])
@pytest.mark.parametrize("w", [(1.0, 1.0, 1.0), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.5, 2.0, 0.1)])
@pytest.mark.parametrize("solver", ["HIGHS", "CLARABEL"])
# CVXPY 1.9's bound propagation multiplies inf by 0 internally (cvxpy/utilities/bounds.py).
@pytest.mark.filterwarnings("ignore:invalid value encountered in matmul:RuntimeWarning")
def test_objective_agrees_with_cvxpy_to_1e6(data, n, w, solver) -> None:
    th, thd, tq, dt = data()
    r = pyankle.optimize_parallel_spring(th, thd, tq, dt, n, w)
    ref = cvxpy_objective(th, thd, tq, dt, n, w, solver)
    assert r.status in ("solved", "almost_solved")
    assert r.objective == pytest.approx(ref, rel=1e-6, abs=1e-6)
    # Both are optima: neither may be better than the other beyond the tolerance.
    assert r.objective <= ref * (1 + 1e-6) + 1e-6


def test_reported_metrics_match_numpy_at_the_returned_coefficients() -> None:
    th, thd, tq, dt = winter80()
    r = pyankle.optimize_parallel_spring(th, thd, tq, dt, 3, (1, 1, 1))
    e, en, pp, tp = numpy_metrics(th, thd, tq, dt, r.coefficients)
    assert r.positive_energy_j == pytest.approx(e, rel=1e-12)
    assert r.negative_energy_j == pytest.approx(en, rel=1e-12)
    assert r.peak_positive_power_w == pytest.approx(pp, rel=1e-12)
    assert r.peak_torque_nm == pytest.approx(tp, rel=1e-12)
    assert r.objective == pytest.approx(e + pp + tp, rel=1e-12)
    assert r.solver_objective == pytest.approx(r.objective, rel=1e-6)
    m = pyankle.spring_metrics(th, thd, tq, dt, r.coefficients)
    np.testing.assert_allclose(m.active_torque_nm, tq + np.polyval(r.coefficients[::-1], th), rtol=1e-12)
    assert m.objective((1, 1, 1)) == pytest.approx(r.objective, rel=1e-12)


def test_section_3_3_qualitative_results_hold_on_winter() -> None:
    th, thd, tq, dt = winter80()
    none = pyankle.spring_metrics(th, thd, tq, dt, [0.0])
    optima, norm = pyankle.degree_sweep(th, thd, tq, dt, [1, 2, 3, 4, 5, 6], (1, 1, 1))
    assert norm.shape == (6, 3) and np.all(norm <= 1 + 1e-12)
    obj = np.array([o.objective for o in optima])
    assert np.all(np.diff(obj) <= 1e-6 * obj[:-1])  # nested degrees never lose
    assert obj[5] > 0.95 * obj[2]  # plateau after n = 3
    p3 = optima[2]
    assert p3.peak_torque_nm < 0.6 * none.peak_torque_nm  # large reduction against no spring
    assert p3.peak_positive_power_w < 0.5 * none.peak_positive_power_w
    t_only = pyankle.optimize_parallel_spring(th, thd, tq, dt, 3, (0, 0, 1))
    assert t_only.peak_torque_nm < p3.peak_torque_nm and t_only.peak_positive_power_w > p3.peak_positive_power_w


def test_table2_rows_scale_with_mass_and_carry_labels() -> None:
    g = GaitCycle.winter1991()
    per_kg = pyankle.table2_rows(g.ankle_angle_rad, g.ankle_velocity_rad_s, g.ankle_torque_nm, g.stride_s / len(g))
    g80 = g.scaled(mass_kg=80)
    rows80 = pyankle.table2_rows(
        g80.ankle_angle_rad, g80.ankle_velocity_rad_s, g80.ankle_torque_nm, g80.stride_s / len(g80), 80.0
    )
    assert [r["label"] for r in per_kg] == [
        "Desired",
        "PEA1 w=[0 0 1]",
        "PEA1 w=[1 1 1]",
        "PEA3 w=[0 0 1]",
        "PEA3 w=[1 1 1]",
    ]
    for a, b in zip(per_kg, rows80):
        assert a["peak_torque_nm_per_kg"] == pytest.approx(b["peak_torque_nm_per_kg"], rel=1e-6)
    # Desired row by hand: peak |T|/M of the raw per-kg torque.
    assert per_kg[0]["peak_torque_nm_per_kg"] == pytest.approx(np.max(np.abs(g.ankle_torque_nm)))


def test_parallel_spring_torque_accepts_floats_and_arrays() -> None:
    k = [41.0, 301.0, 617.0, 439.0]
    assert pyankle.parallel_spring_torque(0.1, k) == pytest.approx(-77.709)
    th = np.linspace(-0.3, 0.3, 7)
    np.testing.assert_allclose(pyankle.parallel_spring_torque(th, k), -np.polyval(k[::-1], th), rtol=1e-14)


@pytest.mark.parametrize(
    "args, message",
    [
        (([0.0, 1.0], [0.0], [0.0, 0.0], 0.01, 1, (1, 1, 1)), "`theta_dot` has 1 samples"),
        (([0.0, np.nan], [0.0, 0.0], [0.0, 0.0], 0.01, 1, (1, 1, 1)), "`theta`[1] is NaN"),
        (([0.0, 1.0], [0.0, 0.0], [0.0, 0.0], -1.0, 1, (1, 1, 1)), "dt = -1 s"),
        (([0.0, 1.0], [0.0, 0.0], [0.0, 0.0], 0.01, 1, (0, 0, 0)), "weights are all zero"),
        (([0.0, 1.0], [0.0, 0.0], [0.0, 0.0], 0.01, 1, (1, -2, 0)), "weight w2 = -2"),
        (([0.0, 1.0], [0.0, 0.0], [0.0, 0.0], 0.01, 11, (1, 1, 1)), "degree n = 11 is above the limit 10"),
        (([0.0, 1.0], [0.0, 0.0], [0.0, 0.0], 0.01, 3, (1, 1, 1)), "degree 3 needs at least 4 samples"),
    ],
)
def test_bad_input_raises_parameter_error_with_the_rust_message(args, message) -> None:
    with pytest.raises(ParameterError, match=message.replace("[", r"\[").replace("]", r"\]")):
        pyankle.optimize_parallel_spring(*args)


def test_metrics_reject_non_finite_coefficients() -> None:
    th, thd, tq, dt = synthetic(20)
    with pytest.raises(ParameterError, match="coefficient k_1 is inf"):
        pyankle.spring_metrics(th, thd, tq, dt, [0.0, np.inf])


def test_the_gil_is_released_during_a_sweep() -> None:
    # The main thread can only count while the sweep runs in the worker if the sweep has released
    # the GIL: with the GIL held, the main thread wakes from its sleep only after the call returns.
    g = GaitCycle.winter1991().scaled(mass_kg=80, stride_s=1.0).resampled(1000)
    th, thd, tq, dt = g.ankle_angle_rad, g.ankle_velocity_rad_s, g.ankle_torque_nm, 1.0 / 1000
    started, done = threading.Event(), threading.Event()

    def work() -> None:
        started.set()
        pyankle.degree_sweep(th, thd, tq, dt, [1, 2, 3, 4, 5], (1, 1, 1))
        done.set()

    t = threading.Thread(target=work)
    t.start()
    started.wait()
    time.sleep(0.02)  # let the worker enter the Rust call
    ticks = 0
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    t.join()
    assert ticks > 10
