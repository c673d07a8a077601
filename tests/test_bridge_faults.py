"""Fault injection on the bridge's two processes: the network process killed, frozen (SIGSTOP) or flooded with a
stalled loop side, and the loop's process killed. Each ends with the force at zero current; nothing asserts on
time (waits have generous timeouts: a loaded CI machine is slow, not wrong)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from tests.waiting import wait_for
from origami_haptics.bridge.client import Client
from origami_haptics.bridge.simulated import serve_simulated

WAIT = 30.0


def _pressing(app: Client) -> None:
    """A finger 1 mm into a kinematic box at 500 N/m: 0.5 N wanted, current flowing."""
    app.send_scene([{"id": "ground", "type": "plane"},
                    {"id": "box", "type": "box", "motion": "kinematic", "centre": [0, 0, 0.0],
                     "half_extents": [0.02, 0.02, 0.02], "stiffness": 500.0}])
    app.send_fingers([[0.0, 0.0, 0.04, 1, 0, 0, 0]])
    # pressed only once the finger is in the scene outside the box (a proxy): on a loaded machine both poses could
    # otherwise be applied in one tick behind the scene's build, and a finger first seen inside gets no force
    app.wait_state(lambda s: s.get("proxy") and s["proxy"][0] is not None, WAIT)
    app.send_fingers([[0.0, 0.0, 0.027, 1, 0, 0, 0]])
    app.wait_state(lambda s: s["device"]["state"] == "running" and s.get("wrench") and s["wrench"][2] > 0.3, WAIT)


def _zero_current(server) -> bool:  # noqa: ANN001
    s = server.core.snapshot
    return s is not None and s.state == "idle" and s.record is not None and not np.any(s.record.currents)


def _gone(pid: int) -> bool:
    """The process has ended (a zombie left for a parent that never reaps it counts as ended)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except FileNotFoundError:
        return True


@pytest.fixture
def server(model):
    srv = serve_simulated(model, port=0)
    yield srv
    srv.stop()


def test_the_network_process_killed_fades_the_force_to_zero_current(server):
    app = Client(server.address, rate=90.0, heartbeat=2.0, timeout=WAIT, auto_heartbeat=True).connect()
    try:
        _pressing(app)
        assert server.core.controller is not None and np.any(server.core.snapshot.record.currents)
        os.kill(server.network_pid, signal.SIGKILL)
        # the heartbeat (2 s, kept alive) has not lapsed: it is the pipe closing that counts as the application leaving
        wait_for(lambda: server.core.controller is None, "the loop to treat the application as gone")
        wait_for(lambda: _zero_current(server), "zero current")
        assert server.error is not None and "network process ended" in str(server.error)
        from origami_haptics.errors import OrigamiHapticsError

        with pytest.raises(OrigamiHapticsError, match="network process ended"):
            server.serve_forever()
    finally:
        app.close()


def test_a_frozen_network_process_never_holds_the_loop_and_the_heartbeat_fades_the_force(server):
    app = Client(server.address, rate=90.0, heartbeat=0.25, timeout=WAIT).connect()
    try:
        _pressing(app)
        os.kill(server.network_pid, signal.SIGSTOP)  # nothing reaches the loop; pongs and states pile up
        try:
            t0 = server.core.ticks
            # the loop ticks on (its pongs and states go to a queue, never a blocking write) ...
            wait_for(lambda: server.core.ticks > t0 + 2000, "the loop to tick on")
            # ... and with no message within the heartbeat the force fades to zero current
            wait_for(lambda: _zero_current(server), "zero current after the lapsed heartbeat")
            assert server.core.controller is not None  # not a disconnect: the heartbeat rule did it
        finally:
            os.kill(server.network_pid, signal.SIGCONT)
        # thawed, the application's next messages bring the device back (soft start: no step)
        app.wait_state(lambda s: s["device"]["state"] == "running", WAIT)
        assert app.ping() > 0
    finally:
        app.close()
    wait_for(lambda: _zero_current(server), "zero current after the app left")


def test_the_loop_process_killed_ends_the_network_process(tmp_path):
    script = textwrap.dedent("""
        import sys, time
        from origami_haptics.bridge.simulated import serve_simulated
        srv = serve_simulated(port=0, warm=False)
        print(srv.network_pid, srv.address, flush=True)
        time.sleep(600)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline().split()
        net_pid, address = int(line[0]), line[1]
        with Client(address, timeout=WAIT) as app:
            assert app.welcome["controls"]
            proc.kill()  # the loop's process dies with an application connected
            proc.wait(WAIT)
            wait_for(lambda: _gone(net_pid), "the network process to end with the loop's")
            wait_for(lambda: app._closed.is_set(), "the application to see the connection close")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(WAIT)


def test_a_script_without_a_main_guard_can_serve(tmp_path):
    # the network process is a fresh interpreter, not multiprocessing's spawn: it does not run the caller's script
    path = tmp_path / "serve.py"
    path.write_text("from origami_haptics.bridge.simulated import serve_simulated\n"
                    "srv = serve_simulated(port=0, warm=False)\n"
                    "print('listening', srv.address.startswith('ws://127.0.0.1:'), flush=True)\n"
                    "srv.stop()\n")
    out = subprocess.run([sys.executable, str(path)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("listening True") == 1


def test_a_sender_stuck_writing_a_state_does_not_hold_back_the_loops_pongs(server, monkeypatch):
    # the sender thread writes states; if it is held up mid-write (here: blocked until released; in life, waiting
    # for the GIL behind a loop that spins), the loop must still answer pings: it writes pongs into the pipe itself
    import threading

    import origami_haptics.bridge.server as srv_mod

    entered, release = threading.Event(), threading.Event()
    real = srv_mod.write_all

    def stuck(fd, data, timeout=0.1, stop=None):  # noqa: ANN001, ANN202
        if not release.is_set():
            entered.set()
            release.wait(WAIT)
        return real(fd, data, timeout, stop)

    app = Client(server.address, rate=90.0, heartbeat=2.0, timeout=WAIT).connect()
    try:
        _pressing(app)
        monkeypatch.setattr(srv_mod, "write_all", stuck)
        wait_for(entered.is_set, "the sender to be stuck in a write")
        try:
            rtts = [app.ping(timeout=WAIT) for _ in range(5)]  # answered while the sender is still stuck
            assert not release.is_set() and all(r > 0 for r in rtts)
        finally:
            release.set()
        app.wait_state(lambda s: s["device"]["state"] == "running", WAIT)  # states flow again
    finally:
        release.set()
        app.close()
