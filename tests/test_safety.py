"""Fault injection on the simulated backend: every supervisor rule trips on the fault it is for, decides on the
CANDIDATE currents (nothing computed from a bad reading is ever written), and ends at zero current within its stated
time. Times are pipeline (simulated) time: no assertion depends on the machine's speed."""

import math

import numpy as np
import pytest

from origami_haptics.control.safety import Rule, SafetyLimits
from origami_haptics.sim import simulated_pipeline

MS = 1e-3


def _pressing(model, **kw):
    """A pipeline pressing 1 N on the finger, settled (after the soft start)."""
    pipe = simulated_pipeline(model, None, **kw)
    pipe.command_wrench([0.0, 0.0, 1.0, 0.0])
    for _ in range(int(0.8 * pipe.rate)):
        r = pipe.step()
        assert r.fault is None, r.fault
    return pipe


def _run_until_fault(pipe, n, before=None):
    """Step up to n ticks; return (ticks until the fault, the writes the backend got from the fault on)."""
    for k in range(1, n + 1):
        if before is not None:
            before(k)
        r = pipe.step()
        if r.fault is not None:
            return k, r
    return None, r


def _writes_since(be, n):
    return [c for c in list(be.log)[-n:] if c[0] == "write_currents"]


def test_frozen_encoder_with_a_press_trips_within_20_ms(model):
    pipe = _pressing(model)
    be = pipe.backend
    frozen = be.read_counts()[0]
    true0 = be.plant.pose

    def freeze(c):
        c = c.copy()
        c[0] = frozen
        return c

    be.count_fault = freeze
    # a disturbance that a frozen leg 1 cannot see: the finger pushes a little harder
    pipe.command_wrench([0.0, 0.0, 1.4, 0.0])
    k, r = _run_until_fault(pipe, int(0.2 * pipe.rate))
    assert k is not None and k * pipe.period <= 20 * MS, (k, r.fault)
    assert pipe.supervisor.rule in (Rule.STALL, Rule.TRACKING, Rule.SPEED)
    assert np.all(be.currents == 0) and np.all(r.currents == 0)
    # the mechanism was not driven away: the true tactor stayed within 2 mm
    assert np.max(np.abs(be.plant.pose[:3] - true0[:3])) < 2e-3


def test_lost_counts_under_the_old_jump_limit_trip_at_once(model):
    """60 losses of 200 counts each used to drift the tactor 23 mm: the first loss is faster than any motor."""
    pipe = _pressing(model)
    be = pipe.backend
    lost = np.zeros(4, dtype=np.int64)

    def drop(c):
        return c - lost

    be.count_fault = drop

    def lose(k):
        if k % 20 == 0:
            lost[1] += 200

    k, r = _run_until_fault(pipe, 60 * 20 + 10, before=lose)
    assert k == 20 and pipe.supervisor.rule == Rule.SPEED  # the tick of the first loss
    assert np.all(r.currents == 0)
    # the candidate computed from the bad reading never reached the backend: the last write is zero
    assert _writes_since(be, 3)[-1][1] == (0.0,) * 4


def test_flipped_encoder_sign_trips_within_20_ms(model):
    pipe = _pressing(model)
    be = pipe.backend
    c0 = be.read_counts()[2]

    def flip(c):
        c = c.copy()
        c[2] = 2 * c0 - c[2]  # leg 3 counts the other way from here
        return c

    be.count_fault = flip
    pipe.command_wrench([0.0, 0.0, 0.5, 0.0])  # a change of command: leg 3 has to move, and runs away
    true0 = be.plant.pose
    k, r = _run_until_fault(pipe, int(0.2 * pipe.rate))
    assert k is not None and k * pipe.period <= 20 * MS, (k, r.fault)
    assert np.all(r.currents == 0)
    assert np.max(np.abs(be.plant.pose[:3] - true0[:3])) < 2e-3


