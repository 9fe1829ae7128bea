"""pyankle.robust_parallel_spring: the robust spring over several strides, checked against the
single-stride optimiser and an independent CVXPY + Clarabel formulation of the worst case."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import pyankle
from pyankle import GaitCycle, ParameterError, datasets


def moore_subject(subject_id: int) -> list:
    return [datasets.load("moore2015", speed_m_s=v, subject_id=subject_id) for v in (0.8, 1.2, 1.6)]


def eq8(th, thd, tq, dt, k, w):
    ta = tq + np.polynomial.polynomial.polyval(th, k)
    pa = ta * thd
    return w[0] * np.sum(np.maximum(pa, 0)) * dt + w[1] * max(np.max(pa), 0) + w[2] * np.max(np.abs(ta))


def test_one_stride_gives_the_single_stride_optimum() -> None:
    g = GaitCycle.winter1991().scaled(mass_kg=80, stride_s=1.0).resampled(300)
    single = pyankle.optimize_parallel_spring(
        g.ankle_angle_rad, g.ankle_velocity_rad_s, g.ankle_torque_nm, g.stride_s / len(g), 3
    )
    for kind in ("worst_case", "weighted_sum"):
        r = pyankle.robust_parallel_spring([g], degree=3, objective=kind)
        assert r.objective == pytest.approx(single.objective, rel=1e-6)
        assert abs(r.price_of_robustness[0]) < 1e-6


def test_worst_case_agrees_with_cvxpy_and_beats_each_single_speed_design() -> None:
    cp = pytest.importorskip("cvxpy")
    strides = moore_subject(7)
    r = pyankle.robust_parallel_spring(strides, degree=3)
    assert r.objective_kind == "worst_case" and len(r.labels) == 3
    data = [
        (g.ankle_angle_rad - g.ankle_angle_rad[0], g.ankle_velocity_rad_s, g.ankle_torque_nm, g.stride_s / len(g))
        for g in strides
    ]
    np.testing.assert_allclose(r.angle_offset_rad, [g.ankle_angle_rad[0] for g in strides])
    # Independent: CVXPY's own canonicalisation of max_s J_s.
    scale = max(float(np.max(np.abs(d[0]))) for d in data)
    k = cp.Variable(4)
    js = []
    for th, thd, tq, dt in data:
        ta = tq + np.vander(th / scale, 4, increasing=True) @ k
        pa = cp.multiply(thd, ta)
        js.append(dt * cp.sum(cp.pos(pa)) + cp.max(cp.pos(pa)) + cp.max(cp.abs(ta)))
    cp.Problem(cp.Minimize(cp.maximum(*js))).solve(solver="CLARABEL")
    kk = k.value / scale ** np.arange(4)
    ref = max(eq8(*d, kk, (1, 1, 1)) for d in data)
    assert r.objective == pytest.approx(ref, rel=1e-6)
    for i in range(3):
        own_worst = max(eq8(*d, r.own_coefficients(i), (1, 1, 1)) for d in data)
        assert r.objective <= own_worst * (1 + 1e-6)
    assert np.all(r.price_of_robustness >= -1e-6)
    np.testing.assert_allclose(r.stride_objective / r.own_optimum - 1, r.price_of_robustness, rtol=1e-12)


def test_results_export_and_pickle() -> None:
    pd = pytest.importorskip("pandas")
    r = pyankle.robust_parallel_spring(
        [(g.ankle_angle_rad, g.ankle_velocity_rad_s, g.ankle_torque_nm, g.stride_s / len(g)) for g in moore_subject(8)],
        degree=2,
        objective="weighted_sum",
        stride_weights=[1.0, 2.0, 1.0],
        angle_zero="as_given",
    )
    d = r.to_dict()
    assert d["objective"] == pytest.approx(float(np.sum(d["stride_weight"] * d["stride_objective"])), rel=1e-12)
    df = r.to_pandas()
    assert isinstance(df, pd.DataFrame) and list(df.index) == ["stride 0", "stride 1", "stride 2"]
    assert "price_of_robustness" in df.columns and df.attrs["degree"] == 2
    back = pickle.loads(pickle.dumps(r))
    np.testing.assert_array_equal(back.coefficients, r.coefficients)
    # Pickles as itself: the same class with the same per-stride report.
    assert type(back) is pyankle.RobustSpring
    np.testing.assert_array_equal(back.price_of_robustness, r.price_of_robustness)
    assert back.labels == r.labels and back.objective == r.objective


def test_bad_inputs_name_the_field() -> None:
    g = GaitCycle.winter1991()
    with pytest.raises(ParameterError, match="objective"):
        pyankle.robust_parallel_spring([g], objective="median")
    with pytest.raises(ParameterError, match=r"stride_weights\[0\] = -1"):
        pyankle.robust_parallel_spring([g], stride_weights=[-1.0])
    with pytest.raises(ParameterError, match="at least one stride"):
        pyankle.robust_parallel_spring([])
    with pytest.raises(ParameterError, match=r"strides\[1\]"):
        pyankle.robust_parallel_spring([g, 3.0])
    with pytest.raises(ParameterError, match="angle_zero"):
        pyankle.robust_parallel_spring([g], angle_zero="mean")
