"""The live view: channel, input guard, scene graph, and a scripted drag through viser's client protocol into the
simulated pipeline (no browser needed; the browser test is tests/test_view_browser.py)."""

from __future__ import annotations

import math
import re
import socket
import urllib.request

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_haptics.control.loopstats import LoopStats
from origami_haptics.view.channel import FrameChannel, FrameLayout, InputChannel, SeqSlot
from origami_haptics.view.guard import HandleGuard, twist_quaternion

viser = pytest.importorskip("viser", reason="viser (a dependency of the view) is not installed")


class _Rec:
    def __init__(self, rng: np.random.Generator, nf: int, nb: int, fault: str | None = None) -> None:
        self.t = float(rng.uniform(0, 100))
        self.finger, self.proxy = rng.normal(size=(nf, 3)), rng.normal(size=(nf, 3))
        for k in ("wrench_desired", "wrench_command", "wrench_achieved", "pose_target", "pose_measured", "currents"):
            setattr(self, k, rng.normal(size=4))
        self.contact = rng.integers(0, 3, nf)
        self.torsion_slip = rng.random(nf) < 0.5
        self.finger_wrench = rng.normal(size=(nf, 6))
        self.bodies = rng.normal(size=(nb, 7))
        self.fault = fault


# ------------------------------------------------------------------------------------------------------ channel
@settings(max_examples=30, deadline=None)
@given(nf=st.integers(1, 3), nb=st.integers(0, 3), seed=st.integers(0, 2**31), fault=st.sampled_from([None, "overcurrent leg 2"]))
def test_frame_pack_unpack_round_trip(nf: int, nb: int, seed: int, fault: str | None) -> None:
    rng = np.random.default_rng(seed)
    lay = FrameLayout(nf, nb)
    rec = _Rec(rng, nf, nb, fault)
    q = rng.normal(size=(nf, 4))
    stats = LoopStats(rate=1900.0, ticks=12, overruns=3, jitter_p99=1e-5, compute_mean=2e-4)
    f = lay.unpack(lay.pack(rec, q, stats, np.zeros(lay.size)), 7)
    for k in ("finger", "proxy", "wrench_desired", "wrench_command", "wrench_achieved", "pose_target",
              "pose_measured", "currents", "bodies"):
        np.testing.assert_array_equal(getattr(f, k), getattr(rec, k))
    np.testing.assert_array_equal(f.finger_quat, q)
    np.testing.assert_array_equal(f.contact, rec.contact)
    np.testing.assert_array_equal(f.torsion_slip, rec.torsion_slip)
    np.testing.assert_array_equal(f.finger_wrench, rec.finger_wrench)
    assert f.torsion_slip.dtype == bool
    assert f.t == rec.t and f.fault == fault and f.stats == stats and f.seq == 7


def test_pack_fills_fingers_the_pipeline_has_not_seen_yet_with_nan() -> None:
    lay = FrameLayout(2, 0)
    rec = _Rec(np.random.default_rng(0), 1, 0)
    rec.torsion_slip = np.array([True])
    out = np.full(lay.size, 7.0)  # stale values in the vector must not survive
    f = lay.unpack(lay.pack(rec, None, LoopStats(), out))
    np.testing.assert_array_equal(f.finger[0], rec.finger[0])
    assert np.all(np.isnan(f.finger[1])) and f.contact[1] == 0
    assert f.torsion_slip.tolist() == [True, False] and np.all(f.finger_wrench[1] == 0)
    # a record without the torsional fields (an older pipeline's, a replayed log's) packs as no slip, no wrench
    del rec.torsion_slip, rec.finger_wrench
    f = lay.unpack(lay.pack(rec, None, LoopStats(), out))
    assert not f.torsion_slip.any() and not f.finger_wrench.any()


def test_channel_keeps_the_newest_frame_and_counts_dropped_ones() -> None:
    lay = FrameLayout(1, 0)
    ch = FrameChannel(lay, rate=60.0)
    reader = FrameChannel(lay, rate=60.0, name=ch.slot.name)  # the view's side, attached by name
    try:
        rng = np.random.default_rng(1)
        recs = [_Rec(rng, 1, 0) for _ in range(4)]
        assert reader.poll() is None  # nothing written yet
        for k, r in enumerate(recs[:3]):
            assert ch.offer(r, now=10.0 + k)  # a second apart: each is due
        f = reader.poll()
        assert f is not None and f.t == recs[2].t and f.seq == 3
        assert reader.dropped == 2 and reader.poll() is None
        # offers faster than the frame rate are not written (the loop's tick stays one clock read)
        assert not ch.offer(recs[3], now=12.0 + 0.5 / 60)
        assert ch.offered == 4 and ch.sent == 3
    finally:
        reader.close()
        ch.close()


