"""Issue 26, the view in the first hour: the address printed for a lab network, and the layout and
charts that a newcomer sees (the browser-free parts; tests/test_view_browser.py renders the page)."""

from __future__ import annotations

import math
import socket
from urllib.parse import urlsplit

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st


@pytest.mark.parametrize("host", ["0.0.0.0"])
def test_a_wildcard_bind_prints_an_address_another_machine_can_open(host):
    from origami_haptics.view.proxy import AuthProxy, new_token

    proxy = AuthProxy(9, new_token(), host=host, port=0)
    try:
        u = urlsplit(proxy.url)
        assert u.hostname not in ("0.0.0.0", "::", "") and u.port == proxy.port
        # the printed address is this machine's: the proxy, listening on every interface, answers there
        with socket.create_connection((u.hostname, u.port), timeout=5):
            pass
    finally:
        proxy.close()


def test_a_named_bind_is_printed_as_given():
    from origami_haptics.view.proxy import reachable_host

    assert reachable_host("127.0.0.1") == "127.0.0.1" and reachable_host("10.1.2.3") == "10.1.2.3"


def test_the_sim_pacer_never_lets_simulated_time_run_ahead_of_the_wall_clock():
    from origami_haptics.cli.view import SimPacer

    wall = {"t": 100.0}
    slept = []

    def sleep(d):
        slept.append(d)
        wall["t"] += d

    pace = SimPacer(clock=lambda: wall["t"], sleep=sleep, slack=2e-3)
    T = 1 / 1900
    for k in range(1900 * 3):  # 3 s of ticks that compute in no time: the pacer must supply the 3 s
        pace(k * T)
        assert k * T - (wall["t"] - 100.0) <= 2e-3 + 1e-12
    assert wall["t"] - 100.0 == pytest.approx(3.0 - T, abs=3e-3) and len(slept) < 1900 * 3 / 2
    # behind the wall clock (a slow tick) it does not sleep at all
    n = len(slept)
    wall["t"] += 1.0
    pace(3.0)
    assert len(slept) == n


