"""Hardware drivers against stand-in vendor libraries compiled here from C (tests/standins): the Sensoray 826
backend's call sequence, channels, scaling, error codes and shutdown, and the trakSTAR tracker's configuration,
records and failures. The stand-ins have the vendors' function signatures, record every call and play back
encoder values and tracker samples."""

import ctypes
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import origami_haptics as oh
from origami_haptics.device.device import Device, make_backend
from origami_haptics.sim.plant import SimulatedPlant
from origami_haptics.device.loop import RealTimeLoop
from origami_haptics.device.s826 import DaqError, S826Backend
from origami_haptics.device.trackers import FingerInput, TrackerError, TrakStarTracker
from origami_haptics._util.vendor import VendorLibraryError

from .standins import Control, build


@pytest.fixture(scope="session")
def standin_paths(tmp_path_factory):
    return build(tmp_path_factory.mktemp("standins"))


class Fake826(Control):
    def __init__(self, path):
        super().__init__(path, "fake826")
        for n in ("dac", "output", "kicks", "counter_mode"):
            self.fn(n).restype = ctypes.c_uint

    def reset(self, boards=1):
        self.fn("reset")(boards)

    def set_counts(self, chan, value):
        self.fn("set_counts")(chan, int(value))

    def dac(self, chan, safemode=0):
        return self.fn("dac")(chan, safemode)

    def output(self, chan):
        """What the DAC puts out now (the safe-mode value once the watchdog has tripped)."""
        return self.fn("output")(chan)

    def watchdog(self):
        cfg, t0 = ctypes.c_uint(), ctypes.c_uint()
        enabled = self.fn("watchdog")(ctypes.byref(cfg), ctypes.byref(t0))
        return enabled, cfg.value, t0.value


@pytest.fixture
def fake826(standin_paths):
    f = Fake826(standin_paths["s826"])
    f.reset()
    return f


@pytest.fixture
def fakeatc(standin_paths):
    f = Control(standin_paths["atc3dg"], "fakeatc")
    f.fn("push").argtypes = [ctypes.c_double] * 8 + [ctypes.c_ushort, ctypes.c_ulong]
    f.fn("reset")(4)
    return f


from origami_haptics.control.safety import SafetyLimits  # noqa: E402

# the stand-in 826 has no mechanism behind it: its encoders stand still at full current, which the stall and
# tracking rules rightly stop; tests of the driver's call sequence relax those two (and the wall-clock gap rule)
STILL = SafetyLimits(stall_window=100.0, tracking_window=100.0, max_gap=float("inf"))


def _backend(model, standin_paths, **kw):
    return S826Backend(model, library=standin_paths["s826"], **kw)


ZERO = 0x8000  # DAC code of 0 V (±5 V span, 16 bit)


def _first(calls, pred, start=0):
    return next(i for i in range(start, len(calls)) if pred(calls[i].split()))


def _zeroes_all(calls, start):
    """Index after which every run-mode DAC of legs 1-4 has been written 0 A, looking from ``start``."""
    seen = set()
    for i in range(start, len(calls)):
        f, *a = calls[i].split()
        if f == "S826_DacDataWrite" and a[3] == "0":
            if int(a[2]) == ZERO:
                seen.add(a[1])
            else:
                seen.discard(a[1])
            if seen == {"0", "1", "2", "3"}:
                return i
    raise AssertionError("the DACs were not all zeroed")


# --- Sensoray 826 --------------------------------------------------------------------------------------------