def test_seqslot_refuses_bad_size_and_input_channel_refuses_non_finite_targets() -> None:
    with pytest.raises(ValueError, match="positive int"):
        SeqSlot(0)
    with pytest.raises(ValueError, match=r"\[1, 120\] Hz"):
        FrameChannel(FrameLayout(1, 0), rate=1000.0)
    ic = InputChannel()
    try:
        ic.publish(np.array([np.nan, 0, 0, 1, 0, 0, 0]), 0.01, {"accepted": 5})
        assert ic.latest() is None and ic.counters["accepted"] == 5
        ic.publish(np.array([0.01, 0, 0, 1, 0, 0, 0]), 0.01, {})
        pose, grip = ic.latest()
        assert pose[0] == 0.01 and grip == 0.01
    finally:
        ic.close()


# ------------------------------------------------------------------------------------------------------ guard
@given(a=st.floats(-3.1, 3.1), sx=st.floats(-0.5, 0.5), sy=st.floats(-0.5, 0.5))
def test_twist_of_twist_times_swing_is_the_twist(a: float, sx: float, sy: float) -> None:
    from scipy.spatial.transform import Rotation

    z = np.array([0.0, 0.0, 1.0])
    # swing about an axis perpendicular to z, applied after the twist (q = swing ⊗ twist): its twist about z is a
    R = Rotation.from_rotvec([sx, sy, 0.0]) * Rotation.from_rotvec(a * z)
    x, y, zq, w = R.as_quat()
    assert math.isclose(twist_quaternion(np.array([w, x, y, zq]), z), a, abs_tol=1e-9)
    assert math.isclose(twist_quaternion(-np.array([w, x, y, zq]), z), a, abs_tol=1e-9)  # q and −q: one rotation


def test_guard_refuses_nan_clips_far_positions_limits_steps_and_drops_floods() -> None:
    g = HandleGuard(lower=[-0.05, -0.05, 0.0], upper=[0.05, 0.05, 0.05], max_step=0.01, max_rate=100.0,
                    start=[0.0, 0.0, 0.02])
    assert g.handle([np.nan, 0, 0], [1, 0, 0, 0], now=0.0) is None
    assert g.handle([0, 0, 0.02], [0, 0, 0, 0], now=0.0) is None  # zero quaternion
    assert g.handle("junk", [1, 0, 0, 0], now=0.0) is None
    assert g.counters["nonfinite"] == 3
    p = g.handle([5.0, 0.0, 0.02], [1, 0, 0, 0], now=1.0)  # 5 m away: clipped onto the box, then one max step
    np.testing.assert_allclose(p[:3], [0.01, 0.0, 0.02])
    for k in range(10):
        p = g.handle([5.0, 0.0, 0.02], [1, 0, 0, 0], now=2.0 + k)
    np.testing.assert_allclose(p[:3], [0.05, 0.0, 0.02])  # never outside the box
    assert g.counters["clipped"] == 11
    n = g.counters["flooded"]
    for k in range(50):  # 50 events within 5 ms: only the first is taken
        g.handle([0.04, 0.0, 0.02], [1, 0, 0, 0], now=20.0 + k * 1e-4)
    assert g.counters["flooded"] - n == 49
    big = g.handle([0.04, 0.0, 0.02], [math.cos(1.2), 0, 0, math.sin(1.2)], now=30.0)  # 137° twist > 90°
    assert math.isclose(2 * math.atan2(big[6], big[3]), math.radians(90.0))
    assert g.set_grip(float("nan")) == g.grip and g.set_grip(1.0) == g.grip_range[1]


# ------------------------------------------------------------------------------------------------------ server
def _surface_spec(**kw: object):  # noqa: ANN202
    from origami_haptics.view.session import surface_spec

    return surface_spec(**kw)


def test_server_binds_loopback_on_a_free_port_and_holds_the_scene_graph() -> None:
    from origami_haptics.view.server import ViewServer

    v = ViewServer(_surface_spec(), port=0)
    try:
        assert v.server._websock_server._host == "127.0.0.1"  # noqa: SLF001 - what viser actually bound
        with socket.create_connection(("127.0.0.1", v.port), timeout=5):
            pass
        page = urllib.request.urlopen(f"http://127.0.0.1:{v.port}/", timeout=10).read()
        assert b"<html" in page.lower() and len(page) > 100_000  # the client is served from the wheel
        expected = {"/objects/0_block", "/finger/0", "/proxy/0", "/contact/0", "/wrench/desired", "/wrench/achieved",
                    "/wrench/torque_desired", "/wrench/torque_achieved", "/wrench/label", "/device/base",
                    "/device/tactor", "/device/target", "/device/label", "/handle"}
        assert expected <= set(v.nodes)
        assert len(v.charts) == 4
    finally:
        v.close()


