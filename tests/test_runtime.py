"""The real-time loop on the simulated backend: it runs, its statistics are consistent, every safety rule trips
into zero current. No assertion on timing: a loaded machine is slow, not wrong (figures are in benchmarks/)."""

import math
import threading

import numpy as np
import pytest

from origami_haptics.device.device import Device, SimulatedBackend
from origami_haptics.device.loop import RealTimeLoop


def _device(model, **kw):
    from origami_haptics.control.safety import SafetyLimits

    be = SimulatedBackend(model)
    # no wall-clock gap rule here (tests must not depend on timing); it has its own test with a simulated gap
    dev = Device(model, be, safety=kw.pop("safety", SafetyLimits(max_gap=float("inf"))), **kw).open()
    dev.home()
    dev.enable()
    return dev, be


def _hold(dev, t):
    dev.command_pose(dev.model.limits.neutral_pose)


def _loop(dev, tick, **kw):
    """A loop whose missed-deadline watchdog cannot fire on a slow or loaded machine (tests must not depend on
    timing); the watchdog itself is tested with a tick that is slow on purpose."""
    return RealTimeLoop(dev, tick, max_missed=10**9, **kw)


def test_a_two_second_run_lasts_two_seconds_of_wall_time_and_ends_at_zero_current(model):
    dev, be = _device(model)
    stats = _loop(dev, _hold).run(2.0)
    # --duration is wall time (it used to count ticks: a 10 s run took 26 s on a loaded machine)
    assert stats.stop_reason == "duration reached" and 0 < stats.ticks <= 2.0 * 1900 + 1 and stats.duration >= 2.0
    assert np.all(be.currents == 0) and be.log[-1][0] == "write_currents" and be.log[-1][1] == (0.0,) * 4
    assert 0 <= stats.jitter_p50 <= stats.jitter_p99 <= stats.jitter_max
    assert 0 <= stats.overruns <= stats.ticks and stats.rate > 0 and stats.max_compute > 0
    assert np.max(np.abs(dev.pose[:3] - np.array(model.limits.neutral_pose)[:3])) < 3e-4 or stats.ticks < 1900
    dev.close()


@pytest.mark.parametrize("fault", ["nan", "jump"])
def test_safety_rules_end_in_zero_current(model, fault):
    dev, be = _device(model)
    state = {"k": 0}

    def tick(d, t):
        state["k"] += 1
        if state["k"] == 50 and fault == "nan":
            d.command_wrench([0, 0, np.nan, 0])  # a NaN from the rendering
        d.command_wrench([0, 0, 1.0, 0])
        if state["k"] == 50 and fault == "jump":
            be.plant.state[0] += 0.5  # an encoder jump (29°) no motor can make in 0.5 ms

    stats = _loop(dev, tick).run(1.0)
    assert ("finite" in stats.stop_reason) if fault == "nan" else ("faster than the motor" in stats.stop_reason)
    assert np.all(be.currents == 0) and dev.state == "homed"
    dev.close()


def test_emergency_stop_from_another_thread(model):
    dev, be = _device(model)
    loop = _loop(dev, lambda d, t: d.command_wrench([0, 0, 1.0, 0]))
    threading.Timer(0.2, loop.stop).start()
    stats = loop.run(5.0)
    assert stats.stop_reason == "emergency stop" and stats.ticks < 5 * 1900
    assert np.all(be.currents == 0) and dev.state == "homed"
    dev.close()


def test_missed_deadlines_trip_the_watchdog(model):
    dev, be = _device(model)
    import time

    loop = RealTimeLoop(dev, lambda d, t: time.sleep(0.002), max_missed=5)  # every tick 4 periods too long
    stats = loop.run(1.0)
    assert "deadlines missed" in stats.stop_reason and np.all(be.currents == 0)
    dev.close()


def test_bad_loop_settings(model):
    dev, _ = _device(model)
    with pytest.raises(ValueError, match="rate"):
        RealTimeLoop(dev, _hold, rate=0.0)
    with pytest.raises(ValueError, match="duration"):
        RealTimeLoop(dev, _hold).run(float("nan"))
    dev.close()


def test_loop_log_reads_back(model, tmp_path):
    from origami_haptics.device.runlog import RunLogger, read_log

    dev, be = _device(model)
    with RunLogger(tmp_path / "log", RealTimeLoop.LOG_COLUMNS) as log:
        stats = _loop(dev, _hold, logger=log).run(0.5)
    dev.close()
    table = read_log(tmp_path / "log")
    assert table.num_rows == stats.ticks and log.dropped == 0
    t = table.column("t_s").to_numpy()
    assert np.all(np.diff(t) > 0)


_WRITER = """
import sys, time
from origami_haptics.device.runlog import RunLogger
log = RunLogger(sys.argv[1], ["t_s", "value"], flush_interval=0.1)
t0 = time.perf_counter()
print("started", flush=True)
while True:  # until killed
    t = time.perf_counter() - t0
    log.log((t, t * 2))
    time.sleep(0.001)
"""


