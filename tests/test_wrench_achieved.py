"""Issue 26 (left over): the tick record's achieved wrench is the pad's one-sided skin model, so a device homed in its
fixture, retracted 10 mm below neutral at the home pose, reads zero and not the −15.8 N of a two-sided spring."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_haptics.control.haptic import HapticPipeline
from origami_haptics.model.params import default_model
from origami_haptics.sim import SimulatedBackend, simulated_pipeline


@pytest.fixture(scope="module")
def model():
    return default_model()


def test_a_device_homed_at_the_home_pose_reads_no_wrench(model):
    home = np.array(model.limits.home_pose)
    assert home[2] < model.limits.neutral_pose[2] - 5e-3  # the home pose is retracted, well below the pad's rest
    be = SimulatedBackend(model, start_pose=home)
    pipe = HapticPipeline(model, None, be)
    pipe.open()
    pipe.home(home, settle=5.0 / pipe.rate)
    rec = pipe.snapshot()
    assert np.allclose(rec.pose_measured, home, atol=1e-5)
    assert np.array_equal(rec.wrench_achieved, np.zeros(4))  # a two-sided spring read k·(−10 mm) = −15.8 N here


def test_a_pressed_pad_reads_its_spring(model):
    pipe = simulated_pipeline(model, None)
    pipe.command_wrench([0.2, -0.1, 0.6, 1e-3])
    for _ in range(600):
        rec = pipe.step()
    d = rec.pose_measured - np.array(model.limits.neutral_pose)
    assert d[2] > 1e-4  # pressed in
    fp = model.fingerpad
    k = np.array([fp.stiffness] * 3 + [fp.torsional_stiffness])
    assert np.allclose(rec.wrench_achieved, k * np.array([d[0], d[1], d[2], math.remainder(d[3], 2 * math.pi)]),
                       rtol=1e-12, atol=0.0)
    assert 0.3 < rec.wrench_achieved[2] / 0.6 <= 1.05  # of the order asked for (a position loop in series with the skin)


@settings(max_examples=200, deadline=None)
@given(d=st.lists(st.floats(-0.01, 0.01), min_size=4, max_size=4))
def test_the_estimate_is_one_sided_in_z(model, d):
    """Independent of the code's formula: k (p − n) when the tactor is above its neutral height, else nothing."""
    pipe = simulated_pipeline(model, None)
    n = np.array(model.limits.neutral_pose)
    pipe.pose[:] = n + np.array(d)
    got = pipe.snapshot().wrench_achieved
    fp = model.fingerpad
    if pipe.pose[2] <= n[2]:  # (a z step below float resolution at this height is no step)
        assert np.array_equal(got, np.zeros(4))
    else:
        e = pipe.pose - n  # the step as stored (n + d rounds at this height)
        want = [fp.stiffness * e[0], fp.stiffness * e[1], fp.stiffness * e[2], fp.torsional_stiffness * e[3]]
        assert np.allclose(got, want, rtol=1e-9, atol=1e-15)
        assert got[2] > 0.0  # it only pushes
