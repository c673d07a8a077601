"""Safety across processes: a SIGKILLed `ohd run` on the stand-in 826 (whose watchdog timer runs in a process of its
own, as the board's does) ends at 0 A by the board's watchdog; `ohd stop` works from the first prompt and never
signals a process that merely reused the run's process id."""

import ctypes
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.standins import Control, build

ZERO = 0x8000
ROOT = Path(__file__).resolve().parents[1]


def _env(**extra):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra)
    return env


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    d = tmp_path_factory.mktemp("board")
    lib = build(d)["s826"]
    ctl = Control(lib, "fake826")
    for n in ("output", "safe_mode"):
        ctl.fn(n).restype = ctypes.c_uint
    ctl.fn("attach").argtypes = [ctypes.c_char_p]
    return d, lib, ctl


def _calibration(model, path):
    from origami_haptics.device.calibration import Calibration, save_calibration

    return save_calibration(Calibration.for_model(model, "lab-01"), path)


def _wait(pred, seconds=240.0):
    for _ in range(int(seconds / 0.02)):
        if pred():
            return True
        time.sleep(0.02)
    return False


def test_sigkilled_run_reaches_zero_current_by_the_board_watchdog(model, board, tmp_path):
    """A run killed with current on leaves it on (nothing of the dead process can zero it) until the board's
    watchdog, at the last kick + the timeout the driver configured, takes every output to 0 A.

    The stand-in's watchdog timer (a process of its own, as the board's counter) starts when the watchdog is
    armed: with it running from the start, a loaded machine that stalls the run for more than 20 ms trips the
    watchdog during start-up (as it must) and ends the run before it can be killed. So the run starts without the
    timer and the timer is started once the run is dead; nothing asserted then depends on the machine's load."""
    d, lib, ctl = board
    cal = _calibration(model, tmp_path / "cal.toml")
    out = tmp_path / "run"
    # a long soft start: the stand-in has no mechanism behind it, so the currents ramp up slowly and stay on
    argv = [sys.executable, "-m", "origami_haptics.cli.main", "run", "--backend", "s826", "--s826-lib", str(lib),
            "--calibration", str(cal), "--device-id", "lab-01", "--yes", "--duration", "120", "--soft-start", "60",
            "--max-gap", "100000", "--max-missed", "1000000000", "--out", str(out)]
    st = tmp_path / "board.state"
    env = _env(OHD_FAKE826_STATE=str(st))
    env.pop("OHD_FAKE826_TIMER", None)
    run = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert _wait(st.exists)
        assert _wait(lambda: ctl.fn("attach")(str(st).encode()) == 0)  # once the program has sized and filled it
        # the loop runs and drives current
        on = _wait(lambda: any(ctl.fn("output")(ch) != ZERO for ch in range(4)) or run.poll() is not None)
        assert on and run.poll() is None, run.communicate()
        os.kill(run.pid, signal.SIGKILL)
        run.wait()
    finally:
        run.kill()
        run.wait()
    before = [ctl.fn("output")(ch) for ch in range(4)]
    assert any(c != ZERO for c in before) and ctl.fn("safe_mode")() == 0  # current was on when the process died ...
    ctl.fn("timer")(1)
    try:
        # the board's timer runs on (armed as the run left it; safe-mode registers are write-protected again)
        assert ctl.lib.S826_SafeWrenWrite(0, 2) == 0 and ctl.lib.S826_WatchdogEnableWrite(0, 1) == 0
        assert _wait(lambda: ctl.fn("safe_mode")() == 1, 10.0)
    finally:
        ctl.fn("timer")(0)
        ctl.lib.S826_WatchdogEnableWrite(0, 0)  # disarmed: the timer process ends
        ctl.lib.S826_SafeWrenWrite(0, 1)
    after = [ctl.fn("output")(ch) for ch in range(4)]
    fired, due, kick = ctypes.c_longlong(), ctypes.c_longlong(), ctypes.c_longlong()
    ctl.fn("trip_times")(ctypes.byref(fired), ctypes.byref(due), ctypes.byref(kick))
    assert after == [ZERO] * 4  # ... and the board's watchdog took every output to 0 A
    # the board switched at the last kick + the timeout the driver configured (20 ms), not before
    unsigned = ctypes.c_uint
    config, timer0 = unsigned(), unsigned()
    ctl.fn("watchdog")(ctypes.byref(config), ctypes.byref(timer0))
    assert timer0.value * 20 == 20_000_000 and due.value - kick.value == 20_000_000 and fired.value >= due.value
    print(f"\nSIGKILL: last kick → safe mode {(fired.value - kick.value) / 1e6:.2f} ms (timeout 20 ms)")


def test_ohd_stop_works_from_the_first_prompt(model, board, tmp_path):
    d, lib, ctl = board
    cal = _calibration(model, tmp_path / "cal.toml")
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "origami_haptics.cli.main", "run", "--backend", "s826", "--s826-lib", str(lib),
            "--calibration", str(cal), "--device-id", "lab-01", "--duration", "60", "--out", str(out), "--json"]
    run = subprocess.Popen(argv, env=_env(OHD_FAKE826_STATE=str(tmp_path / "b2.state")), stdin=subprocess.PIPE,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert _wait(lambda: (out / "run.pid").exists())  # written before the first prompt
        time.sleep(0.5)  # it waits at the prompt (stdin open, nobody answers)
        stop = subprocess.run([sys.executable, "-m", "origami_haptics.cli.main", "stop", "--out", str(out)],
                              env=_env(), capture_output=True, text=True)
        assert stop.returncode == 0, stop.stderr
        stdout, stderr = run.communicate(timeout=60)
    finally:
        run.kill()
    assert run.returncode == 1 and "SIGTERM" in json.loads(stdout)["stop_reason"], (stdout, stderr)
    assert not (out / "run.pid").exists()


def test_ohd_stop_never_signals_a_process_that_reused_the_pid(tmp_path):
    """After a SIGKILL the stale run.pid used to make `ohd stop` SIGTERM whatever process got that id next."""
    from origami_haptics.cli.main import main

    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        out = tmp_path / "run"
        out.mkdir()
        stat = Path(f"/proc/{other.pid}/stat").read_text()
        # the stale file of an ohd run that had this pid (same id, another start time and command line)
        (out / "run.pid").write_text(json.dumps({"pid": other.pid, "start": "1", "cmdline": ["ohd", "run"]}))
        assert stat  # the unrelated process is alive
        assert main(["stop", "--out", str(out)]) == 1
        time.sleep(0.2)
        assert other.poll() is None  # not signalled
        assert not (out / "run.pid").exists()  # the stale file is gone
    finally:
        other.kill()
        other.wait()
