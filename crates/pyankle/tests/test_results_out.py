"""Results out: to_dict/to_pandas, pickling (multiprocessing sweeps), logs to pandas/Arrow/Parquet."""

from __future__ import annotations

import multiprocessing
import pathlib
import pickle

import numpy as np
import pytest
from mcap.reader import make_reader

import pyankle
from pyankle import GaitCycle

FIXTURES = pathlib.Path(__file__).resolve().parents[2] / "daemon" / "tests" / "fixtures"
LOGS = sorted(FIXTURES.glob("walk-*.mcap"))


def test_gait_cycle_pickles_bit_for_bit_and_to_pandas_has_its_samples() -> None:
    g = GaitCycle.winter2009().scaled(mass_kg=72.0, stride_s=1.05).resampled(333)
    r = pickle.loads(pickle.dumps(g))
    assert isinstance(r, GaitCycle) and len(r) == 333 and r.mass_kg == 72.0
    for k, v in g.to_dict().items():
        if isinstance(v, np.ndarray):
            np.testing.assert_array_equal(getattr(r, k), v, err_msg=k)
    df = g.to_pandas()
    assert len(df) == 333 and df.attrs["mass_kg"] == 72.0
    np.testing.assert_array_equal(df["ankle_torque_nm"].to_numpy(), g.ankle_torque_nm)


def _stride_peak_power(mass_kg: float) -> float:
    g = GaitCycle.winter1991().scaled(mass_kg=mass_kg, stride_s=1.0)
    return float(pyankle.maccepa_stride(pyankle.Maccepa(), g, 0.007).peak_power_w)


def test_a_multiprocessing_sweep_matches_the_serial_one() -> None:
    masses = [60.0, 80.0, 100.0]
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        par = pool.map(_stride_peak_power, masses)
    assert par == [_stride_peak_power(m) for m in masses]


def test_result_classes_pickle_as_themselves_with_their_fields() -> None:
    g = GaitCycle.winter1991().scaled(mass_kg=80.0, stride_s=1.0)
    s = pyankle.maccepa_stride(pyankle.Maccepa(), g, 0.007)
    r = pickle.loads(pickle.dumps(s))
    assert type(r) is pyankle.MaccepaStride
    np.testing.assert_array_equal(r.torque_nm, s.torque_nm)
    assert r.peak_power_w == s.peak_power_w
    df = s.to_pandas()
    assert len(df) == len(s.time_s) and df.attrs["pretension_m"] == 0.007
    d = pyankle.maccepa_design_search(g, 0.07, 0.1)
    dd = d.to_pandas()
    assert len(dd) == d.peak_power_w.size  # long table over (spring, pretension)
    rd = pickle.loads(pickle.dumps(d))
    np.testing.assert_array_equal(rd.peak_power_w, d.peak_power_w)
    w = GaitCycle.winter2009().scaled(mass_kg=80.0)
    et = pyankle.energy_transfer(w)
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(et)).to_dict()["gait_pct"], et.gait_pct)
    assert len(et.to_pandas()) == len(et.gait_pct)
    for cls in (pyankle.SpringOptimum, pyankle.MotorTrajectory, pyankle.BenchAnalysis):
        assert callable(cls.to_dict) and callable(cls.to_pandas) and "__reduce__" in vars(cls)


def _messages(path: pathlib.Path) -> int:
    with open(path, "rb") as f:
        return sum(1 for _ in make_reader(f).iter_messages())


@pytest.mark.skipif(len(LOGS) < 2, reason="the replay fixtures are not in this checkout")
def test_duckdb_counts_every_message_of_two_exported_logs(tmp_path: pathlib.Path) -> None:
    duckdb = pytest.importorskip("duckdb")
    files = pyankle.export_parquet(LOGS[:2], tmp_path)
    assert files
    total = duckdb.sql(f"SELECT count(*) FROM read_parquet('{tmp_path}/**/*.parquet', union_by_name=true)").fetchall()[0][0]
    assert total == sum(_messages(p) for p in LOGS[:2])  # counted by the official mcap reader
    per = duckdb.sql(
        f"SELECT log, count(*) FROM read_parquet('{tmp_path}/**/*.parquet', union_by_name=true) GROUP BY log ORDER BY log"
    ).fetchall()
    assert [n for _, n in per] == [_messages(p) for p in LOGS[:2]]


@pytest.mark.skipif(not LOGS, reason="the replay fixtures are not in this checkout")
def test_log_to_pandas_decodes_names_and_keeps_arrays_apart() -> None:
    log = pyankle.read_log(LOGS[0])
    topic = next(t for t, c in log.channels.items() if any(v.ndim == 2 for v in c.values()))
    wide = {k: v for k, v in log[topic].items() if v.ndim == 2}
    df = log.to_pandas(topic)
    assert set(wide) == set(df.attrs["arrays"]) and not set(wide) & set(df.columns)
    k, v = next(iter(wide.items()))
    mi = log.to_pandas(topic, arrays="columns")
    np.testing.assert_array_equal(mi[(k, 3)].to_numpy(), v[:, 3])
    named = [c for t in log.channels for c in log.to_pandas(t).columns if c.endswith("_name")]
    assert named  # mode_name / gait_state_name / kind_name columns come through
    t = log.to_arrow(topic)
    assert t.num_rows == len(df) and t.schema.field(k).type.list_size == v.shape[1]
