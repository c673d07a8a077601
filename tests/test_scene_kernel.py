"""The rendering side of a tick compiled as one call (control._scene_kernels.render_tick) computes what the scene's
Python form computes (FingerScene._render_python, the form it had before), bit for bit: over random walks of up to
three fingers pressing, sliding and twisting on a plane, a box that moves (with teleports that park a finger inside
it), a sphere and a dynamic box; with fingers that vanish (NaN rows) and appear late."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_haptics._util.rotations import quat_from_rotvec, quat_to_matrix
from origami_haptics.control import _scene_kernels as SK
from origami_haptics.control.fingers import FingerScene
from origami_haptics.haptics.bodies import World
from origami_haptics.haptics.rendering import Box, Material, Plane, Sphere
from origami_haptics.haptics.rigid import RigidBody
from tests.tick_reference import numpy_device_wrench

RATE = 1900.0


def _scene():
    world = World([Plane(), Box((0.0, 0.0, 0.01), (0.02, 0.02, 0.02), material=Material(stiffness=500.0)),
                   Sphere((0.04, 0.0, 0.01), 0.01)],
                  [RigidBody(Box((-0.04, 0.0, 0.006), (0.012, 0.012, 0.012)), mass=0.05)])
    return FingerScene(world, radius=0.008, rate=RATE, device_rotation=quat_to_matrix(quat_from_rotvec([0.1, -0.2, 0.3])),
                       object_lifetime=0.1)


def _equal(a, b, what):
    assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True), what


@pytest.mark.heavy
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n_fingers=st.integers(1, 3))
def test_the_compiled_render_is_the_python_render_bit_for_bit(seed, n_fingers):
    calls, codes = [0], []
    kernel = SK.render_tick

    def counted(*a):  # which path each tick took (the slow scene never calls it)
        calls[0] += 1
        codes.append(kernel(*a))
        return codes[-1]

    SK.render_tick = counted
    try:
        _walk(seed, n_fingers, calls, codes)
    finally:
        SK.render_tick = kernel


def _walk(seed, n_fingers, calls, codes):
    rng = np.random.default_rng(seed)
    fast, slow = _scene(), _scene()
    slow._compiled = False
    centres = np.array([[0.0, 0.0, 0.05], [0.04, 0.0, 0.05], [-0.04, 0.0, 0.05]])[:n_fingers]
    rot = np.zeros((n_fingers, 3))
    wf, ws = np.zeros(4), np.zeros(4)
    compiled = twisted = 0
    for k in range(300):
        t = k / RATE
        centres[:, 2] = np.maximum(centres[:, 2] - 2e-4, 0.022 - 0.003 * rng.random(n_fingers))  # down, then press
        centres[:, :2] += rng.normal(0, 2e-4, (n_fingers, 2))  # slide
        rot += rng.normal(0, 0.01, (n_fingers, 3))  # twist and tilt
        rows = np.concatenate([centres, np.array([quat_from_rotvec(r) for r in rot])], axis=1)
        rows[rng.random(n_fingers) < 0.05] = np.nan  # not seen this tick
        if k < 40 and n_fingers > 1:
            rows[1:] = np.nan  # the other fingers appear late
        if k % 21 == 0:  # the box streamed at 90 Hz; now and then a teleport (a finger may be parked inside it)
            pose = np.array([0.002 * np.sin(t), 0.0, 0.01, *quat_from_rotvec([0, 0, 0.3 * np.sin(3 * t)])])
            tele = bool(rng.random() < 0.1)
            if tele:
                pose[2] = 0.02
            assert fast.set_object_pose(1, pose, None, t, teleport=tele) == slow.set_object_pose(1, pose, None, t,
                                                                                                 teleport=tele)
        calls[0] = 0
        af, as_ = fast.render(rows, t, wf), slow.render(rows, t, ws)
        compiled += calls[0] == 1 and codes[-1] == 0
        assert af == as_ or (np.isinf(af) and np.isinf(as_))
        _equal(wf, ws, f"wrench at tick {k}")
        k0 = int(fast._fmap[0])
        if k0 >= 0:  # and the wrench is the numpy form's (an independent check of the one formula both paths call)
            ref = numpy_device_wrench(fast._Rs[k0], fast._R_fd, fast.world.out[k0])
            np.testing.assert_allclose(wf, ref, rtol=1e-12, atol=1e-15)
            twisted += abs(ref[3]) > 1e-6
        _equal(fast.world.out, slow.world.out, f"world outputs at tick {k}")
        for a, b in zip(fast.record(), slow.record()):
            _equal(a, b, f"record at tick {k}")
    assert twisted > 0  # a torque about the normal was rendered and transformed
    assert compiled > 0  # the compiled path was taken (every tick of a plain press: the test below)


def test_a_plain_press_takes_the_compiled_path_on_every_tick_after_the_first():
    calls = []
    kernel = SK.render_tick

    def counted(*a):
        calls.append(kernel(*a))
        return calls[-1]

    SK.render_tick = counted
    try:
        sc, w = _scene(), np.zeros(4)
        for k in range(200):
            z = max(0.05 - 2e-4 * k, 0.029)
            sc.render(np.array([[0.0, 0.0, z, 1.0, 0, 0, 0], [0.04, 0.0, 0.05, 1.0, 0, 0, 0]]), k / RATE, w)
    finally:
        SK.render_tick = kernel
    assert calls == [0] * 199 and w[2] != 0.0  # the first tick adds the fingers (Python); pressing: a force


def test_a_finger_that_appears_inside_an_object_waits_in_both_forms():
    fast, slow = _scene(), _scene()
    slow._compiled = False
    for sc in (fast, slow):
        w = np.zeros(4)
        sc.render(np.array([[0.0, 0.0, 0.05, 1.0, 0, 0, 0]]), 0.0, w)  # finger 0 in the world
        for k in range(1, 5):  # finger 1 inside the box: no proxy, no force, not in the world
            sc.render(np.array([[0.0, 0.0, 0.05, 1.0, 0, 0, 0], [0.0, 0.0, 0.01, 1.0, 0, 0, 0]]), k / RATE, w)
        assert len(sc.world.fingers) == 1 and sc._fmap.tolist() == [0, -1]
    _equal(fast.world.out, slow.world.out, "outputs")


def test_a_zero_quaternion_raises_in_both_forms():
    import pytest

    from origami_haptics.errors import InputError

    for compiled in (True, False):
        sc = _scene()
        sc._compiled = compiled
        w = np.zeros(4)
        sc.render(np.array([[0.0, 0.0, 0.05, 1.0, 0, 0, 0]]), 0.0, w)
        with pytest.raises(InputError, match="quaternion"):
            sc.render(np.array([[0.0, 0.0, 0.05, 0.0, 0, 0, 0]]), 1 / RATE, w)


def test_a_deep_copied_scene_renders_into_its_own_world():
    # the warm-up renders on a deep copy: the compiled call must step the copy's world, never the live one
    live = _scene()
    w = np.zeros(4)
    live.render(np.array([[0.0, 0.0, 0.05, 1.0, 0, 0, 0]]), 0.0, w)
    out = live.world.out.copy()
    twin = copy.deepcopy(live)
    for k in range(1, 60):
        twin.render(np.array([[0.0, 0.0, 0.05 - 1e-3 * k, 1.0, 0, 0, 0]]), k / RATE, w)
    assert np.array_equal(live.world.out, out) and not np.array_equal(twin.world.out, out)