def test_encoder_jump_is_caught_before_the_write(model):
    """Rule 4: the tick that reads a jump writes zero, not a current computed from it."""
    pipe = _pressing(model)
    be = pipe.backend
    be.plant.state[0] += 0.5  # 29° in one tick
    r = pipe.step()
    assert r.fault is not None and pipe.supervisor.rule == Rule.SPEED
    assert _writes_since(be, 3)[-1][1] == (0.0,) * 4  # this very tick: zero, no 0.1 A from the bad reading
    for _ in range(20):
        assert np.all(pipe.step().currents == 0)  # latched


def test_a_gap_in_time_trips_on_the_next_tick_before_the_write(model):
    pipe = _pressing(model, safety=SafetyLimits(max_gap=5 * MS))
    t = pipe.t
    r = pipe.step(t=t + pipe.period)
    assert r.fault is None
    r = pipe.step(t=t + pipe.period + 0.012)  # the loop was starved for 12 ms
    assert pipe.supervisor.rule == Rule.GAP and "12.0 ms" in r.fault
    assert np.all(r.currents == 0) and _writes_since(pipe.backend, 3)[-1][1] == (0.0,) * 4


def test_pose_leaving_the_box_margin_trips(model):
    pipe = _pressing(model)
    be = pipe.backend
    off = np.zeros(4, dtype=np.int64)
    be.count_fault = lambda c: c + off
    k = None
    for i in range(1, 400):  # a slow encoder drift (2 counts a tick on every leg, under the speed rule)
        off += 2
        r = pipe.step()
        if r.fault is not None:
            k = i
            break
    assert k is not None and pipe.supervisor.rule in (Rule.BOX, Rule.TRACKING, Rule.STALL)
    assert np.all(r.currents == 0)


def test_command_heartbeat_fades_a_stale_command_to_zero_force(model):
    pipe = _pressing(model)
    pipe.command_wrench([0.0, 0.0, 1.0, 0.0], lifetime=0.02)
    for _ in range(int(0.02 * pipe.rate)):
        r = pipe.step()
    assert r.wrench_command[2] == pytest.approx(1.0)
    n_fade = int(math.ceil(pipe.fade * pipe.rate)) + 2
    cmd = [pipe.step().wrench_command[2] for _ in range(n_fade)]
    assert cmd[-1] == 0.0 and np.all(np.diff(cmd) <= 1e-12)  # a fade, not a step, down to zero force


def test_simulated_backend_log_is_bounded(model):
    from origami_haptics.sim.backend import LOG_CAPACITY

    pipe = simulated_pipeline(model, None)
    for _ in range(2 * LOG_CAPACITY):
        pipe.step()
    assert len(pipe.backend.log) == LOG_CAPACITY


def test_supervisor_settings_are_checked():
    with pytest.raises(ValueError, match="max_gap"):
        SafetyLimits(max_gap=0.0)
    with pytest.raises(ValueError, match="stall_counts"):
        SafetyLimits(stall_counts=0)
    with pytest.raises(ValueError, match="tracking_error"):
        SafetyLimits(tracking_error=(1, 1, 1))


# --- the loop: wall-clock watchdog, every exit at zero current, log failures -----------------------------------


def _device(model, **kw):
    from origami_haptics.device.device import Device
    from origami_haptics.sim.backend import SimulatedBackend

    neutral = np.array(model.limits.neutral_pose)
    be = SimulatedBackend(model, start_pose=neutral, fingerpad_rest=neutral)
    dev = Device(model, be, soft_start=0.0, **kw).open()
    dev.home(neutral)
    dev.enable()
    return dev, be


