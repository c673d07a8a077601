"""Device API on the simulated backend: lifecycle, zero current at every exit, pose from encoders, watchdog."""

import math

import numpy as np
import pytest

import origami_haptics as oh
from origami_haptics.hardware import Device, DeviceStateError, SimulatedBackend, specifications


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
    cap = oh.force_capability(model, np.array(model.limits.neutral_pose)).row("combined")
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