def test_826_call_sequence_open_arm_zero_run_zero_close(model, standin_paths, fake826):
    be = _backend(model, standin_paths)
    with Device(model, be, soft_start=0.0, safety=STILL) as dev:
        dev.home()
        dev.enable()
        for _ in range(30):
            dev.command_wrench([0, 0, 1.0, 0])
            dev.step()
        assert any(fake826.dac(ch) != ZERO for ch in range(4))  # it did command current
    calls = fake826.calls()
    i_open = _first(calls, lambda c: c[0] == "S826_SystemOpen")
    i_safe = _first(calls, lambda c: c[0] == "S826_DacDataWrite" and c[-1] == "1")
    i_zero = _zeroes_all(calls, i_safe)
    i_home = _first(calls, lambda c: c[0] == "S826_CounterRead")
    i_arm = _first(calls, lambda c: c[0] == "S826_WatchdogEnableWrite" and c[2] == "1")
    i_status = _first(calls, lambda c: c[0] == "S826_SafeControlRead", i_arm)  # enable reads the watchdog status
    i_last_run = max(i for i, c in enumerate(calls) if c.startswith("S826_CounterRead"))
    i_zero2 = _zeroes_all(calls, i_last_run)
    i_disarm = _first(calls, lambda c: c[0] == "S826_WatchdogEnableWrite" and c[2] == "0")
    # open, safe-mode values 0 A, zero the DACs, home, arm the watchdog, check it, run, zero the DACs, disarm, close
    assert i_open < i_safe < i_zero < i_home < i_arm < i_status < i_last_run < i_zero2 < i_disarm < len(calls) - 1
    # kicked from arming on: no stretch of more than one tick's calls without a kick
    assert all(c.startswith("S826_WatchdogKick") for c in calls[i_arm + 2:i_arm + 3])
    assert calls[0] == "S826_SystemOpen" and not any(c.startswith("S826_DacDataWrite") for c in calls[:i_safe])
    # watchdog: safe mode on timer 0 (S826_WD_SEN), 20 ms at 50 MHz; the safe-mode DAC values are 0 A
    assert "S826_WatchdogConfigWrite 0 16 1000000 1 1 0 0" in calls
    assert all(fake826.dac(ch, 1) == ZERO for ch in range(4))
    # counters in quadrature x4 with a preload applied at start
    assert all(f"S826_CounterModeWrite 0 {ch} {(7 << 4) | (1 << 24)}" in calls for ch in range(4))
    # every DAC at 0 A after close, and the close came last
    assert all(fake826.dac(ch) == ZERO for ch in range(4)) and calls[-1] == "S826_SystemClose"
    # the watchdog was kicked every control tick
    n_ticks = sum(1 for c in calls if c.startswith("S826_SafeControlRead"))
    assert sum(1 for c in calls if c.startswith("S826_WatchdogKick")) >= n_ticks >= 30


def _decode(code, model, sign=1):
    """Current [A] a DAC code makes through the ±5 V DAC and the 0.1 A/V amplifier."""
    return sign * (code - ZERO) * model.daq.dac_range / ZERO * model.amplifier.transconductance


@given(st.lists(st.floats(-0.2, 0.2), min_size=4, max_size=4))
def test_826_current_scaling_and_limit(model, standin_paths, currents):
    f = Fake826(standin_paths["s826"])
    f.reset()
    be = _backend(model, standin_paths, current_signs=(1, -1, 1, 1))
    be.open()
    be.write_currents(np.array(currents))
    lsb = model.daq.dac_range / ZERO * model.amplifier.transconductance  # 15.3 µA
    for leg, c in enumerate(currents):
        want = float(np.clip(c, -0.1, 0.1))
        got = _decode(f.dac(model.daq.dac_channels[leg]), model, (1, -1, 1, 1)[leg])
        assert abs(got - want) <= 0.5 * lsb + 1e-12
        assert abs(be.currents[leg] - want) < 1e-15
    assert be.saturations == sum(abs(c) > 0.1 for c in currents)
    be.close()


def test_826_channels_follow_the_model(standin_paths, fake826):
    m = oh.model_from_dict({"daq": {"dac_channels": [4, 5, 6, 7], "counter_channels": [5, 4, 3, 2]}})
    be = _backend(m, standin_paths, encoder_signs=(1, 1, -1, 1))
    be.open()
    be.write_currents(np.array([0.01, 0.02, 0.03, 0.04]))
    assert [round(_decode(fake826.dac(ch), m), 4) for ch in (4, 5, 6, 7)] == [0.01, 0.02, 0.03, 0.04]
    assert all(fake826.dac(ch) == 0 for ch in range(4))  # channels 0-3 untouched (never written)
    for leg, (ch, v) in enumerate(zip((5, 4, 3, 2), (100, -7, 2**31 - 1, -(2**31)))):
        fake826.set_counts(ch, v)
    assert list(be.read_counts()) == [100, -7, -(2**31 - 1), -(2**31)]  # signed 32 bit, wiring sign
    be.close()


