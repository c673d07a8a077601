"""The bridge over loopback: a Python client drives the pick demo's block from outside on the simulated device;
bad input, limits, tokens and a second application. Waits have generous timeouts and nothing asserts on time."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from tests.waiting import wait_for
from origami_haptics.bridge.client import BridgeClientError, Client
from origami_haptics.bridge.schema import Limits
from origami_haptics.bridge.simulated import serve_simulated
from origami_haptics.errors import OrigamiHapticsError

WAIT = 30.0  # seconds: a loaded CI machine is slow, not wrong


@pytest.fixture(scope="module")
def server(model):
    srv = serve_simulated(model, port=0, limits=Limits(max_message_bytes=64 * 1024, max_rate=500.0, burst=50))
    yield srv
    srv.stop()


# The pick demo (experiments.demos.run_pick_demo): ground and a 40 × 30 × 40 mm block, 500 N/m, friction 2.0 / 1.8;
# the index finger's device has its pad toward the block (−y), so its z axis is world +y.
PICK_MATERIAL = {"stiffness": 500.0, "static_friction": 2.0, "dynamic_friction": 1.8}
R_INDEX = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
Q_INDEX = [0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5)]  # the quaternion of R_INDEX (w, x, y, z)
GRASP = [0.008, 0.015 + 0.008 - 0.003, 0.02]      # the pick script's index finger at the grasp (3 mm squeeze)


def test_quaternion_of_the_index_device():
    from origami_haptics._util.rotations import quat_to_matrix

    np.testing.assert_allclose(quat_to_matrix(np.array(Q_INDEX)), R_INDEX, atol=1e-12)


def test_a_python_client_drives_the_pick_block_and_the_device_renders_it(server, model):
    with Client(server.address, rate=90.0, heartbeat=0.5, timeout=WAIT) as app:
        assert app.welcome["controls"] and app.welcome["version"] == 1
        app.send_scene([{"id": "ground", "type": "plane", **PICK_MATERIAL},
                        {"id": "block", "type": "box", "motion": "kinematic", "centre": [0.0, -0.01, 0.02],
                         "half_extents": [0.02, 0.015, 0.02], **PICK_MATERIAL}])
        app.send_fingers([[*GRASP, *Q_INDEX]])
        # the app moves the block into the finger at 50 mm/s, at 90 Hz with its velocity, then holds it
        y, v = -0.01, 0.05
        while y < 0.0:
            y = min(0.0, y + v / 90.0)
            app.send_pose("block", [0.0, y, 0.02, 1, 0, 0, 0], velocity=[0, v if y < 0.0 else 0.0, 0, 0, 0, 0])
            time.sleep(1 / 90)
        # Hooke, by hand: the block's +y face at 0.015 m, the fingertip surface at 0.020 − 0.008 = 0.012 m: 3 mm
        # at 500 N/m = 1.5 N pushing the finger along +y, which is the device's +z (normal force)
        s = app.wait_state(lambda s: s.get("wrench_desired") and abs(s["wrench_desired"][2] - 1.5) < 1e-6, WAIT)
        np.testing.assert_allclose(s["wrench_desired"], [0.0, 0.0, 1.5, 0.0], atol=1e-6)
        assert s["contact"] == [1]
        np.testing.assert_allclose(s["proxy"][0], [GRASP[0], 0.015 + 0.008, GRASP[2]], atol=1e-9)
        # the simulated tactor really pushes: the pad's reaction approaches the desired normal force
        s = app.wait_state(lambda s: s["device"]["state"] == "running" and s["wrench_achieved"][2] > 0.75, WAIT)
        # commanded: 1.5 N, or the most the motors hold along +z against their own friction if that is less
        import origami_haptics as oh

        cap = oh.force_capability(model, model.limits.neutral_pose, friction=True).row("combined")["F+z"]
        assert s["wrench"][2] == pytest.approx(min(1.5, cap), rel=1e-6)
        # the app lifts the block 10 mm (the face still covers the finger: the same normal force) ...
        for k in range(1, 19):
            app.send_pose("block", [0.0, 0.0, 0.02 + 0.01 * k / 18, 1, 0, 0, 0])
            time.sleep(1 / 90)
        s = app.wait_state(lambda s: s["wrench_desired"][2] == pytest.approx(1.5, abs=1e-6) and s["seq"] > 0, WAIT)
        # ... and takes it away: the force goes to zero
        app.send_pose("block", [0.0, -0.02, 0.03, 1, 0, 0, 0])
        app.wait_state(lambda s: s["contact"] == [0] and s["wrench_desired"] == [0.0, 0.0, 0.0, 0.0], WAIT)
        rtt = [app.ping() for _ in range(20)]
        assert all(r > 0 for r in rtt)
    # the app has gone: zero current
    wait_for(lambda: server.core.snapshot.state == "idle" and not np.any(server.core.snapshot.record.currents),
             "zero current after the app left")


def test_bad_input_gets_error_replies_and_is_counted(server):
    with Client(server.address, timeout=WAIT) as app:
        before = dict(server.counts)
        cases = [("{\"type\": \"scene\", \"objects\": [", "truncated"), ("nonsense", "malformed"),
                 (json.dumps({"type": "hello", "version": 99}), "unknown_version"),
                 (json.dumps({"type": "warp"}), "unknown_type"),
                 (json.dumps({"type": "heartbeat"}) + " " * (64 * 1024), "oversized"),
                 (json.dumps({"type": "wrench", "wrench": [0, 0, "x", 0]}), "bad_value")]
        for frame, code in cases:
            n = len(app.errors)
            app.send_raw(frame)
            e = app.wait_error(code, WAIT, after=n)
            assert e["count"] >= 1
        for _, code in cases:
            assert server.counts[code] >= before.get(code, 0) + 1
        s = app.wait_state(lambda s: sum(s["errors"].values()) >= len(cases), WAIT)
        assert set(s["errors"]) >= {c for _, c in cases}
        app.ping()  # still served


def test_a_frame_over_the_hard_cap_closes_the_connection(server):
    app = Client(server.address, timeout=WAIT).connect()
    n = server.counts["oversized"]
    app.send_raw("x" * (4 * 64 * 1024 + 10))
    wait_for(lambda: app._closed.is_set(), "the server to close")
    assert app.close_code == 1009
    wait_for(lambda: server.counts["oversized"] > n, "the oversized frame to be counted")
    app.close()


def test_a_flood_is_rate_limited_and_the_loop_runs_on(server):
    with Client(server.address, timeout=WAIT, auto_heartbeat=False) as app:
        t0 = server.core.ticks
        n0 = server.counts["rate_limited"]
        for _ in range(3000):
            app.send({"type": "heartbeat"})
        for _ in range(100):  # the flood has been read when a pong comes back (one connection: in order)
            time.sleep(0.2)   # (a ping sent while the bucket is empty is itself dropped: let it refill)
            try:
                app.ping(timeout=2.0)
                break
            except BridgeClientError:
                continue
        limited = server.counts["rate_limited"] - n0
        assert limited > 0
        replies = sum(e["code"] == "rate_limited" for e in app.errors)
        assert replies <= limited
        assert server.core.ticks > t0


def test_token_buckets_limit_messages_and_error_replies():
    # the limiter on a clock of its own: 1000 messages at one instant, then a second later
    from origami_haptics.bridge.netproc import NetConfig, NetServer, _Conn

    srv = NetServer(NetConfig("127.0.0.1", 0, None, Limits(max_rate=100.0, burst=20), (), {}))
    c = _Conn(1, tokens=20.0, refill_t=0.0)
    admitted = sum(srv.admit(c, 0.0) for _ in range(1000))
    assert admitted == 20  # the burst
    replies = sum(srv.refuse(c, "rate_limited", "x") is not None for _ in range(980))
    assert replies == 10 and c.refused == 980  # every refusal counted, only the error bucket's worth answered
    assert srv.counts["rate_limited"] == 980
    assert sum(srv.admit(c, 1.0) for _ in range(1000)) == 20  # a second later: refilled up to the burst again
    assert sum(srv.admit(c, 1.05) for _ in range(1000)) == 5  # 50 ms at 100/s


def test_scenes_are_limited_to_a_few_per_second(server):
    with Client(server.address, timeout=WAIT) as app:
        for _ in range(3):  # back to back: the second and third come within 0.2 s of the first
            app.send_scene([{"id": "ground", "type": "plane"}])
        assert "scenes per second" in app.wait_error("rate_limited", WAIT)["message"]


def test_a_connection_that_never_says_hello_is_closed(server):
    from websockets.sync.client import connect

    ws = connect(server.address)
    with pytest.raises(Exception) as e:  # closed by the server after its hello timeout
        ws.recv(timeout=WAIT)
    assert getattr(getattr(e.value, "rcvd", None), "code", None) == 1008
    ws.close()


def test_an_unknown_version_hello_is_refused(server):
    with pytest.raises(BridgeClientError, match="version 2 is not spoken"):
        Client(server.address, version=2, timeout=WAIT).connect()


def test_a_second_application_may_watch_but_not_command(server):
    with Client(server.address, timeout=WAIT) as first, Client(server.address, timeout=WAIT) as second:
        assert first.welcome["controls"] and not second.welcome["controls"]
        second.send_scene([{"id": "ground", "type": "plane"}])
        assert "another application controls" in second.wait_error("unauthorised", WAIT)["message"]
        second.state()  # it does get the state stream


def test_a_web_page_cannot_reach_the_device_through_loopback(server):
    # browsers send an Origin header; the server admits none unless told to (allow_origins)
    with pytest.raises(BridgeClientError, match="403"):
        Client(server.address, origin="http://evil.example", timeout=WAIT).connect()


def test_network_exposure_needs_a_token_and_the_token_is_checked(model):
    from origami_haptics.bridge.server import BridgeServer

    with pytest.raises(OrigamiHapticsError, match="needs a shared token"):
        BridgeServer(object(), host="0.0.0.0")
    with pytest.raises(OrigamiHapticsError, match="at least 16"):
        BridgeServer(object(), token="short")
    srv = serve_simulated(model, port=0, token="a-long-enough-secret", warm=False)
    try:
        with pytest.raises(BridgeClientError, match="wrong token"):
            Client(srv.address, token="not-the-secret-at-all", timeout=WAIT).connect()
        with pytest.raises(BridgeClientError):
            Client(srv.address, timeout=WAIT).connect()
        with Client(srv.address, token="a-long-enough-secret", timeout=WAIT) as ok:
            assert ok.welcome["controls"]
    finally:
        srv.stop()


def test_selftest_passes_against_the_simulated_device(server, capsys):
    from origami_haptics.cli.main import main

    rc = main(["bridge", "selftest", server.address, "--json", "--timeout", str(WAIT)])
    res = json.loads(capsys.readouterr().out)
    timing = {"state stream at the granted rate", "round trip through the haptic loop"}  # judged on wall time
    failed = [c for c in res["checks"] if not c["passed"] and c["name"] not in timing]
    assert not failed, failed
    names = {c["name"] for c in res["checks"]}
    assert {"finger in the scene: rendered normal force", "kinematic pose update moves the contact",
            "heartbeat lapse fades the force to zero", "unknown version is refused",
            "truncated message gets an error reply"} <= names
    assert rc == (0 if res["passed"] else 1)


@pytest.mark.heavy
def test_selftest_fails_against_a_server_that_renders_wrong(model):
    # the conformance test must be able to fail: a bridge whose device renders half the stiffness
    from origami_haptics.bridge import selftest as st

    srv = serve_simulated(model, port=0, warm=False)
    orig = srv.core.make_pipeline

    def soft(world):  # noqa: ANN001, ANN202
        import dataclasses

        from origami_haptics.haptics.rendering import Scene

        if isinstance(world, Scene):
            world = Scene(tuple(dataclasses.replace(o, material=dataclasses.replace(
                o.material, stiffness=o.material.stiffness / 2)) for o in world.objects))
        return orig(world)

    srv.core.make_pipeline = soft
    try:
        res = st.selftest(srv.address, timeout=5.0)
    finally:
        srv.stop()
    bad = {c.name for c in res.checks if not c.passed}
    assert "finger in the scene: rendered normal force" in bad and not res.passed


def test_bridge_command_refuses_a_network_address_without_a_token(capsys):
    from origami_haptics.cli.main import main

    assert main(["bridge", "--listen", "0.0.0.0:8765"]) == 1
    assert "serves on a network: give a shared token" in capsys.readouterr().err


def test_a_pong_means_the_loop_has_applied_every_message_sent_before_the_ping(server):
    # the pong is sent at the start of the tick that applied the ping: every earlier message of the connection (in
    # order on one WebSocket) has been applied by then, so the loop's track of the box has seen each update
    with Client(server.address, timeout=WAIT) as app:
        app.send_scene([{"id": "ground", "type": "plane"},
                        {"id": "box", "type": "box", "motion": "kinematic", "centre": [0.0, 0.0, 0.0],
                         "half_extents": [0.02, 0.02, 0.02]}])
        app.ping()
        wait_for(lambda: server.core.built is not None and "box" in server.core.built.index, "the scene")
        n0 = server.core.poses_applied.get("box", 0)
        for k in range(1, 16):
            app.send_pose("box", [0.0, 0.0, 0.0005 * k, 1, 0, 0, 0])
            app.ping()
            assert server.core.poses_applied["box"] == n0 + k


def test_messages_right_behind_a_scene_are_checked_against_that_scene(server):
    # a scene is built off the loop (the builder thread); the poses sent right behind it name its new objects and
    # must be checked after it, in order, not refused as unknown ids
    with Client(server.address, timeout=WAIT) as app:
        for round_ in range(3):
            oid = f"crate{round_}"
            n = len(app.errors)
            app.send_scene([{"id": "ground", "type": "plane"},
                            {"id": oid, "type": "box", "motion": "kinematic", "centre": [0.0, 0.0, 0.0],
                             "half_extents": [0.02, 0.02, 0.02]}])
            for k in range(1, 6):
                app.send_pose(oid, [0.0, 0.0, 0.0005 * k, 1, 0, 0, 0])
            app.ping()
            assert list(app.errors)[n:] == []
            assert server.core.poses_applied[oid] == 5
            time.sleep(0.25)  # scenes are limited to 5 per second
