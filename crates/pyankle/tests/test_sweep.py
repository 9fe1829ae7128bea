"""pyankle.sweep: the grid product in order, rows out, the thread and process pools agreeing with
the serial run, failures raised with their point or recorded, and the Moore sweep of the docs."""

from __future__ import annotations

import pickle
import threading
import time

import numpy as np
import pytest

import pyankle
from pyankle import GaitCycle


def _peak_power(mass_kg: float, stride_s: float) -> dict:
    g = GaitCycle.winter1991().scaled(mass_kg=mass_kg, stride_s=stride_s)
    s = pyankle.maccepa_stride(pyankle.Maccepa(), g, 0.007)
    return {"peak_power_w": s.peak_power_w, "direct_peak_power_w": s.direct_peak_power_w, "stride": s}


def test_the_grid_is_the_product_in_keyword_order_last_fastest() -> None:
    rows = pyankle.sweep(lambda a, b, c: a * 100 + b * 10 + c, a=[1, 2], b=np.array([3, 4]), c=5, executor="serial")
    assert [(r["a"], r["b"], r["c"]) for r in rows] == [(1, 3, 5), (1, 4, 5), (2, 3, 5), (2, 4, 5)]
    assert [r["result"] for r in rows] == [135, 145, 235, 245]
    assert all(type(r["b"]) is int for r in rows)  # numpy scalars come as Python numbers
    assert pyankle.sweep(lambda name: len(name), name="abc")[0]["result"] == 3  # a str is one value


def test_thread_and_process_pools_match_the_serial_sweep() -> None:
    grid = dict(mass_kg=[60.0, 80.0, 100.0], stride_s=[0.9, 1.2])
    serial = pyankle.sweep(_peak_power, executor="serial", **grid)
    threads = pyankle.sweep(_peak_power, executor="thread", max_workers=2, **grid)
    procs = pyankle.sweep(_peak_power, executor="process", max_workers=2, **grid)
    for rows in (threads, procs):
        assert [(r["mass_kg"], r["stride_s"], r["peak_power_w"]) for r in rows] == [
            (r["mass_kg"], r["stride_s"], r["peak_power_w"]) for r in serial
        ]
    # The results come back as their own class from the worker processes.
    assert all(type(r["stride"]) is pyankle.MaccepaStride for r in procs)
    np.testing.assert_array_equal(procs[3]["stride"].torque_nm, serial[3]["stride"].torque_nm)
    # The direct drive's peak power max|τ θ̇| scales with mass at a fixed stride time (τ ∝ mass,
    # the kinematics fixed) and with 1/stride_s at a fixed mass (θ̇ ∝ 1/stride_s, τ unchanged).
    by = {(r["mass_kg"], r["stride_s"]): r["direct_peak_power_w"] for r in serial}
    assert by[(100.0, 0.9)] / by[(60.0, 0.9)] == pytest.approx(100.0 / 60.0, rel=1e-9)
    assert by[(60.0, 1.2)] / by[(60.0, 0.9)] == pytest.approx(0.9 / 1.2, rel=1e-9)


def test_the_thread_pool_overlaps_rust_calls_that_release_the_gil() -> None:
    # Two threads in one Rust call at the same time prove the GIL is released there: each call
    # records when it starts and ends; some pair must overlap.
    spans: list = []
    lock = threading.Lock()

    def work(i: int) -> float:
        g = GaitCycle.winter1991().scaled(mass_kg=80.0, stride_s=1.0)
        t0 = time.perf_counter()
        d = pyankle.maccepa_design_search(g, 0.07, 0.1)
        t1 = time.perf_counter()
        with lock:
            spans.append((t0, t1))
        return float(d.direct_peak_power_w)

    rows = pyankle.sweep(work, i=range(4), executor="thread", max_workers=2)
    assert len({r["result"] for r in rows}) == 1
    spans.sort()
    assert any(b0 < a1 for (a0, a1), (b0, b1) in zip(spans, spans[1:])), spans


def _fails_on_two(x: int) -> int:
    if x == 2:
        raise pyankle.ParameterError("x = 2 is not allowed")
    return x


@pytest.mark.parametrize("executor", ["serial", "thread", "process"])
def test_a_failure_names_its_point_or_is_recorded(executor: str) -> None:
    with pytest.raises(pyankle.ParameterError, match=r"sweep: _fails_on_two\(x=2\) failed: x = 2"):
        pyankle.sweep(_fails_on_two, x=[1, 2, 3], executor=executor)
    rows = pyankle.sweep(_fails_on_two, x=[1, 2, 3], executor=executor, errors="record")
    assert [r.get("result") for r in rows] == [1, None, 3]
    assert rows[1]["error"] == "ParameterError: x = 2 is not allowed"


def test_bad_options_are_refused() -> None:
    with pytest.raises(ValueError, match="executor='gpu'"):
        pyankle.sweep(_fails_on_two, x=[1], executor="gpu")
    with pytest.raises(ValueError, match="axis 'x' is empty"):
        pyankle.sweep(_fails_on_two, x=[])
    with pytest.raises(ValueError, match="max_workers=0"):
        pyankle.sweep(_fails_on_two, x=[1], max_workers=0)


def test_rows_to_pandas_and_pickle() -> None:
    pd = pytest.importorskip("pandas")
    rows = pyankle.sweep(lambda a: {"sq": a * a}, a=[1, 2, 3])
    df = rows.to_pandas()
    assert isinstance(df, pd.DataFrame) and list(df.columns) == ["a", "sq"] and list(df["sq"]) == [1, 4, 9]
    back = pickle.loads(pickle.dumps(rows))
    assert type(back) is pyankle.SweepResult and back == rows


def _pea(subject_id: int, speed_m_s: float) -> dict:
    g = pyankle.datasets.load("moore2015", subject_id=subject_id, speed_m_s=speed_m_s)
    th, thd, tq, dt = g.ankle_angle_rad, g.ankle_velocity_rad_s, g.ankle_torque_nm, g.stride_s / len(g)
    best = pyankle.optimize_parallel_spring(th, thd, tq, dt, 1, [1, 0, 0])
    none = pyankle.spring_metrics(th, thd, tq, dt, [0.0])
    return {
        "k1_nm_per_rad_per_kg": float(best.coefficients[1]),
        "positive_energy_j_per_kg": best.positive_energy_j,
        "no_spring_positive_energy_j_per_kg": none.positive_energy_j,
    }


def test_the_moore_sweep_of_the_docs_covers_every_trial_and_never_adds_energy() -> None:
    trials = pyankle.datasets.moore2015_trials()
    subjects = sorted({t["subject_id"] for t in trials})
    rows = pyankle.sweep(_pea, subject_id=subjects, speed_m_s=[0.8, 1.2, 1.6], errors="record")
    ok = [r for r in rows if "error" not in r]
    assert len(rows) == 3 * len(subjects) and len(ok) == len(trials)  # the missing trials are recorded
    for r in ok:
        # The optimum of E⁺ over all linear springs can do no worse than the spring k = 0.
        assert r["positive_energy_j_per_kg"] <= r["no_spring_positive_energy_j_per_kg"] + 1e-12