def test_arrows_are_the_device_wrench_rotated_into_the_world() -> None:
    from origami_haptics.view.server import ViewServer
    from origami_haptics._util.rotations import matrix_to_quat as quat_from_matrix

    v = ViewServer(_surface_spec(interactive=False), port=0)
    try:
        lay = FrameLayout(1, 0)
        rec = _Rec(np.random.default_rng(3), 1, 0)
        rec.wrench_desired = np.array([1.0, 0.0, 0.0, 0.002])
        R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # finger turned 90° about z
        f = lay.unpack(lay.pack(rec, quat_from_matrix(R)[None], LoopStats(), np.zeros(lay.size)))
        vec = v.arrow_vectors(f)
        np.testing.assert_allclose(vec["desired"], [0.0, 1.0, 0.0], atol=1e-12)  # device x is world y
        np.testing.assert_allclose(vec["torque_desired"], [0.0, 0.0, 0.002], atol=1e-12)
        v.show(f)
        pts = v.nodes["/wrench/desired"].points
        np.testing.assert_allclose(pts[0, 1] - pts[0, 0], v.spec.force_scale * vec["desired"], atol=1e-6)
    finally:
        v.close()


def test_a_finger_lost_from_the_tracker_keeps_its_last_orientation_for_the_arrows() -> None:
    # the README's `ohd run … --view --tracker examples/finger.csv` killed the view when the recording ended: a NaN
    # finger row reached quat_to_matrix while its proxy (held by the pipeline) was still finite
    from origami_haptics._util.rotations import matrix_to_quat as quat_from_matrix
    from origami_haptics.view.server import ViewServer

    v = ViewServer(_surface_spec(interactive=False), port=0)
    try:
        lay = FrameLayout(1, 0)
        rec = _Rec(np.random.default_rng(3), 1, 0)
        rec.wrench_desired = np.array([1.0, 0.0, 0.0, 0.002])
        R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        seen = v.arrow_vectors(lay.unpack(lay.pack(rec, quat_from_matrix(R)[None], LoopStats(), np.zeros(lay.size))))
        lost = lay.unpack(lay.pack(rec, np.full((1, 4), np.nan), LoopStats(), np.zeros(lay.size)))
        assert not np.all(np.isfinite(lost.finger_quat[0]))
        got = v.arrow_vectors(lost)
        for k in seen:
            np.testing.assert_allclose(got[k], seen[k], atol=1e-12)
        v.show(lost)  # and the frame is drawn, not an exception
    finally:
        v.close()


def test_bad_ports_and_scenes_are_refused() -> None:
    from origami_haptics.view.server import ViewServer
    from origami_haptics.view.spec import SceneSpec, spec_from_world

    with pytest.raises(ValueError, match="port"):
        ViewServer(SceneSpec(()), port=70000)
    with pytest.raises(ValueError, match="Scene or a bodies World"):
        spec_from_world(object())
    with pytest.raises(ValueError, match="n_fingers"):
        SceneSpec((), n_fingers=0)


def test_replay_shows_the_row_at_the_slider_time_and_says_what_the_log_lacks() -> None:
    from origami_haptics.view.replay import ReplayView, replay_columns
    from origami_haptics.view.spec import SceneSpec

    t = np.arange(0.0, 1.0, 0.001)
    cols = {"t_s": t, "x_m": 1e-3 * t, "y_m": 0 * t, "z_m": -0.02 + 0 * t, "theta_rad": 0.1 * t,
            "i1_A": t, "i2_A": t, "i3_A": t, "i4_A": t}
    have = replay_columns(cols)
    assert have["pose_measured"] and have["currents"] and not have["finger"] and not have["wrench_desired"]
    rv = ReplayView(cols, SceneSpec(()), port=0)
    try:
        f = rv.show_time(0.5004)  # the last row at or before the time
        assert f.t == t[500] and f.pose_measured[0] == cols["x_m"][500] and np.all(np.isnan(f.finger))
        rv.show_time(0.25)
        x0 = rv.view.spec.device_offset[0]
        assert rv.view.nodes["/device/tactor"].position[0] == pytest.approx(x0 + cols["x_m"][250])
        assert rv.show_time(-5.0).t == 0.0 and rv.show_time(99.0).t == t[-1]  # clipped to the log
    finally:
        rv.close()
    with pytest.raises(ValueError, match="t_s"):
        ReplayView({"x_m": t}, SceneSpec(()), port=0)
    with pytest.raises(ValueError, match="non-decreasing"):
        ReplayView({"t_s": t[::-1]}, SceneSpec(()), port=0)