def test_826_drives_the_simulated_mechanism(model, standin_paths, fake826):
    """The driver in the loop with the plant behind the stand-in: DAC codes → currents → plant → counts. The
    device holds the neutral pose only if channels, scaling and signs are all right."""
    be = _backend(model, standin_paths, current_signs=(1, 1, -1, 1), encoder_signs=(1, 1, -1, 1))
    plant = SimulatedPlant(model)
    with Device(model, be, safety=SafetyLimits(max_gap=float("inf"))) as dev:
        dev.home()
        dev.enable()
        target = np.array(model.limits.neutral_pose)
        for _ in range(1500):
            dev.command_pose(target)
            pose = dev.step()
            cur = np.array([_decode(fake826.output(ch), model, s) for ch, s in zip(range(4), (1, 1, -1, 1))])
            plant.step(cur)
            counts = plant.encoder_counts() * np.array([1, 1, -1, 1])  # a leg wired the other way round
            for ch in range(4):
                fake826.set_counts(ch, counts[ch])
    assert np.max(np.abs(plant.pose[:3] - target[:3])) < 2e-4
    assert np.max(np.abs(pose[:3] - plant.pose[:3])) < 1e-4


def test_826_error_code_ends_in_zero_current(model, standin_paths, fake826):
    be = _backend(model, standin_paths)
    dev = Device(model, be, soft_start=0.0, safety=STILL).open()
    dev.home()
    dev.enable()
    fake826.fail("S826_DacDataWrite", -2, after=50)  # the 51st DAC write from now fails
    loop = RealTimeLoop(dev, lambda d, t: d.command_wrench([0, 0, 1.0, 0]), max_missed=10**9)
    stats = loop.run(1.0)
    assert "S826_DacDataWrite" in stats.stop_reason and "S826_ERR_VALUE" in stats.stop_reason
    assert all(fake826.dac(ch) == ZERO for ch in range(4))
    dev.close()
    assert fake826.calls()[-1] == "S826_SystemClose"


def test_826_when_nothing_can_be_written_the_watchdog_is_the_backstop(model, standin_paths, fake826):
    be = _backend(model, standin_paths)
    dev = Device(model, be, soft_start=0.0, safety=STILL).open()
    dev.home()
    dev.enable()
    for _ in range(5):
        dev.command_wrench([0, 0, 1.0, 0])
        dev.step()
    assert any(fake826.output(ch) != ZERO for ch in range(4))
    fake826.fail("S826_DacDataWrite", -5, sticky=True)  # the driver dies: no write gets through any more
    with pytest.raises(DaqError, match="S826_ERR_DRIVER"):
        dev.step()
    assert any(fake826.output(ch) != ZERO for ch in range(4))  # the outputs are stuck where they were ...
    fake826.fn("trip")()  # ... until the program stops kicking and the board's watchdog fires
    assert all(fake826.output(ch) == ZERO for ch in range(4))
    fake826.fail("S826_DacDataWrite", 0)
    dev.close()


def test_826_faults_stop_the_loop(model, standin_paths, fake826):
    for inject, words in ((lambda: fake826.fn("quaderr")(2), "quadrature error on counter 2"),
                          (lambda: fake826.fn("trip")(), "watchdog tripped")):
        fake826.reset()
        be = _backend(model, standin_paths)
        dev = Device(model, be, safety=STILL).open()
        dev.home()
        dev.enable()
        k = {"n": 0}

        def tick(d, t, inject=inject):
            k["n"] += 1
            if k["n"] == 20:
                inject()
            d.command_pose(model.limits.neutral_pose)

        loop = RealTimeLoop(dev, tick, max_missed=10**9)
        stats = loop.run(1.0)
        assert words in stats.stop_reason and np.all(be.currents == 0) and dev.state == "homed"
        assert all(fake826.dac(ch) == ZERO for ch in range(4))
        dev.close()


