"""The real-time loop on the simulated backend: it runs, its statistics are consistent, every safety rule trips
into zero current. No assertion on timing: a loaded machine is slow, not wrong (figures are in benchmarks/)."""

import threading

import numpy as np
import pytest

from origami_haptics.hardware import Device, SimulatedBackend
from origami_haptics.runtime import RealTimeLoop


def _device(model):
    be = SimulatedBackend(model)
    dev = Device(model, be).open()
    dev.home()
    dev.enable()
    return dev, be


def _hold(dev, t):
    dev.command_pose(dev.model.limits.neutral_pose)


def test_a_ten_second_run_at_1900_hz(model):
    dev, be = _device(model)
    stats = RealTimeLoop(dev, _hold).run(10.0)
    assert stats.stop_reason == "duration reached" and stats.ticks == 19000
    assert 0 <= stats.jitter_p50 <= stats.jitter_p99 <= stats.jitter_max
    assert 0 <= stats.overruns <= stats.ticks and stats.rate > 0 and stats.max_compute > 0
    assert np.max(np.abs(dev.pose[:3] - np.array(model.limits.neutral_pose)[:3])) < 3e-4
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
            be.plant.state[0] += 0.5  # an encoder jump no motor can make in 0.5 ms

    stats = RealTimeLoop(dev, tick).run(1.0)
    assert ("finite" in stats.stop_reason) if fault == "nan" else ("encoder jump" in stats.stop_reason)
    assert np.all(be.currents == 0) and dev.state == "homed"
    dev.close()


def test_emergency_stop_from_another_thread(model):
    dev, be = _device(model)
    loop = RealTimeLoop(dev, lambda d, t: d.command_wrench([0, 0, 1.0, 0]))
    threading.Timer(0.2, loop.stop).start()
    stats = loop.run(5.0)
    assert stats.stop_reason == "emergency stop" and stats.ticks < 5 * 1900
    assert np.all(be.currents == 0) and dev.state == "homed"
    dev.close()


def test_missed_deadlines_trip_the_watchdog(model):
    dev, be = _device(model)
    import time

    loop = RealTimeLoop(dev, lambda d, t: time.sleep(0.002))  # every tick 4 periods too long
    loop.supervisor.max_missed = 5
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
