"""Hostile input ("Safe across process boundaries", item 13, and the unit guards of "Physics an
engineer can trust", item 4): no panic reaches Python, no call blocks without bound, unit
mistakes are refused with a hint."""

from __future__ import annotations

import math
import os
import socket
import threading
import time

import numpy as np
import pytest

import pyankle
from pyankle import Client, GaitCycle, Maccepa, ParameterError, PyankleError
from pyankle.client import ControlError


def test_the_issue_maccepa_is_refused_with_an_ordinary_error_not_a_panic() -> None:
    # Was pyo3_runtime.PanicException (a BaseException) from pretension_for.
    with pytest.raises(ParameterError, match=r"lever_m = 59000000000000000 m is implausible"):
        Maccepa(5.9e16, 3.55e270, 10).pretension_for(10.0, 0.3)


def test_a_geometry_in_millimetres_says_so() -> None:
    # The issue: Maccepa(lever_m=70, linkage_m=100) gave 2.4e7 N·m.
    with pytest.raises(
        ParameterError,
        match=r"^Maccepa: MACCEPA lever_m = 70 m is implausible for a prosthesis lever \(must be in \[5e-3, 0.5\] m\): is it in mm\?$",
    ):
        Maccepa(lever_m=70, linkage_m=100)


def test_a_cam_range_in_degrees_says_so() -> None:
    # The issue: Cam.check(-22, 20) in degrees returned nonsense.
    cam = pyankle.Cam([41.0, 301.0, 617.0, 439.0], 817e3, 1.25e-5, 0.025, 0.0095, 0.00875)
    with pytest.raises(ParameterError, match=r"theta_min_rad = -22 rad .*: is it in degrees\?"):
        cam.check(-22, 20)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: Maccepa(lever_m=70.0), r"lever_m = 70 m .*is it in mm\?"),
        (lambda: Maccepa(lever_m=0.001), r"lever_m = 0.001 m is implausible"),
        (lambda: Maccepa(linkage_m=100.0), r"linkage_m = 100 m .*is it in mm\?"),
        (lambda: Maccepa(linkage_m=0.6), r"linkage_m = 0.6 m is implausible"),
        (lambda: Maccepa(spring_n_per_m=130.0), r"spring_n_per_m = 130 N/m .*is it in N/mm\?"),
        (lambda: Maccepa(spring_n_per_m=2e7), r"spring_n_per_m = 2e\+?0?7 N/m|spring_n_per_m = 20000000 N/m"),
        (lambda: Maccepa().torque(0.1, 7.0), r"pretension_m = 7 m .*is it in mm\?"),
        (lambda: Maccepa().torque(30.0, 0.007), r"alpha_rad = 30 rad .*is it in degrees\?"),
        (lambda: Maccepa().pretension_for(10.0, 30.0), r"alpha_rad = 30 rad .*is it in degrees\?"),
        (
            lambda: pyankle.Cam([1.0], 817e3, 1e-5, 25.0, 0.0095, 0.0),
            r"prime_radius_m = 25 m .*is it in mm\?",
        ),
        (
            lambda: pyankle.Cam([1.0], 817e3, 1e-5, 0.025, 9.5, 0.0),
            r"roller_radius_m = 9.5 m .*is it in mm\?",
        ),
        (
            lambda: pyankle.Cam([1.0], 817.0, 1e-5, 0.025, 0.0095, 0.0),
            r"follower_rate_n_per_m = 817 N/m .*is it in N/mm\?",
        ),
        (lambda: pyankle.KneeConfig(et_knee_lever_m=50.0), r"et.knee_lever_m = 50 m .*is it in mm\?"),
        (lambda: pyankle.KneeConfig(et_heel_lever_m=35.5), r"et.heel_lever_m = 35.5 m .*is it in mm\?"),
        (
            lambda: pyankle.KneeConfig(et_pawl_release_knee_rad=60.0),
            r"et.release_knee_rad = 60 rad .*is it in degrees\?",
        ),
        (
            lambda: pyankle.KneeConfig(et_heel_lever_angle_rad=120.0),
            r"et.heel_lever_angle_rad = 120 rad .*is it in degrees\?",
        ),
        (
            lambda: pyankle.KneeConfig(et_stiffness_n_per_m=200.0),
            r"et.stiffness_n_per_m = 200 N/m .*is it in N/mm\?",
        ),
        (lambda: pyankle.KneeConfig(wa_lever_m=63.2), r"wa.lever_m = 63.2 m .*is it in mm\?"),
    ],
)
def test_every_guarded_argument_names_itself_its_range_and_the_likely_unit(call, match) -> None:
    with pytest.raises(ParameterError, match=match):
        call()


