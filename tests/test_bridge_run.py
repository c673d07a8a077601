"""``ohd run --backend sim --bridge``: a Python client sends a scene to the run's own device (no re-homing), moves a
box into the finger and gets the wrench back; silence fades the force to zero, a disconnect too. The run is the
real command (``main([...])`` in the main thread, which a run needs for its signals); the application is a thread
that ends the run with ``ohd stop`` when it is done. Waits have generous timeouts; nothing asserts on time."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest

from origami_haptics.bridge.client import BridgeClientError, Client
from origami_haptics.cli.main import main

WAIT = 30.0
K = 500.0      # N/m, the box's stiffness
R = 0.008      # m, the fingertip radius (the pipeline's default)
FINGER = [0.0, 0.0, 0.05, 1.0, 0.0, 0.0, 0.0]  # world frame: 50 mm above the ground, device z = world z
BOX_HALF = 0.01


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_server(address: str) -> None:
    """Until the run listens (it warms its kernels and homes first). A bare TCP connection, not a client: a client's
    hello would make it the controlling application until the server has seen it leave."""
    host, port = address.removeprefix("ws://").rsplit(":", 1)
    end = time.monotonic() + 120.0
    while True:
        try:
            socket.create_connection((host, int(port)), timeout=1.0).close()
            return
        except OSError:
            if time.monotonic() > end:
                raise
            time.sleep(0.1)


def _scene(top: float) -> list:
    return [{"id": "ground", "type": "plane"},
            {"id": "box", "type": "box", "motion": "kinematic", "centre": [0.0, 0.0, top - BOX_HALF],
             "half_extents": [BOX_HALF, BOX_HALF, BOX_HALF], "stiffness": K}]


def _raise_box(app: Client, start: float, end: float, n: int = 30) -> None:
    """The application's frames: the box's top from ``start`` to ``end`` [m] at 90 Hz, with its velocity (zero
    at the end: the bridge extrapolates an object with its last velocity until the next update)."""
    v = (end - start) * 90.0 / n
    for k in range(1, n + 1):
        top = start + (end - start) * k / n
        app.send_pose("box", [0.0, 0.0, top - BOX_HALF, 1, 0, 0, 0], velocity=[0, 0, v if k < n else 0.0, 0, 0, 0])
        time.sleep(1 / 90)


def _wait_beating(app: Client, predicate) -> dict:  # noqa: ANN001 - callable(dict) -> bool
    """Wait for a state, keeping the heartbeat alive (the application's frame loop, with nothing else to send)."""
    end = time.monotonic() + WAIT
    while True:
        app.heartbeat()
        try:
            return app.wait_state(predicate, 0.05)
        except BridgeClientError:
            if time.monotonic() > end:
                raise


def _run_with(tmp_path, app, extra=()):  # noqa: ANN001, ANN202
    """Run ``ohd run --bridge`` in this (the main) thread and ``app(address, out)`` in another; the app's result."""
    port = _free_port()
    out = tmp_path / "run"
    address = f"ws://127.0.0.1:{port}"
    result: dict = {}

    def application() -> None:
        try:
            result["value"] = app(address)
        except BaseException as exc:  # noqa: BLE001 - reported by the test below
            result["error"] = exc
        finally:
            time.sleep(0.2)
            main(["stop", "--out", str(out)])  # what an operator does: SIGTERM, the run ends at zero current

    th = threading.Thread(target=application, daemon=True)
    th.start()
    code = main(["run", "--backend", "sim", "--bridge", "--listen", f"127.0.0.1:{port}", "--duration", "300",
                 "--max-gap", "1000", "--max-missed", "1000000000", "--log-writer", "thread", "--out", str(out),
                 "--json", *extra])
    th.join(WAIT)
    assert not th.is_alive(), f"the run ended (exit {code}) before the application was done"
    if "error" in result:
        raise result["error"]
    assert code == 1  # stopped by `ohd stop`, not by a fault: the app saw a live device until then
    return result["value"]


def _press_and_check(app: Client, depth: float) -> dict:
    """Raise the box into the finger by ``depth`` [m]; the state once the device renders the contact."""
    app.send_scene(_scene(FINGER[2] - R - 0.01))  # top 10 mm below the fingertip: no contact
    _raise_box(app, FINGER[2] - R - 0.01, FINGER[2] - R + depth)
    s = _wait_beating(app, lambda s: s.get("finger_wrench") and s["finger_wrench"][0]
                       and s["finger_wrench"][0][2] == pytest.approx(K * depth, rel=1e-6)
                       and s["device"]["state"] == "running" and s["wrench"][2] > 0.5 * K * depth)
    # Hooke by hand: the box pushes the finger up (world +z) by k · depth; no shear, no torque
    np.testing.assert_allclose(s["finger_wrench"][0], [0, 0, K * depth, 0, 0, 0], atol=1e-9)
    assert s["contact"] == [1] and s["torsion_slip"] == [False]
    # identity frames: the device's z is the world's; the rendered normal force is the same number
    assert s["wrench_desired"][2] == pytest.approx(K * depth, rel=1e-6)
    return s


def test_an_application_drives_ohd_run_with_its_fingers_silence_and_disconnect_fade_to_zero(tmp_path):
    def app(address: str) -> dict:
        seen = {}
        _wait_for_server(address)
        with Client(address, rate=90.0, heartbeat=0.3, auto_heartbeat=False, timeout=WAIT) as a, \
                Client(address, rate=90.0, timeout=WAIT) as watcher:
            assert a.welcome["controls"] and a.welcome["finger_source"] == "application"
            assert not watcher.welcome["controls"]
            a.send_fingers([FINGER])
            seen["pressed"] = _press_and_check(a, 0.002)
            # direct wrench mode needs a pipeline without a world: a run refuses it, and says why
            a.set_mode("wrench")
            assert "not available in ohd run" in a.wait_error("bad_value", WAIT)["message"]
            # the application falls silent (its frame loop stalls): the force fades to zero without a step up
            states: list = []
            seen["silent"] = a.wait_state(lambda s: states.append(s) or (
                s["device"]["state"] == "idle" and s["wrench"] == [0.0, 0.0, 0.0, 0.0]), WAIT)
            # from the lapse on (up to it the fade-in of the press may still be going up), only down
            gains = [x["device"]["gain"] for x in states if x["device"]["state"] != "running"]
            assert gains and all(g2 <= g1 + 1e-12 for g1, g2 in zip(gains, gains[1:]))
            # it comes back: the force fades back in
            a.send_fingers([FINGER])
            _wait_beating(a, lambda s: s["device"]["state"] == "running" and s["wrench"][2] > 0.5 * K * 0.002)
            n = watcher.states
            a.send({"type": "bye"})
            a.close()
            # the application has left: the watcher sees the force go to zero (within hold + fade)
            seen["after_bye"] = watcher.wait_state(lambda s: watcher.states > n and s["device"]["state"] == "idle"
                                                   and s["wrench"] == [0.0, 0.0, 0.0, 0.0], WAIT)
        return seen

    seen = _run_with(tmp_path, app)
    assert seen["pressed"]["loop"]["ticks"] > 0
    assert seen["silent"]["device"]["gain"] == 0.0 and seen["after_bye"]["device"]["gain"] == 0.0
    assert seen["after_bye"]["finger_wrench"][0] is not None  # the finger is still in the world, it feels nothing


def test_the_application_scene_replaces_the_runs_own_with_the_finger_from_the_tracker(tmp_path):
    # the run's own scene: a box 1 mm into the tracked finger once it has come down (it starts 10 mm higher)
    scene = tmp_path / "own.toml"
    scene.write_text('[[objects]]\ntype = "box"\ncentre = [0.0, 0.0, 0.033]\nhalf_extents = [0.02, 0.02, 0.01]\n'
                     f'stiffness = {K}\nname = "own"\n')
    t = np.arange(0.0, 400.0, 0.02)
    z = np.where(t < 0.5, 0.06, np.maximum(FINGER[2], 0.06 - (t - 0.5) * 0.02))
    track = tmp_path / "finger.csv"
    track.write_text("t,x,y,z,qw,qx,qy,qz\n" + "\n".join(f"{float(tk)!r},0.0,0.0,{float(zk)!r},1.0,0.0,0.0,0.0"
                                                         for tk, zk in zip(t, z)) + "\n")

    def app(address: str) -> dict:
        seen = {}
        _wait_for_server(address)
        with Client(address, rate=90.0, heartbeat=0.3, auto_heartbeat=False, timeout=WAIT) as a:
            assert a.welcome["finger_source"] == "tracker"
            # before the application's scene: the run renders its own, 1 mm into the tracked finger
            seen["own"] = _wait_beating(a, lambda s: s.get("finger_wrench") and s["finger_wrench"][0]
                                        and s["finger_wrench"][0][2] == pytest.approx(K * 0.001, rel=1e-6))
            a.send_fingers([FINGER])  # the tracker owns the fingers here
            assert "tracker" in a.wait_error("bad_value", WAIT)["message"]
            # the application's scene replaces it (no re-homing: the same run, its ticks go on)
            a.send_scene(_scene(FINGER[2] - R - 0.01))
            # (a state taken between the swap and the new world's first step has no finger yet: an empty list)
            seen["replaced"] = _wait_beating(a, lambda s: s["finger_wrench"] and s["finger_wrench"][0] == [0.0] * 6
                                             and s["contact"] == [0])
            seen["pressed"] = _press_and_check(a, 0.002)
            # silence: the tracker still sees the finger, the force fades to zero all the same
            seen["silent"] = a.wait_state(lambda s: s["device"]["state"] == "idle" and s["wrench"] == [0.0] * 4, WAIT)
        return seen

    seen = _run_with(tmp_path, app, ["--scene", str(scene), "--tracker", str(track)])
    assert seen["own"]["tick"] < seen["replaced"]["tick"] < seen["pressed"]["tick"]
    assert seen["silent"]["fingers"] == [None]  # handed to the pipeline as not seen


@pytest.mark.parametrize("argv, says", [
    (["--listen", "127.0.0.1:0"], "add --bridge"),
    (["--bridge-token", "x" * 16], "add --bridge"),
    (["--bridge", "--clock", "sim"], "--clock wall"),
    (["--bridge", "--listen", "0.0.0.0:8765"], "shared token"),
    (["--bridge", "--fingers", "9"], "--fingers"),
    (["--bridge", "--bridge-token", "short"], "at least 16 characters"),
])
def test_bridge_options_of_ohd_run_are_checked_before_any_work(tmp_path, capsys, monkeypatch, argv, says):
    monkeypatch.delenv("OHD_BRIDGE_TOKEN", raising=False)
    assert main(["run", "--backend", "sim", "--out", str(tmp_path / "run"), *argv]) != 0
    assert says in capsys.readouterr().err
    assert not (tmp_path / "run" / "log").exists()  # refused before the log, the homing and the loop