def test_ohd_run_clock_sim_view_holds_simulated_time_to_the_wall_clock(capsys, tmp_path, monkeypatch):
    from origami_haptics.cli import view as cli_view
    from origami_haptics.cli.main import main

    seen = []

    class Recording(cli_view.SimPacer):
        def __call__(self, t):
            seen.append(t)
            super().__call__(t)

    monkeypatch.setattr(cli_view, "SimPacer", Recording)
    assert main(["run", "--backend", "sim", "--clock", "sim", "--duration", "0.3", "--view", "--port", "0", "--yes",
                 "--out", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    assert "simulated time is held to the wall clock" in out
    assert len(seen) >= 0.29 * 1900 and seen == sorted(seen) and seen[-1] >= 0.29  # every tick went through it


# ------------------------------------------------------------------------- the strip charts and the pick demo


def _frame(lay, nf, finger, proxy, wd, wa):
    from origami_haptics.view.channel import LoopStats

    rec = type("R", (), dict(
        t=0.0, finger=np.asarray(finger, float), proxy=np.asarray(proxy, float), wrench_desired=np.asarray(wd, float),
        wrench_command=np.zeros(4), wrench_achieved=np.asarray(wa, float), pose_target=np.zeros(4),
        pose_measured=np.zeros(4), currents=np.zeros(4), contact=np.zeros(nf, int), bodies=np.zeros((lay.n_bodies, 7)),
        fault=None, torsion_slip=np.zeros(nf, bool), finger_wrench=np.zeros((nf, 6))))()
    return rec


@given(st.lists(st.floats(-50, 50, allow_nan=False), min_size=1, max_size=30), st.sampled_from([0.2, 2.0]))
@settings(max_examples=200, deadline=None)
def test_chart_range_holds_the_data_and_zero_with_round_ends(values, span):
    from origami_haptics.view.server import chart_range

    lo, hi = chart_range(np.array(values), span)
    tol = 1e-9 * (hi - lo)  # a value within 1e-9 of a step of an end counts as on it (it is drawn on the edge)
    assert lo <= min(0.0, min(values)) + tol and hi >= max(0.0, max(values)) - tol and hi - lo >= span * (1 - 1e-9)
    assert math.copysign(1.0, lo) == 1.0 or lo < 0  # never a negative zero (the "-0" tick)
    assert hi - lo <= 3 * max(span, max(values) - min(values), max(abs(v) for v in values)) + 1e-9  # not 0..100


def test_charts_before_contact_and_after_have_a_sensible_y_range():
    from origami_haptics.view.channel import FrameLayout, LoopStats
    from origami_haptics.view.server import CHART_MIN_SPAN, ViewServer
    from origami_haptics.view.session import surface_spec

    v = ViewServer(surface_spec(interactive=False), port=0)
    try:
        for ch, span in zip(v.charts, CHART_MIN_SPAN):  # before any frame: a fixed range, not uPlot's auto 0..100
            lo, hi = ch.scales["y"]["range"]
            assert ch.scales["y"]["auto"] is False and lo < 0 < hi and hi - lo == pytest.approx(span)
        lay = FrameLayout(1, 0)
        q = np.array([[1.0, 0, 0, 0]])
        for k in range(5):  # in contact: Fz about 1 N, Mz about -3.4 N·mm
            rec = _frame(lay, 1, [[0, 0, 0.006]], [[0, 0, 0.008]], [0, 0, 1.0, -3.4e-3], [0, 0, 0.9, -3.0e-3])
            rec.t = 0.01 * k
            v.show(lay.unpack(lay.pack(rec, q, LoopStats(), np.zeros(lay.size)), k))
        v._show_charts()
        fz, mz = v.charts[2].scales["y"]["range"], v.charts[3].scales["y"]["range"]
        assert fz[0] <= 0.0 and 1.0 <= fz[1] <= 2.0 and mz[0] <= -3.4 and mz[1] >= 0.0 and mz[1] - mz[0] <= 10.0
    finally:
        v.close()


def test_charts_x_window_is_given_and_follows_the_newest_frame():
    """The x scale is never uPlot's auto (viser's page moved an auto x window at each y-range change: Mz was drawn
    over 0.1-1.2 s of a 0.1-9.2 s history) but the window (t − 6 s, t) of the newest frame, sent with every update,
    and the data is that window's frames."""
    from origami_haptics.view.channel import FrameLayout, LoopStats
    from origami_haptics.view.server import _HISTORY_S, ViewServer
    from origami_haptics.view.session import surface_spec

    v = ViewServer(surface_spec(interactive=False), port=0)
    try:
        assert all(ch.scales["x"] == {"time": False, "auto": False, "range": (0.0, _HISTORY_S)} for ch in v.charts)
        lay = FrameLayout(1, 0)
        q = np.array([[1.0, 0, 0, 0]])
        ranges = set()
        for k in range(300):  # 15 s at 20 frames per second, the torsion growing: the y range changes many times
            t = 0.05 * k
            rec = _frame(lay, 1, [[0, 0, 0.006]], [[0, 0, 0.008]], [0, 0, 1.0, -4e-4 * t], [0, 0, 0.9, -3.6e-4 * t])
            rec.t = t
            v.show(lay.unpack(lay.pack(rec, q, LoopStats(), np.zeros(lay.size)), k))
            if k == 0:
                continue
            v._show_charts()
            ranges.add(tuple(v.charts[3].scales["y"]["range"]))
            x = np.asarray(v.charts[3].data[0])
            for ch in v.charts:
                assert ch.scales["x"]["auto"] is False and ch.scales["x"]["range"] == pytest.approx((t - _HISTORY_S, t))
            assert x[-1] == t and x[0] >= t - _HISTORY_S - 1e-9 and np.all(np.diff(x) > 0)
        assert len(ranges) > 2 and x[0] == pytest.approx(t - _HISTORY_S)  # a full window once 6 s have passed
    finally:
        v.close()


def test_a_free_fingers_proxy_is_not_drawn_on_top_of_it():
    from origami_haptics.view.channel import FrameLayout, LoopStats
    from origami_haptics.view.server import ViewServer
    from origami_haptics.view.session import pick_spec

    spec = pick_spec()
    v = ViewServer(spec, port=0)
    try:
        lay = FrameLayout(spec.n_fingers, len(spec.bodies))
        q = np.tile([1.0, 0, 0, 0], (2, 1))
        free = [[0.0, 0.02, 0.03], [0.0, -0.02, 0.03]]
        rec = _frame(lay, 2, free, free, np.zeros(4), np.zeros(4))
        v.show(lay.unpack(lay.pack(rec, q, LoopStats(), np.zeros(lay.size)), 1))
        assert v.nodes["/finger/0"].visible and v.nodes["/finger/1"].visible
        assert not v.nodes["/proxy/0"].visible and not v.nodes["/proxy/1"].visible  # no two spheres in one place
        held = [[0.0, 0.02, 0.032], [0.0, -0.02, 0.03]]  # finger 0 pressed 2 mm past its proxy
        rec = _frame(lay, 2, free, held, np.zeros(4), np.zeros(4))
        v.show(lay.unpack(lay.pack(rec, q, LoopStats(), np.zeros(lay.size)), 2))
        assert v.nodes["/proxy/0"].visible and not v.nodes["/proxy/1"].visible
    finally:
        v.close()