def test_the_edges_of_the_maccepa_ranges_are_accepted() -> None:
    Maccepa(lever_m=0.005, linkage_m=0.5, spring_n_per_m=1e3)
    Maccepa(lever_m=0.07, linkage_m=0.1, spring_n_per_m=1e7)
    m = Maccepa()
    assert m.torque(math.pi, 0.040) == pytest.approx(m.torque(-math.pi, 0.040) * -1, abs=1e-6)


def test_reading_a_fifo_returns_an_error_at_once(tmp_path) -> None:
    fifo = tmp_path / "log.mcap"
    os.mkfifo(fifo)
    for call in (lambda: pyankle.read_log(fifo), lambda: GaitCycle.from_csv(fifo)):
        t0 = time.monotonic()
        with pytest.raises(PyankleError, match=r"it is a FIFO \(named pipe\), not a regular file"):
            call()
        assert time.monotonic() - t0 < 2.0
    with pytest.raises(PyankleError, match=r"it is a directory"):
        GaitCycle.from_csv(tmp_path)


def test_a_server_that_streams_without_a_newline_times_out(tmp_path) -> None:
    path = str(tmp_path / "s.sock")
    srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    srv.bind(path)
    srv.listen(1)
    stop = threading.Event()

    def serve() -> None:
        conn, _ = srv.accept()
        with conn:
            while not stop.is_set():
                try:
                    conn.sendall(b"x")  # one byte at a time: each recv returns before the timeout
                except OSError:
                    return
                time.sleep(0.01)

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    timeout = 0.5
    try:
        t0 = time.monotonic()
        with pytest.raises(ControlError, match="no complete reply .* within timeout_s = 0.5 s"):
            Client(path, timeout_s=timeout).get()
        assert time.monotonic() - t0 < timeout + 1.0
    finally:
        stop.set()
        srv.close()
        t.join(timeout=2.0)


def test_a_reply_longer_than_the_maximum_is_refused(tmp_path) -> None:
    path = str(tmp_path / "s.sock")
    srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    srv.bind(path)
    srv.listen(1)

    def serve() -> None:
        conn, _ = srv.accept()
        with conn:
            try:
                conn.sendall(b"y" * (pyankle.client.MAX_REPLY_BYTES + 70000))
            except OSError:
                pass

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    try:
        with pytest.raises(ControlError, match="MAX_REPLY_BYTES") as e:
            Client(path, timeout_s=5.0).get()
        assert e.value.kind == "reply_too_long"
    finally:
        srv.close()
        t.join(timeout=2.0)


def test_a_design_map_above_its_cell_bound_is_refused_at_once() -> None:
    cam = pyankle.Cam([41.0, 301.0, 617.0, 439.0], 817e3, 1.25e-5, 0.025, 0.0095, 0.00875)
    d = np.zeros(3000)
    t0 = time.monotonic()
    with pytest.raises(ParameterError, match="MAX_DESIGN_MAP_CELLS = 250000"):
        pyankle.cam_design_map(cam, d, np.full(3000, 817e3), -0.3, 0.3)
    assert time.monotonic() - t0 < 1.0


def test_nan_propagates_through_the_maccepa_torque() -> None:
    # Documented: NaN α gives NaN at that sample, the others unaffected.
    t = Maccepa().torque(np.array([0.1, np.nan]), 0.007)
    assert math.isnan(t[1]) and t[0] == Maccepa().torque(0.1, 0.007)


def test_a_non_finite_phase_is_refused() -> None:
    g = GaitCycle.winter1991()
    for v in (math.inf, -math.inf, math.nan):
        with pytest.raises(ParameterError, match="phase = .* must be finite"):
            g.sample(v)


def test_nan_propagates_through_the_knee_torque() -> None:
    k = pyankle.Knee()
    d = k.torque(np.array([0.2, np.nan]), np.array([0.0, 0.0]))
    assert math.isnan(d["total_nm"][1]) and math.isfinite(d["total_nm"][0])


def test_nan_propagates_through_the_drive_sample() -> None:
    drive = pyankle.Drive.re30_60w_86_and_10_to_1()
    s = drive.sample(np.array([1.0, 1.0]), np.array([10.0, np.nan]))
    assert math.isnan(s["current_a"][1]) and math.isfinite(s["current_a"][0])