def test_a_blocking_callback_trips_the_wall_clock_gap_rule_before_the_next_write(model):
    """Rule 5: a 50 ms block used to keep the current on for 1.12 s. Now the first tick after it writes zero."""
    import time

    from origami_haptics.device.loop import RealTimeLoop

    dev, be = _device(model, safety=SafetyLimits(max_gap=0.25))  # generous: a loaded test machine stalls
    state = {"k": 0, "writes_before": None}

    def source(p, t):
        state["k"] += 1
        p.command_wrench([0.0, 0.0, 1.0, 0.0])
        if state["k"] == 200:
            state["writes_before"] = sum(1 for c in be.log if c[0] == "write_currents")
            time.sleep(0.6)  # the application blocks
        return None

    stats = RealTimeLoop(dev, source, max_missed=10**9).run(5.0)
    assert dev.supervisor.rule == Rule.GAP and "since the last write" in stats.stop_reason
    # the write right after the block is already zero (the check runs on the candidate), and no tick follows
    assert stats.max_gap >= 0.6 and state["k"] == 200
    assert np.all(be.currents == 0) and be.log[-1] == ("write_currents", (0.0,) * 4)
    dev.close()


@pytest.mark.parametrize("how", ["duration", "stop", "exception", "sigterm"])
def test_every_exit_of_the_loop_is_at_zero_current(model, how):
    """Rule 6: 'duration reached' used to return with the last current on and nobody kicking the watchdog."""
    import os
    import signal
    import threading

    from origami_haptics.device.loop import RealTimeLoop

    dev, be = _device(model, safety=SafetyLimits(max_gap=math.inf))
    k = {"n": 0}

    def source(p, t):
        k["n"] += 1
        p.command_wrench([0.0, 0.0, 1.5, 0.0])
        if k["n"] == 300:
            if how == "stop":
                loop.stop("operator stop")
            elif how == "exception":
                raise KeyboardInterrupt  # not an Exception: goes past the tick's handler
            elif how == "sigterm":
                os.kill(os.getpid(), signal.SIGTERM)
        return None

    loop = RealTimeLoop(dev, source, max_missed=10**9, clock="sim", handle_signals=True)
    stats = loop.run(0.5 if how == "duration" else 5.0)
    assert max(abs(c) for w in list(be.log)[-400:-2] if w[0] == "write_currents" for c in w[1]) > 0.001
    assert np.all(be.currents == 0) and be.log[-1] == ("write_currents", (0.0,) * 4), stats.stop_reason
    assert {"duration": "duration reached", "stop": "operator stop", "exception": "interrupted",
            "sigterm": "SIGTERM"}[how] in stats.stop_reason
    assert threading.current_thread() is threading.main_thread()
    dev.close()


@pytest.mark.parametrize("fault", ["folder deleted", "disk full"])
def test_a_failing_log_stops_the_run_safely_with_statistics(model, tmp_path, fault):
    """Rule 9: the writer used to die silently while the run drove on unlogged."""
    import shutil

    from origami_haptics.device.loop import RealTimeLoop
    from origami_haptics.device.runlog import RunLogger

    dev, be = _device(model, safety=SafetyLimits(max_gap=math.inf))
    log = RunLogger(tmp_path / "log", RealTimeLoop.LOG_COLUMNS, flush_interval=0.01)
    if fault == "disk full":
        import pyarrow.parquet as pq

        real = pq.write_table

        def full(*a, **kw):
            raise OSError(28, "No space left on device")

        pq.write_table = full
    k = {"n": 0}

    def source(p, t):
        k["n"] += 1
        if k["n"] == 100 and fault == "folder deleted":  # moved away first: atomic, whatever the writer is doing
            (tmp_path / "log").rename(tmp_path / "gone")
            shutil.rmtree(tmp_path / "gone", ignore_errors=True)
        p.command_wrench([0.0, 0.0, 1.0, 0.0])

    try:
        stats = RealTimeLoop(dev, source, logger=log, max_missed=10**9).run(30.0)
    finally:
        if fault == "disk full":
            pq.write_table = real
    assert "log writer failed" in stats.stop_reason and stats.ticks > 0 and stats.rate > 0
    assert np.all(be.currents == 0)
    with pytest.raises(OSError):
        log.close()
    dev.close()