def test_826_open_failures(model, standin_paths, fake826):
    fake826.reset(boards=0b10)  # only board 1 present
    with pytest.raises(DaqError, match=r"no Sensoray 826 board number 0; boards found: \[1\]"):
        _backend(model, standin_paths).open()
    fake826.reset()
    fake826.fail("S826_SystemOpen", -9)
    with pytest.raises(DaqError, match="S826_ERR_DUPADDR"):
        _backend(model, standin_paths).open()
    fake826.reset()
    fake826.fail("S826_WatchdogConfigWrite", -3)  # arming (after homing) fails: the error, at 0 A
    be = _backend(model, standin_paths)
    be.open()
    with pytest.raises(DaqError, match="S826_WatchdogConfigWrite.*S826_ERR_NOTREADY"):
        be.arm()
    assert all(fake826.dac(ch) == ZERO for ch in range(4))
    be.close()
    assert fake826.calls()[-1] == "S826_SystemClose"  # the board is released


def test_826_close_never_disarms_when_zeroing_failed(model, standin_paths, fake826):
    """Rule 1: a DAC that could not be zeroed at close leaves the watchdog armed and the board in safe mode (0 A)."""
    be = _backend(model, standin_paths)
    with Device(model, be, soft_start=0.0, safety=STILL) as dev:
        dev.home()
        dev.enable()
        for _ in range(5):
            dev.command_wrench([0, 0, 1.0, 0])
            dev.step()
        assert any(fake826.output(ch) != ZERO for ch in range(4))
        fake826.fail("S826_DacDataWrite", -5, sticky=True)
        with pytest.raises(DaqError):
            dev.close()
    fake826.fail("S826_DacDataWrite", 0)
    calls = fake826.calls()
    assert not any(c.startswith("S826_WatchdogEnableWrite 0 0") for c in calls)  # never disarmed
    config, timer = ctypes.c_uint(), ctypes.c_uint()
    assert fake826.fn("watchdog")(ctypes.byref(config), ctypes.byref(timer)) == 1  # still armed
    assert all(fake826.output(ch) == ZERO for ch in range(4))  # safe mode forced: the outputs are at 0 A


def test_826_close_never_disarms_when_a_dac_reads_back_nonzero(model, standin_paths, fake826):
    """Rule 1, read back: every zero-write "succeeds" but one DAC's output stage is stuck at its last current; the
    read-back finds it, the watchdog stays armed and safe mode is forced (0 A)."""
    be = _backend(model, standin_paths)
    with Device(model, be, soft_start=0.0, safety=STILL) as dev:
        dev.home()
        dev.enable()
        for _ in range(5):
            dev.command_wrench([0, 0, 1.0, 0])
            dev.step()
        stuck = next(ch for ch in range(4) if fake826.dac(ch) != ZERO)
        fake826.fn("stick_dac")(stuck)
        with pytest.raises(DaqError, match="reads back"):
            dev.close()
    fake826.fn("stick_dac")(-1)
    calls = fake826.calls()
    assert any(c.startswith(f"S826_DacRead 0 {stuck}") for c in calls)
    assert not any(c.startswith("S826_WatchdogEnableWrite 0 0") for c in calls)  # never disarmed
    config, timer = ctypes.c_uint(), ctypes.c_uint()
    assert fake826.fn("watchdog")(ctypes.byref(config), ctypes.byref(timer)) == 1  # still armed
    assert fake826.dac(stuck) != ZERO  # the stuck run-mode setpoint ...
    assert all(fake826.output(ch) == ZERO for ch in range(4))  # ... but safe mode is forced: the outputs are at 0 A


def test_826_enable_reads_the_watchdog_status(model, standin_paths, fake826):
    """Rule 2: armed after homing; a watchdog that tripped before enable (a stalled prompt) refuses enable."""
    from origami_haptics.errors import WatchdogError

    be = _backend(model, standin_paths)
    dev = Device(model, be, safety=STILL).open()
    dev.home()
    assert be.armed and any(c.startswith("S826_WatchdogEnableWrite 0 1") for c in fake826.calls())
    fake826.fn("trip")()
    with pytest.raises(WatchdogError, match="tripped between homing and enable"):
        dev.enable()
    assert all(fake826.output(ch) == ZERO for ch in range(4))
    dev.close()


