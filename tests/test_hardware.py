"""Device API on the simulated backend: lifecycle, zero current at every exit, pose from encoders, watchdog."""

import math

import numpy as np
import pytest

import origami_haptics as oh
from origami_haptics.device.device import Device, DeviceStateError, SimulatedBackend, specifications


def test_lifecycle_and_pose_from_the_encoders(model):
    be = SimulatedBackend(model)
    with Device(model, be) as dev:
        with pytest.raises(DeviceStateError, match="enabled"):
            dev.command_pose(model.limits.neutral_pose)
        dev.home()
        dev.enable()
        target = np.array(model.limits.neutral_pose)
        for _ in range(1500):
            dev.command_pose(target)
            pose = dev.step()
        # the reported pose comes from the encoders through FK; one count is 2π/(512·57.4) rad of motor angle
        assert np.max(np.abs(pose[:3] - be.plant.pose[:3])) < 5e-5
        assert np.max(np.abs(pose[:3] - target[:3])) < 2e-4
    assert be.log[-2] == ("write_currents", (0.0, 0.0, 0.0, 0.0)) and be.log[-1] == ("close", ())
    assert dev.state == "closed"


def test_exceptions_end_in_zero_current(model):
    be = SimulatedBackend(model)
    with pytest.raises(RuntimeError, match="boom"):
        with Device(model, be) as dev:
            dev.home()
            dev.enable()
            dev.command_wrench([0, 0, 1.0, 0])
            for _ in range(20):
                dev.step()
            assert np.any(be.currents != 0)
            raise RuntimeError("boom")
    assert be.log[-2][0] == "write_currents" and all(c == 0 for c in be.log[-2][1])


def test_watchdog_zeroes_the_currents(model):
    be = SimulatedBackend(model, watchdog_ticks=5)
    dev = Device(model, be).open()
    dev.home()
    dev.enable()
    dev.command_wrench([0, 0, 1.5, 0])
    dev.step()
    assert np.any(be.currents != 0)
    for _ in range(10):  # the program stops feeding the watchdog
        be.tick()
    assert np.all(be.currents == 0) and be.watchdog_trips == 1
    dev.close()


def test_specifications_come_from_the_model(model):
    s = specifications(model)
    cap = oh.force_capability(model, np.array(model.limits.neutral_pose), friction=True).row("combined")
    assert s.max_normal_force == cap["F+z"] and s.loop_rate == model.controller.rate
    assert s.max_shear_force == pytest.approx(min(cap["F+x"], cap["F+y"]))
    assert s.max_torque == pytest.approx(cap["Mz+"])
    assert math.isfinite(s.max_stable_stiffness) and s.max_stable_stiffness > 0
    faster = oh.model_from_dict({"controller": {"rate": 4000.0}})
    assert specifications(faster).max_stable_stiffness > s.max_stable_stiffness  # shorter period, stiffer walls


def test_wrench_commands_are_clipped_to_the_specifications(model):
    dev = Device(model, SimulatedBackend(model)).open()
    dev.home()
    dev.enable()
    dev.command_wrench([0, 0, 50.0, 0])  # far beyond the device: clipped, then projected
    assert np.all(np.isfinite(dev._target))
    dev.close()


# --- homing, calibration files, soft start ------------------------------------------------------------------

def test_homing_sets_the_zero_whatever_the_counters_read_at_power_up(model):
    be = SimulatedBackend(model, power_up_counts=[123456, -98765, 17, -3])
    with Device(model, be) as dev:
        dev.home()
        dev.enable()
        for _ in range(400):
            dev.command_pose(model.limits.neutral_pose)
            pose = dev.step()
        assert np.max(np.abs(pose[:3] - be.plant.pose[:3])) < 5e-5  # the pose comes from the encoders


def test_homing_is_refused_when_the_device_moves(model):
    from origami_haptics.device.calibration import HomingError

    be = SimulatedBackend(model)
    dev = Device(model, be).open()
    be.plant.state[4:8] = 20.0  # someone is pushing the legs (rad/s at the gearhead output)
    with pytest.raises(HomingError, match=r"leg \d's encoder changed by \d+ counts"):
        dev.home()
    assert dev.state == "open"
    dev.close()


def test_calibration_file_round_trip_and_use(model, tmp_path):
    from origami_haptics.device.calibration import Calibration, load_calibration, save_calibration

    cal = Calibration.for_model(model, "lab-01", leg_offsets=(0.001, -0.002, 0.0, 0.0005), notes="fixture v2")
    p = save_calibration(cal, tmp_path / "cal.toml")
    back = load_calibration(p, model=model, device_id="lab-01")
    assert back == cal
    be = SimulatedBackend(model)
    with Device(model, be, calibration=back) as dev:
        dev.home()  # the fixture pose of the file, plus its leg offsets
        from origami_haptics.mechanism.fourbar import motor_angles

        want = motor_angles(model, oh.ik(model, np.array(cal.fixture_pose)) + np.array(cal.leg_offsets))
        assert np.allclose(dev.motor_angles_measured(), want, atol=1e-3)


