"""The tick over one TickData as one compiled call (issue 22, item 3): the record's fields are the pipeline's state
(no second copy), and the compiled tick gives what the stage-by-stage tick gave (tests/tick_reference.py
``python_step``) bit for bit — with the feed-forward on, to the rounding of the statics' 4 × 4 product, which the
compiled form sums in its own loop instead of numpy's matmul."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import origami_haptics as oh
from origami_haptics.control.tickdata import TICK_FIELDS, TickData
from origami_haptics.haptics.bodies import World
from origami_haptics.haptics.rendering import Box, Material, Plane
from origami_haptics.mechanism.realtime import EncoderPose
from origami_haptics.sim import simulated_pipeline
from tests.tick_reference import python_step

M = oh.default_model()


def _pair(world_factory, **kw):
    """Two identical pipelines: one ticks compiled, the other through the reference (with its own EncoderPose)."""
    a = simulated_pipeline(M, world_factory(), **kw)
    b = simulated_pipeline(M, world_factory(), **kw)
    par = b._par[0]
    enc = EncoderPose(M, par["zero_angle"], par["zero_counts"], b.pose.copy())
    return a, b, enc


def _box_world():
    return World([Plane(), Box((0.0, 0.0, 0.0), (0.02, 0.02, 0.02), material=Material(stiffness=500.0))])


def _finger_path(n):
    """Down into the box (fingertip radius 8 mm: 2 mm deep at z = 0.026), a slide along x, a twist."""
    out = np.zeros((n, 1, 7))
    s = np.linspace(0.0, 1.0, n)
    out[:, 0, 0] = 0.004 * np.clip(3 * s - 1.5, 0.0, 1.0)
    out[:, 0, 2] = 0.034 - 0.008 * np.clip(2 * s, 0.0, 1.0)
    half = 0.25 * np.clip(3 * s - 2.0, 0.0, 1.0)
    out[:, 0, 3], out[:, 0, 6] = np.cos(half), np.sin(half)
    return out


def test_the_pipelines_arrays_are_views_of_its_one_record():
    pipe = simulated_pipeline(M, None)
    d = pipe.data
    for name in ("pose", "last_angles", "_target", "_motor_target", "_ff", "_w_des", "_w_cmd", "_cur", "_tau"):
        assert np.shares_memory(getattr(pipe, name), d.rec), name
    d.pid[:4] = 0.125  # the PID's state is the record's field: the PID reads what the compiled tick writes
    assert np.all(pipe.pid.integral == 0.125)
    pipe.pid.reset()
    assert pipe.supervisor.data is d
    pipe.command_wrench([0.0, 0.0, 0.5, 0.0])
    pipe.step()
    assert d.gain == pipe.gain == 1.0 and d.t == pipe.t and np.array_equal(d.pose, pipe.pose)


def test_tick_data_fields_are_named_once_and_unknown_ones_are_refused():
    names = [f[0] for f in TICK_FIELDS]
    assert len(names) == len(set(names)) and all(len(f) == 5 and f[3] is not None and f[4] for f in TICK_FIELDS)
    d = TickData()
    d.gain = 0.25
    assert d.gain == 0.25 and d.rec[0]["gain"] == 0.25
    d.pose = [1.0, 2.0, 3.0, 4.0]
    assert d.pose.tolist() == [1.0, 2.0, 3.0, 4.0]
    with pytest.raises(AttributeError, match="no field 'posse'"):
        d.posse = 1.0
    with pytest.raises(AttributeError, match="no field 'posse'"):
        _ = d.posse


@pytest.mark.parametrize("feedforward", [False, True])
def test_a_press_slide_and_twist_tick_for_tick_as_the_stage_by_stage_tick(feedforward):
    a, b, enc = _pair(_box_world, feedforward=feedforward)
    path = _finger_path(600)
    for k, f in enumerate(path):
        a.step(f, record=False)
        cb = python_step(b, enc, f)
        ca = a._cur  # the candidate written (the backend quantises it)
        if feedforward:  # the statics' product summed in another order: equal to rounding, never apart
            assert np.allclose(ca, cb, rtol=0, atol=1e-12), (k, ca, cb)
        else:
            assert np.array_equal(ca, cb) and np.array_equal(a.pose, b.pose), (k, ca, cb)
    assert np.max(np.abs(a._w_cmd)) > 0.1  # the finger was pressed: the comparison was not of zeros
    assert a.fault is None and b.fault is None


@settings(max_examples=12, deadline=None)
@given(ws=st.lists(st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0),
                             st.floats(-0.05, 0.05)), min_size=1, max_size=4),
       start=st.sampled_from(["neutral", "home"]))
def test_direct_wrench_commands_clip_project_and_approach_as_before(ws, start):
    # large wrenches: the clip rule and the projection; from the home pose (outside the box): the approach
    kw = {} if start == "neutral" else {"start_pose": M.limits.home_pose}
    a, b, enc = _pair(lambda: None, **kw)
    for w in ws:
        a.command_wrench(w)
        b.command_wrench(w)
        for _ in range(60):
            a.step(record=False)
            cb = python_step(b, enc)
            assert np.array_equal(a._cur, cb) and np.array_equal(a._target, b._target)
            assert a.fault == b.fault and a.state == b.state


def test_a_frozen_encoder_trips_on_the_same_tick_with_the_same_reason():
    # the safety test's press (tests/test_safety.py): 1 N settled, leg 1's counter frozen, the finger pushes harder
    a, b, enc = _pair(lambda: None)
    for p in (a, b):
        p.command_wrench([0.0, 0.0, 1.0, 0.0])
    for _ in range(int(0.8 * a.rate)):
        a.step(record=False)
        python_step(b, enc)
    ka = kb = None
    for p in (a, b):
        frozen = p.backend.read_counts()[0]
        p.backend.count_fault = lambda c, f=frozen: np.concatenate([[f], c[1:]])
        p.command_wrench([0.0, 0.0, 1.4, 0.0])
    for k in range(int(0.2 * a.rate)):
        a.step(record=False)
        assert np.array_equal(a._cur, python_step(b, enc)), k  # what each wrote
        ka = k if ka is None and a.fault else ka
        kb = k if kb is None and b.fault else kb
    assert ka is not None and ka == kb and a.fault == b.fault and a.supervisor.rule == b.supervisor.rule
    assert np.all(a.backend.currents == 0.0)


@settings(max_examples=30, deadline=None)
@given(dp=st.tuples(st.floats(-3e-3, 3e-3), st.floats(-4e-3, 4e-3), st.floats(-3e-3, 3e-3), st.floats(-0.5, 0.5)))
def test_the_compiled_load_is_the_statics_motor_currents(dp):
    # the stall rule's load at the measured pose: the skin model's wrench held through Jᵀ, as mechanism.statics has it
    from origami_haptics.control import _tick_kernels as TK

    pipe = simulated_pipeline(M, None)
    pose = pipe.neutral + np.array(dp)
    w = pipe._k_pad * (pose - pipe.neutral)
    out = np.full(4, np.nan)
    assert TK.holding_currents(pipe.data.rec[0], pipe._par[0], pose, w, out)
    assert np.allclose(out, pipe._load_current_at(pose), rtol=1e-12, atol=1e-15)
    assert not math.isnan(out.sum())