def test_826_bad_settings(model):
    with pytest.raises(ValueError, match="board"):
        S826Backend(model, board=16)
    with pytest.raises(ValueError, match="watchdog_timeout"):
        S826Backend(model, watchdog_timeout=0.0)
    with pytest.raises(ValueError, match="current_signs"):
        S826Backend(model, current_signs=(1, 1, 0, 1))
    with pytest.raises(ValueError, match="dac_range"):
        S826Backend(oh.model_from_dict({"daq": {"dac_range": 7.0}}))
    with pytest.raises(ValueError, match="unknown backend"):
        make_backend("usb", model)


def test_vendor_library_absent_names_what_to_install(model, standin_paths, tmp_path, monkeypatch):
    with pytest.raises(VendorLibraryError, match=r"Sensoray.*826.*SDK.*OHD_S826_LIB"):
        S826Backend(model, library=tmp_path / "lib826_64.so").open()
    monkeypatch.setenv("OHD_S826_LIB", str(tmp_path / "nothing.so"))
    with pytest.raises(VendorLibraryError, match="nothing.so"):
        S826Backend(model).open()
    with pytest.raises(VendorLibraryError, match="has no function S826_SystemOpen"):
        S826Backend(model, library=standin_paths["atc3dg"]).open()  # a library, but not the 826's
    with pytest.raises(VendorLibraryError, match=r"trakSTAR.*3D Guidance"):
        TrakStarTracker(library=tmp_path / "libATC3DG64.so").open()


# --- trakSTAR ------------------------------------------------------------------------------------------------

def _state(f):
    fmt, met, tx = ctypes.c_int(), ctypes.c_int(), ctypes.c_int()
    init = f.fn("state")(ctypes.byref(fmt), ctypes.byref(met), ctypes.byref(tx))
    return init, fmt.value, met.value, tx.value


def test_trakstar_configuration_records_and_close(standin_paths, fakeatc):
    tr = TrakStarTracker(sensor=1, library=standin_paths["atc3dg"])
    tr.open()
    assert _state(fakeatc) == (1, 28, 1, 0)  # initialised, DOUBLE_POSITION_QUATERNION_TIME_Q, metric, tx 0
    fakeatc.fn("push")(10.0, -20.0, 300.0, 2.0, 0.0, 0.0, 0.0, 1.25, 7, 0)  # mm, unnormalised quaternion
    s = tr.read(0.0)
    assert s.valid and s.t == 1.25 and s.quality == 7
    assert np.allclose(s.position, [0.010, -0.020, 0.300]) and np.allclose(s.quaternion, [1, 0, 0, 0])
    s2 = tr.read(0.01)  # nothing new measured: the same record again
    assert not s2.valid and "stale" in s2.reason
    fakeatc.fn("push")(0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.3, 0, 0x1000)
    s3 = tr.read(0.02)
    assert not s3.valid and "out of the motion box" in s3.reason
    fakeatc.fail("GetAsynchronousRecord", int(np.int32(np.uint32(0x80000009))))
    s4 = tr.read(0.03)
    assert not s4.valid and "stand-in error 9" in s4.reason
    tr.close()
    calls = fakeatc.calls()
    assert calls[0] == "InitializeBIRDSystem" and calls[-1] == "CloseBIRDSystem"
    assert "SetSensorParameter 1 0 4" in calls and calls[-2] == "SetSystemParameter 0 2"
    assert _state(fakeatc)[3] == -1  # transmitter switched off


def test_trakstar_open_failures(standin_paths, fakeatc):
    fakeatc.fail("InitializeBIRDSystem", int(np.int32(np.uint32(0x8000000E))))
    with pytest.raises(TrackerError, match="InitializeBIRDSystem failed: stand-in error 14"):
        TrakStarTracker(library=standin_paths["atc3dg"]).open()
    assert fakeatc.calls()[-1] == "CloseBIRDSystem"
    with pytest.raises(TrackerError, match="sensor 5 does not exist: the system has 4"):
        TrakStarTracker(sensor=5, library=standin_paths["atc3dg"]).open()
    with pytest.raises(ValueError, match="rate"):
        TrakStarTracker(rate=1000.0)