@pytest.mark.parametrize("edit, words", [
    (lambda t: "not toml [[[", "not a valid TOML"),
    (lambda t: t.replace('device_id = "lab-01"\n', ""), "missing key 'device_id'"),
    (lambda t: t.replace("format = 1", "format = 7"), "format = 7"),
    (lambda t: t.replace("[calibration]", "[calibration]\ncolour = 3"), "unknown key"),
    (lambda t: t.replace("current_signs = [\n    1,", "current_signs = [\n    2,"), r"current_signs must be four values of \+1 or -1"),
    (lambda t: t.replace("current_signs = [", "current_signs = [1, "), "current_signs must be a list of 4"),
    (lambda t: t.replace("leg_offsets = [\n    0.0,", "leg_offsets = [\n    nan,"), "leg_offsets must be four finite numbers"),
    (lambda t: t.replace("dac_offsets = [\n    0.0,", "dac_offsets = [\n    3.0,"), "dac_offsets .* exceeds"),
    (lambda t: t.replace("fixture_pose = [\n    0.0,", 'fixture_pose = [\n    "a",'), "fixture_pose must be four finite"),
    (lambda t: t.replace('device_id = "lab-01"', "device_id = 12"), "device_id must be a non-empty string"),
])
def test_malformed_calibration_files(model, tmp_path, edit, words):
    from origami_haptics.device.calibration import Calibration, CalibrationError, load_calibration, save_calibration

    p = save_calibration(Calibration.for_model(model, "lab-01"), tmp_path / "cal.toml")
    p.write_text(edit(p.read_text()))
    with pytest.raises(CalibrationError, match=words):
        load_calibration(p, model=model)


def test_calibration_of_another_device_or_model(model, tmp_path):
    from origami_haptics.device.calibration import Calibration, CalibrationError, load_calibration, save_calibration

    p = save_calibration(Calibration.for_model(model, "lab-01"), tmp_path / "cal.toml")
    with pytest.raises(CalibrationError, match="device 'lab-01', not of 'lab-02'"):
        load_calibration(p, device_id="lab-02")
    other = oh.model_from_dict({"geometry": {"rod_length": 0.016}})
    with pytest.raises(CalibrationError, match="another model"):
        load_calibration(p, model=other)
    with pytest.raises(CalibrationError, match="another model"):
        Device(other, SimulatedBackend(other), calibration=load_calibration(p))
    far = save_calibration(Calibration.for_model(model, "lab-01", fixture_pose=(0.0, 0.0, 0.2, 0.0)), tmp_path / "far.toml")
    with pytest.raises(CalibrationError, match="fixture_pose is not reachable"):
        load_calibration(far, model=model)


def test_soft_start_ramps_the_currents_in(model):
    n = int(round(0.2 * model.controller.rate))
    runs = {}
    for soft in (0.0, 0.2):
        be = SimulatedBackend(model)
        dev = Device(model, be, soft_start=soft).open()
        dev.home()
        dev.enable()
        cur = []
        for _ in range(n + 50):
            dev.command_wrench([0, 0, 1.5, 0])  # a step in force
            dev.step()
            cur.append(np.max(np.abs(be.currents)))
        runs[soft] = np.array(cur)
        dev.close()
    limit = model.amplifier.current_limit
    ramp = np.arange(1, n + 1) / n
    # even without a soft start the first tick is no step: the target starts at the measured pose and is
    # rate-limited in task space (it used to be a step of more than half the current limit)
    assert runs[0.0][0] < 0.4 * limit and runs[0.0][n + 49] > 0.1 * limit
    lsb = 2 * model.daq.dac_range / 2**model.daq.dac_bits * model.amplifier.transconductance  # DAC quantisation
    assert np.all(runs[0.2][:n] <= ramp * limit + lsb)
    assert runs[0.2][n + 49] > 0.1 * limit  # and then the full command
    with pytest.raises(ValueError, match="soft_start"):
        Device(model, SimulatedBackend(model), soft_start=-1.0)


# --- the fused real-time kernels agree with the general path -------------------------------------------------

from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@given(st.tuples(st.floats(-12, 12), st.floats(-12, 12), st.floats(-40, -5), st.floats(-60, 60)))
def test_one_pose_motor_targets_match_the_batch_path(model, p):
    """Inside and far outside the allowed set (projection by clipping and by bisection)."""
    from origami_haptics.control.pipeline import PoseCommander

    pose = np.array([p[0] * 1e-3, p[1] * 1e-3, p[2] * 1e-3, math.radians(p[3])])
    pc = PoseCommander(model)
    fast = pc.motor_targets(pose)
    n_fast = pc.projected
    batch = pc.motor_targets(pose[None, :])[0]
    assert np.allclose(fast, batch, atol=1e-9)
    assert n_fast == pc.projected - n_fast  # both counted the projection the same way


def test_counts_to_pose_matches_fk(model):
    be = SimulatedBackend(model, power_up_counts=[5, -5, 1000, 0])
    dev = Device(model, be).open()
    dev.home()
    dev.enable()
    rng = np.random.default_rng(3)
    for _ in range(200):
        dev.command_pose(np.array(model.limits.neutral_pose) + rng.uniform(-1, 1, 4) * [3e-3, 3e-3, 3e-3, 0.3])
        for _ in range(5):
            pose = dev.step()
        q = oh.leg_angles(model, dev.last_angles)
        assert np.allclose(pose, oh.fk(model, q, guess=pose), atol=1e-9)
    dev.close()


def test_pose_fallback_starts_from_the_last_good_pose(model, monkeypatch):
    """When Newton fails, the fallback (polynomial FK nearest the last good pose) still reports the right pose."""
    import origami_haptics.mechanism.realtime as hw  # the pipeline senses through it

    be = SimulatedBackend(model)
    dev = Device(model, be).open()
    dev.home()
    dev.enable()
    target = np.array([0.003, -0.003, -0.022, 0.3])
    for _ in range(1500):
        dev.command_pose(target)
        dev.step()
    good = dev.pose.copy()
    real = hw.RT.counts_to_pose

    def newton_fails(*args):
        real(*args)
        return 0

    monkeypatch.setattr(hw.RT, "counts_to_pose", newton_fails)
    pose = dev.read_pose()
    assert np.allclose(pose, good, atol=1e-6)
    dev.close()