def test_cli_run_view_replay_view_and_interactive_demo_end_cleanly(tmp_path, capsys, monkeypatch) -> None:  # noqa: ANN001
    import threading

    import origami_haptics.cli.view as cli_view
    from origami_haptics.cli.main import main

    # watch the hook ``ohd run --view`` puts in the loop: what it sends, from which thread, how often
    seen = {"ticks": 0, "snapshots": 0, "threads": set(), "records": [], "pipe": None}
    real_attach = cli_view.attach_run_view

    def attach(*a: object):  # noqa: ANN202
        view, hook = real_attach(*a)
        seen["view"] = view
        offer = view.frames.offer

        def spy_offer(rec: object, *rest: object, **kw: object) -> bool:
            seen["records"].append(rec)
            return offer(rec, *rest, **kw)

        view.frames.offer = spy_offer

        def counted(pipe, t):  # noqa: ANN001, ANN202
            if seen["pipe"] is None:
                seen["pipe"] = pipe
                snap = pipe.snapshot

                def spy_snapshot():  # noqa: ANN202
                    seen["snapshots"] += 1
                    return snap()

                pipe.snapshot = spy_snapshot
            seen["ticks"] += 1
            seen["threads"].add(threading.get_ident())
            return hook(pipe, t)

        return view, counted

    monkeypatch.setattr(cli_view, "attach_run_view", attach)
    out = tmp_path / "run"
    assert main(["run", "--backend", "sim", "--clock", "wall", "--duration", "0.3", "--view", "--port", "0", "--yes",
                 "--max-gap", "1000", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "ohd run --view: open http://localhost:" in text and "duration reached" in text
    # frames were fed through the channel, each one a fresh public snapshot, made only for a frame being sent
    view = seen["view"]
    assert view.frames.sent >= 2 and seen["snapshots"] == view.frames.sent == len(seen["records"])
    assert seen["ticks"] > 5 * view.frames.sent  # not every tick: 60 Hz against the loop's 1900 Hz
    assert len(seen["threads"]) == 1  # all from the loop's one thread
    ts = [r.t for r in seen["records"]]
    assert all(b > a for a, b in zip(ts, ts[1:])) and ts[-1] > 0.1  # the pipeline's time moves on in the frames
    assert main(["replay", str(out / "log"), "--view", "--port", "0", "--duration", "0.3"]) == 0
    assert "time slider" in capsys.readouterr().out
    assert main(["demo", "surface", "--interactive", "--port", "0", "--duration", "0.5"]) == 0
    text = capsys.readouterr().out
    assert "--interactive: open http://localhost:" in text and "ticks at 1900 Hz" in text
    # another address: refused without a token, naming the option; with one, the address printed carries it
    monkeypatch.delenv("OHD_VIEW_TOKEN", raising=False)
    assert main(["demo", "pick", "--interactive", "--host", "127.0.0.2", "--port", "0", "--duration", "0.3"]) != 0
    assert "needs --token" in capsys.readouterr().err
    assert main(["demo", "pick", "--interactive", "--host", "127.0.0.2", "--new-token", "--port", "0",
                 "--duration", "0.3"]) == 0
    text, err = capsys.readouterr()
    assert re.search(r"open http://127\.0\.0\.2:\d+/\?token=[\w-]{43} ", text), text
    assert "WARNING" in err


def test_cli_network_exposure_needs_a_token_and_says_which_option(capsys, monkeypatch) -> None:  # noqa: ANN001
    import argparse

    from origami_haptics.cli.view import TOKEN_ENV, view_access
    from origami_haptics.errors import OrigamiHapticsError

    def ns(**kw: object) -> argparse.Namespace:
        return argparse.Namespace(**{"host": "127.0.0.1", "port": 8080, "token": None, "new_token": False, **kw})

    monkeypatch.delenv(TOKEN_ENV, raising=False)
    assert view_access(ns()) == ("127.0.0.1", None)
    assert capsys.readouterr().err == ""
    with pytest.raises(OrigamiHapticsError, match="--token"):
        view_access(ns(host="0.0.0.0"))
    with pytest.raises(OrigamiHapticsError, match="16 to 256 characters"):
        view_access(ns(host="0.0.0.0", token="short"))
    good = "x" * 20
    assert view_access(ns(host="0.0.0.0", token=good)) == ("0.0.0.0", good)
    assert "WARNING" in capsys.readouterr().err
    monkeypatch.setenv(TOKEN_ENV, good + "y")
    assert view_access(ns(host="0.0.0.0")) == ("0.0.0.0", good + "y")
    with pytest.raises(OrigamiHapticsError, match="not both"):
        view_access(ns(new_token=True))
    monkeypatch.delenv(TOKEN_ENV)
    a, b = view_access(ns(new_token=True))[1], view_access(ns(new_token=True))[1]
    assert a != b and len(a) >= 40  # fresh random tokens
    with pytest.raises(OrigamiHapticsError, match="--port"):
        view_access(ns(port=-1))
    # below the CLI: viser itself never binds another address
    from origami_haptics.view.server import ViewServer

    with pytest.raises(ValueError, match="loopback only"):
        ViewServer(_surface_spec(), host="0.0.0.0", port=0)
