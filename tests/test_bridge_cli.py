"""``ohd bridge`` as a user runs it: it serves, an application connects, SIGTERM stops it at zero current; with
``--realtime`` it says what the loop thread was granted; a loop setup that fails is a clear error, not a server
without a loop."""

from __future__ import annotations

import re
import signal
import subprocess
import sys

import pytest

from origami_haptics.bridge.client import Client
from origami_haptics.bridge.simulated import serve_simulated
from origami_haptics.errors import OrigamiHapticsError

WAIT = 60.0


def _serve(*extra: str) -> tuple[subprocess.Popen, str, str]:
    proc = subprocess.Popen([sys.executable, "-m", "origami_haptics.cli.main", "bridge", "--port", "0", *extra],
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    first = proc.stderr.readline()
    assert "preparing the simulated device" in first, first
    line = proc.stderr.readline()
    m = re.search(r"on (ws://127\.0\.0\.1:\d+)", line)
    if m is None:
        proc.kill()
        raise AssertionError(f"ohd bridge did not say where it serves: {line!r} {proc.stderr.read()!r}")
    return proc, m.group(1), line


@pytest.mark.parametrize("extra", [(), ("--realtime",)])
def test_ohd_bridge_serves_and_stops_at_zero_current_on_sigterm(extra):
    proc, address, line = _serve(*extra)
    try:
        if extra:
            # granted or refused, it says which (a container may refuse SCHED_FIFO: then the reason is given)
            assert "loop thread: SCHED_FIFO 80" in line or ("loop thread: normal scheduler" in line and "refused" in line)
        with Client(address, timeout=WAIT) as app:
            assert app.welcome["controls"] and app.welcome["loop_rate"] == pytest.approx(1900.0)
            assert app.ping(timeout=WAIT) > 0
        proc.send_signal(signal.SIGTERM)
        rest = proc.stderr.read()
        assert proc.wait(WAIT) == 0
        assert "stopped at zero current" in rest
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(WAIT)


def test_a_bad_realtime_priority_is_named():
    out = subprocess.run([sys.executable, "-m", "origami_haptics.cli.main", "bridge", "--port", "0", "--realtime",
                          "--priority", "200"], capture_output=True, text=True, timeout=300)
    assert out.returncode != 0
    assert "priority" in out.stderr and "200" in out.stderr and "1..99" in out.stderr


def test_a_failing_loop_setup_is_an_error_not_a_server_without_a_loop(model):
    def broken() -> object:
        raise RuntimeError("no real-time service here")

    with pytest.raises(OrigamiHapticsError, match="loop setup failed.*no real-time service here"):
        serve_simulated(model, port=0, warm=False, loop_setup=broken)