def test_a_tracker_that_stops_answering_fades_the_force_out_and_back_in(standin_paths, fakeatc):
    tr = TrakStarTracker(library=standin_paths["atc3dg"])
    tr.open()
    finger = FingerInput(tr, hold=0.05, fade=0.1)
    rate, dt_track = 1900.0, 1 / 100
    gains, t_push = [], 0.0
    for k in range(int(1.0 * rate)):
        now = k / rate
        answering = now < 0.3 or now > 0.6
        if answering and now >= t_push:
            fakeatc.fn("push")(0.0, 0.0, 10.0, 1.0, 0.0, 0.0, 0.0, now, 0, 0)
            t_push += dt_track
        gains.append(finger.update(now))
    g = np.array(gains)
    t = np.arange(len(g)) / rate
    assert np.all(np.abs(np.diff(g)) <= 1 / (0.1 * rate) + 1e-12)  # never a step: at most the fade rate
    assert np.all(g[(t > 0.15) & (t < 0.3)] == 1.0)
    assert np.all(g[(t > 0.3) & (t < 0.3 + 0.035)] == 1.0)  # held through a short gap (last sample ≥ 0.29 s)
    assert np.all(g[(t > 0.3 + 0.05 + 0.1 + 0.02) & (t < 0.6)] == 0.0)  # lost: faded to zero
    assert np.all(g[t > 0.6 + 0.1 + 0.02] == 1.0)
    assert finger.dropouts == 1  # one loss; the 10 ms between samples are not dropouts
    tr.close()


def test_replay_tracker_reports_gaps_as_dropouts(tmp_path):
    from origami_haptics.device.trackers import ReplayTracker

    p = tmp_path / "rec.csv"
    ts = [*np.arange(0, 0.5, 0.01), *np.arange(0.8, 1.0, 0.01)]
    p.write_text("t,x,y,z,qw,qx,qy,qz\n" + "\n".join(f"{t:.3f},0,0,0.01,1,0,0,0" for t in ts) + "\n")
    r = ReplayTracker(p, max_gap=0.05)
    assert r.read(0.2).valid and r.read(0.52).valid
    s = r.read(0.65)
    assert not s.valid and re.search(r"dropout: no sample for 0\.1[0-9]* s", s.reason)
    assert r.read(0.85).valid and not r.read(2.0).valid and "end of recording" in r.read(2.0).reason
    bad = tmp_path / "bad.csv"
    bad.write_text("0,0,0,0,1,0,0,0\n0.1,0,0,0,1,0,0,0\n0.1,0,0,0,1,0,0,0\n")
    with pytest.raises(ValueError, match="row 3: repeated time stamp"):
        ReplayTracker(bad)


def test_cli_calibrate_and_run_on_the_826(model, standin_paths, fake826, fakeatc, tmp_path, capsys):
    import json

    from origami_haptics.cli.main import main

    cal = tmp_path / "cal.toml"
    hw = ["--backend", "s826", "--s826-lib", str(standin_paths["s826"]), "--device-id", "lab-01", "--yes"]
    assert main(["calibrate", *hw, "--out", str(cal), "--settle", "0.05"]) == 0
    assert "s826 board 0" in cal.read_text()  # the hardware it was homed on is noted
    scene = tmp_path / "scene.toml"
    scene.write_text('[[objects]]\ntype = "plane"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\nstiffness = 500.0\n')
    capsys.readouterr()
    code = main(["run", *hw, "--calibration", str(cal), "--duration", "0.3", "--max-missed", "1000000000", "--max-gap", "1000",
                 "--scene", str(scene), "--tracker", "trakstar", "--trakstar-lib", str(standin_paths["atc3dg"]),
                 "--out", str(tmp_path / "r"), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["stop_reason"] == "duration reached" and data["identity"].startswith("s826 board 0")
    assert fake826.calls()[-1] == "S826_SystemClose" and all(fake826.dac(ch) == ZERO for ch in range(4))
    assert fakeatc.calls()[-1] == "CloseBIRDSystem"
    assert main(["run", *hw[:-3], "--device-id", "lab-02", "--calibration", str(cal), "--duration", "0.1"]) == 1
    assert "not of 'lab-02'" in capsys.readouterr().err