def test_torn_temporaries_are_skipped_and_damaged_parts_named(tmp_path):
    import pandas as pd

    from origami_haptics.device.runlog import LogError, RunLogger, read_log

    folder = tmp_path / "log"
    with RunLogger(folder, ["t_s", "v"], flush_interval=0.01) as log:
        for i in range(50):
            log.log((i * 0.001, float(i)))
    assert not list(folder.glob(".*"))  # no temporary left behind
    (folder / ".part-000099.parquet.tmp").write_bytes(b"PAR1 torn")  # killed mid-write
    assert len(pd.read_parquet(folder)) == 50  # pyarrow skips the dot-named temporary
    (folder / "part-000098.parquet").write_bytes(b"PAR1 not parquet")  # a damaged part
    with pytest.raises(LogError, match="part-000098"):
        read_log(folder)
    with pytest.warns(UserWarning, match="part-000098.*skipped"):
        assert read_log(folder, skip_damaged=True).num_rows == 50


def test_process_log_writer_reports_a_deleted_folder_and_the_loop_stops(model, tmp_path):
    """The default writer of ohd run (a child process fed through shared memory) reports its failure too."""
    import shutil

    from origami_haptics.device.loop import RealTimeLoop
    from origami_haptics.device.runlog import LogError, read_log
    from origami_haptics.device.runlog_process import ProcessRunLogger

    with ProcessRunLogger(tmp_path / "ok", ["t_s", "v"], flush_interval=0.01) as log:
        for i in range(500):
            log.log((i * 1e-3, float(i)))
    assert read_log(tmp_path / "ok").num_rows == 500 == log.written

    dev, be = _device(model, safety=SafetyLimits(max_gap=math.inf))
    log = ProcessRunLogger(tmp_path / "log", RealTimeLoop.LOG_COLUMNS, flush_interval=0.01)
    k = {"n": 0}

    def source(p, t):
        k["n"] += 1
        if k["n"] == 50:
            (tmp_path / "log").rename(tmp_path / "gone")
            shutil.rmtree(tmp_path / "gone", ignore_errors=True)
        p.command_wrench([0.0, 0.0, 1.0, 0.0])

    stats = RealTimeLoop(dev, source, logger=log, max_missed=10**9).run(60.0)
    assert "log writer failed" in stats.stop_reason and np.all(be.currents == 0)
    with pytest.raises(LogError, match="failed"):
        log.close()
    dev.close()


def test_start_up_moves_from_the_measured_pose_at_the_task_space_rate_limit(model):
    """Rule 8: from the fixture (−31 mm) to the neutral pose the tactor used to jump 13.5 mm in 36 ms and ring."""
    from origami_haptics.device.device import Device
    from origami_haptics.sim.backend import SimulatedBackend

    neutral = np.array(model.limits.neutral_pose)
    be = SimulatedBackend(model, fingerpad_rest=neutral)  # powered up in the fixture, at the home pose
    dev = Device(model, be, soft_start=0.0).open()
    dev.home()
    dev.enable()
    dev.command_wrench([0.0, 0.0, 0.0, 0.0])
    first = dev.step(record=True)
    vmax = 0.05  # [m/s] the default translation limit
    assert abs(first.pose_target[2] - first.pose_measured[2]) <= vmax * dev.period + 1e-12  # starts where it IS
    z = [be.plant.pose[2]]
    for _ in range(int(0.8 * dev.rate)):
        r = dev.step(record=True)
        assert r.fault is None, r.fault
        z.append(be.plant.pose[2])
    z = np.array(z)
    n10 = 10
    speed = np.max(np.abs(z[n10:] - z[:-n10])) / (n10 * dev.period)
    assert speed < 1.5 * vmax  # (the old start: 0.375 m/s)
    assert np.max(z) - neutral[2] < 0.3e-3 and abs(z[-1] - neutral[2]) < 0.2e-3  # no overshoot, no ringing
    dev.close()