def test_a_killed_run_leaves_a_readable_log(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    from origami_haptics.device.runlog import read_log

    folder = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(folder)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "started"
    for _ in range(600):  # until a few parts are written (a loaded machine is slow; no timing is asserted)
        if len(list(folder.glob("part-*.parquet"))) >= 4:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    table = read_log(folder)  # every complete part reads; no half-written file is picked up
    t = table.column("t_s").to_numpy()
    assert table.num_rows > 100 and np.all(np.diff(t) > 0)
    assert np.allclose(table.column("value").to_numpy(), 2 * t)
    # a torn temporary file (killed mid-write) is never picked up by the reader, nor by pandas
    (folder / ".part-999999.parquet.tmp").write_bytes(b"PAR1 torn")
    assert read_log(folder).num_rows == table.num_rows
    import pandas as pd

    assert len(pd.read_parquet(folder)) == table.num_rows


def test_unwritable_log_folder(tmp_path):
    from origami_haptics.device.runlog import LogError, RunLogger

    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(LogError, match="cannot be written"):
        RunLogger(blocker / "sub", ["t_s"])


def test_cli_run_and_replay(tmp_path, capsys):
    import json

    from origami_haptics.cli.main import main

    scene = tmp_path / "scene.toml"
    scene.write_text('[[objects]]\ntype = "plane"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\nstiffness = 500.0\n')
    track = tmp_path / "track.csv"
    ts = np.arange(0, 1.0, 1 / 80)
    track.write_text("t,x,y,z,qw,qx,qy,qz\n" + "\n".join(f"{t},0,0,{0.012 - 0.006 * min(t, 0.8) / 0.8},1,0,0,0" for t in ts) + "\n")
    code = main(["run", "--duration", "0.5", "--rate", "400", "--max-missed", "1000000000", "--max-gap", "1000",
                 "--scene", str(scene), "--tracker", str(track), "--out", str(tmp_path / "r"), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and 0 < data["ticks"] <= 201 and data["stop_reason"] == "duration reached", data
    assert main(["replay", str(tmp_path / "r" / "log"), "--output", str(tmp_path / "r.png")]) == 0
    assert (tmp_path / "r.png").stat().st_size > 10000
    assert main(["run", "--scene", str(scene), "--out", str(tmp_path / "x")]) == 1  # a scene needs a finger
    assert "needs a finger" in capsys.readouterr().err


@pytest.mark.parametrize("argv, words", [
    (["run", "--soft-start", "-1", "--duration", "0.1"], "soft_start must be a finite number"),
    (["run", "--rate", "0", "--duration", "0.1"], "loop rate must be a finite number > 0"),
    (["run", "--duration", "nan"], "--duration must be a finite number"),
])
def test_cli_run_bad_settings_are_messages_not_tracebacks(tmp_path, capsys, argv, words):
    from origami_haptics.cli.main import main

    assert main([*argv, "--out", str(tmp_path / "r")]) == 1
    assert words in capsys.readouterr().err


def test_ohd_stop_from_another_terminal_ends_the_run_at_zero_current(tmp_path):
    import json
    import subprocess
    import sys
    import time

    out = tmp_path / "r"
    run = subprocess.Popen([sys.executable, "-m", "origami_haptics.cli.main", "run", "--duration", "300", "--max-missed",
                            "1000000000", "--max-gap", "1000", "--out", str(out), "--json"], stdout=subprocess.PIPE,
                           text=True)
    try:
        for _ in range(1800):  # wait (up to 3 minutes: with a cold cache the run compiles first) for the loop
            if (out / "run.pid").exists():
                break
            time.sleep(0.1)
        stop = subprocess.run([sys.executable, "-m", "origami_haptics.cli.main", "stop", "--out", str(out)],
                              capture_output=True, text=True)
        assert stop.returncode == 0, stop.stderr
        stdout, _ = run.communicate(timeout=900)  # a hang guard, not a speed limit: a cold cache compiles first
    finally:
        run.kill()
    data = json.loads(stdout)
    assert "SIGTERM" in data["stop_reason"] and run.returncode == 1
    assert not (out / "run.pid").exists()
    from origami_haptics.cli.main import main

    assert main(["stop", "--out", str(out)]) == 1  # nothing running there any more


def test_run_log_result_reads_summarises_and_plots(tmp_path):
    """RunLog: the columns as logged, a summary in paper units computed from them, a figure; a table without t_s
    is refused by name."""
    from origami_haptics.device.runlog import LogError, RunLog, RunLogger

    cols = ["t_s", "x_m", "y_m", "z_m", "theta_rad", "i1_A", "i2_A", "i3_A", "i4_A", "compute_s"]
    rows = [(k / 1900, 1e-3 * k, 0.0, -0.02, 0.01, 0.05 * math.sin(k), -0.2 * (k == 7), 0.0, 0.0, 1e-4)
            for k in range(50)]
    with RunLogger(tmp_path / "log", cols) as log:
        for r in rows:
            log.log(r)
    run = RunLog.read(tmp_path / "log")
    assert run.records == 50 and list(run.columns) == cols
    d = run.to_dict()
    assert d["duration_s"] == pytest.approx(49 / 1900)
    assert d["max_abs_current_mA"] == pytest.approx(200.0)
    assert run.plot().axes[1].get_ylabel().startswith("current")
    with RunLogger(tmp_path / "other", ["time", "v"]) as log:
        log.log((0.0, 1.0))
    with pytest.raises(LogError, match="no t_s column"):
        RunLog.read(tmp_path / "other")