def test_the_loop_really_shortens_the_switch_interval(model):
    """The interval used to be 'set' to its own old value (a no-op)."""
    import sys

    from origami_haptics.device.loop import RealTimeLoop

    dev, be = _device(model, safety=SafetyLimits(max_gap=math.inf))
    seen = []
    before = sys.getswitchinterval()
    RealTimeLoop(dev, lambda p, t: seen.append(sys.getswitchinterval()), clock="sim").run(0.01)
    assert seen and max(seen) <= 5e-4 < before and sys.getswitchinterval() == before
    dev.close()


def _stall_trace(model, speeds):
    """Feed the supervisor one leg at full negative current whose motor turns at ``speeds`` [rad/s] tick by tick;
    return the reason it gives (None when it lets the currents through)."""
    from origami_haptics.control.safety import SafetySupervisor

    sup = SafetySupervisor(model, [-1.0] * 4, [1.0] * 4, SafetyLimits(max_gap=math.inf))
    pose = np.array(model.limits.neutral_pose)
    cand = np.array([-model.amplifier.current_limit, 0.0, 0.0, 0.0])
    angles = np.full(4, 1.0)
    for k, w in enumerate(speeds):
        angles[0] += w * sup.period
        r = sup.check(k * sup.period, angles.copy(), pose, pose, cand, None)
        if r is not None:
            return r
    return None


def test_braking_at_full_current_is_not_a_flipped_sign(model):
    # regression: a motor braking a fast move has full current against its speed while it slows down; the old rule
    # called that a flipped sign (ohd run at 400 Hz tripped on it). It slows down, so it must pass.
    n = int(0.03 * model.controller.rate)
    w0 = 3.0  # rad/s at the gearhead output, toward +, braked by −0.1 A
    assert _stall_trace(model, np.linspace(w0, 0.0, n)) is None


def test_accelerating_against_the_current_is_a_flipped_sign(model):
    # the same current, but the motor speeds up the wrong way (what a flipped encoder or motor sign gives)
    n = int(0.03 * model.controller.rate)
    r = _stall_trace(model, np.linspace(0.2, 3.0, n))
    assert r is not None and "against" in r


def _tracking_trace(model, offsets, ramping=False):
    """Feed the supervisor a still device (no saturation, no speed) whose measured pose is ``offsets`` [m, rad]
    away from its target tick by tick; return the tick (1-based) it trips at and its reason, or (None, None)."""
    from origami_haptics.control.safety import SafetySupervisor

    lim = SafetyLimits(max_gap=math.inf)
    sup = SafetySupervisor(model, [-1.0] * 4, [1.0] * 4, lim)
    target = np.array(model.limits.neutral_pose)
    angles, cand = np.full(4, 1.0), np.zeros(4)
    for k, off in enumerate(offsets, start=1):
        r = sup.check(k * sup.period, angles, target + off, target, cand, None, ramping=ramping)
        if r is not None:
            return k, r
    return None, None


def test_tracking_error_rule_alone_trips_after_its_window(model):
    # the tracking rule in isolation: 4 mm off in y (limit 3 mm) for longer than the 10 ms window, nothing else wrong
    n_win = int(math.ceil(SafetyLimits().tracking_window * model.controller.rate))
    k, r = _tracking_trace(model, [np.array([0.0, 0.004, 0.0, 0.0])] * (3 * n_win))
    assert k == n_win and "off its target" in r and "along y" in r, (k, r)
    # just inside the bound, or off for less than the window (then back), it lets the currents through
    assert _tracking_trace(model, [np.array([0.0, 0.0029, 0.0, 0.0])] * (3 * n_win)) == (None, None)
    brief = [np.array([0.0, 0.004, 0.0, 0.0])] * (n_win - 1) + [np.zeros(4)] * n_win
    assert _tracking_trace(model, brief * 3) == (None, None)
    # and it waits during the soft start
    assert _tracking_trace(model, [np.array([0.0, 0.004, 0.0, 0.0])] * (3 * n_win), ramping=True) == (None, None)
