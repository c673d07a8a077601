"""The rendering tick's cheaper forms compute what the numpy forms computed (tests/tick_reference.py keeps those):
the safety rules give the same verdict and reason on every tick, the command path, the record, the DAC and the
encoders agree exactly, and where a 3 × 3 or 4 × 4 product left BLAS (the device-frame wrench, the carry of a moved
object, the clip's leg torques) they agree to rounding."""

import copy
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from origami_haptics._util.rotations import quat_to_matrix
from origami_haptics.control import _kernels as CK
from origami_haptics.control.fingers import FingerScene
from origami_haptics.control._safety_kernels import _finite4
from origami_haptics.control.safety import SafetyLimits, SafetySupervisor
from origami_haptics.control.tick import TickRecord
from origami_haptics.errors import InputError
from origami_haptics.haptics.bodies import World
from origami_haptics.haptics.rendering import Box, Plane
from origami_haptics.mechanism.encoder import encoder_counts, encoder_counts_into
from origami_haptics.sim import simulated_pipeline
from origami_haptics.sim.actuators import dac_current, dac_currents
from tests.tick_reference import (NumpySupervisor, numpy_command, numpy_device_wrench, numpy_move_object,
                                  numpy_record)

RATE = 1900.0
any_float = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e308, -1e308, 0.0, -0.0]))
unit_quat = st.tuples(*[st.floats(-1.0, 1.0)] * 4).filter(lambda q: sum(x * x for x in q) > 0.01)


@given(st.lists(any_float, min_size=4, max_size=4))
def test_finite_sum_is_numpys_sum_of_four(v):
    # the compiled non-finite rule sums as numpy does: a NaN, an infinity or an overflow of finite values trips it
    with np.errstate(over="ignore", invalid="ignore"):
        assert _finite4(np.array(v, dtype=float)) == math.isfinite(np.array(v).sum())


FAULTS = ["jump", "nan angle", "huge angle", "nan current", "over current", "backend", "unassembled",
                         "gap", "leave box", "nan pose"]


@pytest.mark.heavy
@settings(max_examples=300)
@given(data=st.data())
def test_supervisor_gives_the_numpy_rules_verdict_and_reason_on_every_tick(model, data):
    # short windows so that the stall and tracking rules reach their verdicts within a drawn sequence
    lim = SafetyLimits(stall_window=0.003, tracking_window=0.003)
    neutral = np.array(model.limits.neutral_pose)
    half = np.array([3e-3, 4e-3, 3e-3, 0.4])
    new, old = (cls(model, neutral - half, neutral + half, lim, rate=RATE) for cls in (SafetySupervisor, NumpySupervisor))
    floats4 = lambda a, b: st.lists(st.floats(a, b), min_size=4, max_size=4).map(np.array)  # noqa: E731
    load = data.draw(floats4(-0.1, 0.1))
    new.load = old.load = lambda: load
    i_max = model.amplifier.current_limit
    # each rule's limit is drawn near its boundary too: a rule's comparison changed by one ulp would show
    sat = data.draw(st.lists(st.sampled_from([0.0] * 3 + [1.0, -1.0]), min_size=4, max_size=4).map(np.array))
    sat = sat * data.draw(st.sampled_from([0.97, lim.stall_fraction, 1.0])) * i_max
    over = data.draw(st.sampled_from([1.5, 1.0 + 1e-9, 1.0 + 2e-9]))
    speed = data.draw(floats4(-1.02, 1.02)) * data.draw(st.sampled_from([0.0, 1e-3, 2.0, new.max_step * RATE]))
    offset = data.draw(floats4(-1.02, 1.02)) * data.draw(st.sampled_from([1e-3, 5e-3, lim.tracking_error]))
    angles, t = data.draw(floats4(-1.0, 1.0)), 0.0
    ramps = st.sampled_from([False] * 9 + [True])
    faults = st.sampled_from(FAULTS + ["none"] * data.draw(st.sampled_from([10, 50, 200])))  # faults often to rarely
    for fault, noise, ramping in data.draw(st.lists(st.tuples(faults, floats4(-1e-4, 1e-4), ramps),
                                                    min_size=8, max_size=60)):
        angles = angles + speed / RATE + noise * 0.01
        a, cand = angles.copy(), np.where(sat != 0.0, sat, noise * 100.0)
        target = neutral + noise * 10.0
        pose = target + np.asarray(offset)
        k = int(abs(noise[0]) * 1e5) % 4
        if fault == "jump":
            a[k] += 0.1
        elif fault in ("nan angle", "huge angle"):
            a[k] = math.nan if fault == "nan angle" else 1e308
        elif fault in ("nan current", "over current"):
            cand[k] = math.nan if fault == "nan current" else over * i_max * (1.0 if noise[1] > 0 else -1.0)
        elif fault == "leave box":  # to just inside or just outside an edge of the box and its margin
            pose[k] = (new._hi[k] if noise[2] > 0 else new._lo[k]) + noise[1] * 1e-3
        elif fault == "nan pose":
            pose[k] = math.nan
        t += (20.0 if fault == "gap" else 1.0) / RATE
        args = (t, a, pose, target, cand, "quadrature error" if fault == "backend" else None, fault != "unassembled",
                ramping)
        with np.errstate(all="ignore"):
            r_old = old.check(*args)
            r_new = new.check(*args)
        assert r_new == r_old and new.rule == old.rule, (r_new, r_old)


@settings(max_examples=300)
@given(rule=st.sampled_from(["speed", "current", "stall", "tracking", "box low", "box high"]), k=st.integers(0, 3),
       side=st.sampled_from([-1.0, 1.0]), ulps=st.integers(-2, 2), ramping=st.booleans())
def test_supervisor_agrees_with_the_numpy_rules_at_each_limit_exactly(model, rule, k, side, ulps, ramping):
    # every rule's comparison on its limit, one or two ulps either side, on each leg or axis
    lim = SafetyLimits(stall_window=0.003, tracking_window=0.003, max_gap=math.inf)
    neutral = np.array(model.limits.neutral_pose)
    half = np.array([3e-3, 4e-3, 3e-3, 0.4])
    new, old = (cls(model, neutral - half, neutral + half, lim, rate=RATE) for cls in (SafetySupervisor, NumpySupervisor))
    new.load = old.load = lambda: np.zeros(4)

    def at(x):
        for _ in range(abs(ulps)):
            x = np.nextafter(x, math.copysign(math.inf, ulps))
        return x

    zero = np.zeros(4)
    ticks = [(zero, neutral, neutral, zero)] if rule.startswith("box") else []  # inside first: the box rule arms
    for _ in range(new._stall_ticks + new._track_ticks + 2):
        a, pose, target, cand = zero.copy(), neutral.copy(), neutral.copy(), zero.copy()
        if rule == "speed":
            a[k] = side * at(new.max_step) if not ticks else 0.0
        elif rule == "current":
            cand[k] = side * at(new._i_max)
        elif rule == "stall":
            cand[k] = side * at(new._i_sat)
        elif rule == "tracking":
            pose, target = zero.copy(), zero.copy()
            pose[k] = side * at(new._track[k])
        else:
            pose[k] = at(new._lo[k] if rule == "box low" else new._hi[k])
        ticks.append((a, pose, target, cand))
    for i, (a, pose, target, cand) in enumerate(ticks):
        args = (i / RATE, a, pose, target, cand, None, True, ramping)
        assert new.check(*args) == old.check(*args) and new.rule == old.rule


@pytest.fixture(scope="module")
def direct_pipe(model):
    return simulated_pipeline(model, None)


@settings(max_examples=200)
@given(w=st.lists(st.one_of(st.floats(-4.0, 4.0), st.floats(-0.05, 0.05), st.just(math.nan)), min_size=4, max_size=4),
       gain=st.floats(0.0, 1.0), tg=st.lists(st.floats(-8e-3, 8e-3), min_size=4, max_size=4),
       pose=st.one_of(st.none(), st.lists(st.floats(-0.01, 0.01), min_size=4, max_size=4)),
       edge=st.sampled_from([None, 0, 1, 2, 3]), side=st.sampled_from([-1.0, 1.0]))
def test_command_kernel_is_the_numpy_command_path(direct_pipe, w, gain, tg, pose, edge, side):
    p = direct_pipe
    w_des, target = np.array(w), p.neutral + np.array(tg)
    cmd = None if pose is None else p.neutral + np.array(pose)
    if edge is not None:  # the target on a face of the box, a direct pose beyond it: it stays exactly there
        target[edge] = p._hi[edge] if side > 0 else p._lo[edge]
        cmd, gain = p.neutral.copy(), 1.0
        cmd[edge] += side
    with np.errstate(invalid="ignore"):
        w_old, tg_old, inside_old, over = numpy_command(p, w_des, gain, cmd, target)
    w_new, tg_new, tau = np.empty(4), target.copy(), np.empty(4)
    inside = CK.command_target(w_des, p._cpar, p._JT_scaled, gain, p._zero if cmd is None else cmd, cmd is not None,
                               w_new, tg_new, tau)
    if not over > 1.0 - 1e-12:  # no scaling (or NaN): the same operations in the same order, to the bit
        assert np.array_equal(w_new, w_old, equal_nan=True) and np.array_equal(tg_new, tg_old, equal_nan=True)
        assert inside == inside_old
    else:  # scaled back by the largest leg torque: Jᵀ w summed in the kernel, not by BLAS
        np.testing.assert_allclose(w_new, w_old, rtol=1e-13, atol=1e-16)
        np.testing.assert_allclose(tg_new, tg_old, rtol=1e-13, atol=1e-16)
        near = np.min(np.abs(np.concatenate([tg_old - p._lo, tg_old - p._hi]))) < 1e-12
        assert inside == inside_old or near
    clipped = p.clip_wrench(np.nan_to_num(w_des))
    with np.errstate(invalid="ignore"):
        ref = numpy_command(p, np.nan_to_num(w_des), 1.0, None, p.neutral.copy())[0]
    np.testing.assert_allclose(clipped, ref, rtol=1e-13, atol=1e-16)


def _scene(rot_device):
    world = World([Plane()])
    return FingerScene(world, radius=0.008, rate=RATE, device_rotation=rot_device, object_lifetime=0.1)


@settings(max_examples=60)
@given(qf=unit_quat, qd=unit_quat, xy=st.tuples(st.floats(-0.01, 0.01), st.floats(-0.01, 0.01)),
       depth=st.floats(0.0, 2e-3), slide=st.tuples(st.floats(-1e-3, 1e-3), st.floats(-1e-3, 1e-3)))
def test_device_wrench_and_record_are_the_numpy_forms(qf, qd, xy, depth, slide):
    R_fd = quat_to_matrix(np.array(qd))
    sc = _scene(R_fd)
    wrench = np.zeros(4)
    nan = np.full(7, np.nan)
    sc.render(np.array([[xy[0], xy[1], 0.02, *qf], nan]), 0.0, wrench)  # finger 1 never seen
    for k, z in enumerate(np.linspace(0.02, 0.008 - depth, 12)):
        sc.render(np.array([[xy[0] + slide[0] * k / 12, xy[1] + slide[1] * k / 12, z, *qf], nan]), k / RATE, wrench)
        R0 = quat_to_matrix(np.array(qf))
        assert np.array_equal(sc._Rs[0], R0) and np.array_equal(sc._goals[0], sc._goals[0])
        np.testing.assert_allclose(wrench, numpy_device_wrench(R0, R_fd, sc.world.out[0]), rtol=1e-12, atol=1e-15)
        for a, b in zip(sc.record(), numpy_record(sc)):
            assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


def _box_world(n_ticks=40):
    """A finger pressing 1 mm into the top of a grounded box (kinematic object 0), in contact."""
    world = World([Box((0.0, 0.0, 0.0), (0.02, 0.02, 0.02))])
    world.add_finger([0.0, 0.0, 0.04], rate=RATE)
    for z in np.linspace(0.04, 0.027, n_ticks):
        world.tick([[0.001, 0.0, z]], [np.eye(3)], dt=1 / RATE)
    assert world.out[0, 13] != 0.0  # in contact
    return world


@settings(max_examples=60)
@example(moves=[((0, 0, 0), (0, 0.03125, 0)), ((0, 0, 0), (0, 0.02734375, 0)), ((0, 0, 0), None)])  # issue 22: a
# stopped finger left on the dynamic cone by the slide stuck in the kernel and slid in the reference by 4e-15
@given(moves=st.lists(st.tuples(st.tuples(*[st.floats(-2e-4, 2e-4)] * 3),
                                st.one_of(st.none(), st.tuples(*[st.floats(-0.05, 0.05)] * 3))), min_size=1, max_size=8))
def test_move_object_kernel_is_the_numpy_carry(moves):
    new = _box_world()
    old = copy.deepcopy(new)
    for i, f in enumerate(old.fingers):  # a deep copy cuts the views: each finger's state is a row of the world's
        f._state = old._fstate[i]
    exact = True  # until a rotation: translations alone carry with the identity, the same arithmetic to the bit
    for (dc, rv) in moves:
        exact &= rv is None
        c = new._P[0, 0:3] + np.array(dc)
        R = None if rv is None else quat_to_matrix(np.array([1.0, *rv])) @ new._P[0, 6:15].reshape(3, 3)
        new.move_object(0, c, R)
        numpy_move_object(old, 0, c, R)
        if exact:
            assert np.array_equal(new._P, old._P) and np.array_equal(new._fstate, old._fstate)
        else:  # R_new R_oldᵀ summed in the kernel, not by BLAS
            np.testing.assert_allclose(new._P, old._P, rtol=0, atol=1e-15)
            np.testing.assert_allclose(new._fstate, old._fstate, rtol=1e-12, atol=1e-15)
        g = [[0.001, 0.0, 0.027]]
        new.tick(g, [np.eye(3)], dt=1 / RATE)
        old.tick(g, [np.eye(3)], dt=1 / RATE)
        np.testing.assert_allclose(new.out, old.out, rtol=1e-9, atol=1e-12)


def test_move_object_of_a_still_or_untouched_object_carries_nothing():
    # the two early exits of the old form: the object did not move, or no finger touched it
    w = _box_world()
    state = w._fstate.copy()
    w.move_object(0, w._P[0, 0:3].copy(), w._P[0, 6:15].reshape(3, 3).copy())
    assert np.array_equal(w._fstate, state)
    w.out[0, 13] = 0.0  # not in contact
    w.move_object(0, w._P[0, 0:3] + 1e-4)
    assert np.array_equal(w._fstate, state)


@given(cmds=st.lists(any_float, min_size=1, max_size=8))
def test_dac_currents_is_dac_current_of_each(cmds, model):
    amp, daq = model.amplifier, model.daq
    par = (amp.current_limit, amp.transconductance, daq.dac_range, daq.dac_bits)
    out = np.empty(len(cmds))
    dac_currents(np.array(cmds), out, *par)
    assert out.tolist() == [dac_current(c, *par) for c in cmds]


@given(st.lists(st.floats(-20.0, 20.0), min_size=4, max_size=4), st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4))
def test_encoder_counts_into_is_encoder_counts_of_each(angles, zero):
    out = np.empty(4, dtype=np.int64)
    encoder_counts_into(np.array(angles), np.array(zero), 57.385, 512, out)
    assert out.tolist() == [encoder_counts(float(np.float64(a) - z) * 57.385, 512) for a, z in zip(angles, zero)]


def test_tick_record_of_is_the_dataclass_and_the_snapshot_is_the_old_formula(direct_pipe):
    p = direct_pipe
    p.command_wrench([0.0, 0.0, 0.5, 0.0])
    for _ in range(50):
        rec = p.step()
    twin = TickRecord(**rec.__dict__)
    assert list(twin.__dict__) == list(rec.__dict__) and all(twin.__dict__[k] is v for k, v in rec.__dict__.items())
    with pytest.raises(InputError, match="14 fields"):
        TickRecord.of(0.0)
    d = rec.pose_measured - p.neutral
    d[3] = math.remainder(d[3], 2 * math.pi)
    assert np.array_equal(rec.wrench_achieved, p._k_pad * d)
    assert np.array_equal(rec.currents, p.backend.currents)


@given(speed=st.floats(0.02, 0.5), depth=st.floats(2e-4, 2e-3), ticks=st.integers(5, 60))
def test_a_finger_that_stops_after_sliding_sticks(speed, depth, ticks):
    """Regression (issue 22): after a slide the proxy sits on the dynamic cone; a finger that then stops is on that
    boundary to within rounding and must stick on the next tick, in every form of the kernel, not slide on."""
    w = World([Box((0.0, 0.0, 0.0), (0.05, 0.05, 0.02))])
    w.add_finger([0.0, 0.0, 0.04], rate=RATE)
    z = 0.02 + 0.008 - depth
    for zz in np.linspace(0.04, z, 20):
        w.tick([[0.0, 0.0, zz]], [np.eye(3)], dt=1 / RATE)
    x = 0.0
    step = speed / RATE
    for _ in range(int(math.ceil(3 * 2.0 * depth / step)) + ticks):  # past the static cone's stretch (μs = 2)
        x += step
        w.tick([[x, 0.0, z]], [np.eye(3)], dt=1 / RATE)
    assert w.out[0, 11] == 1.0  # sliding
    w.tick([[x, 0.0, z]], [np.eye(3)], dt=1 / RATE)
    assert w.out[0, 11] == 0.0, "a finger that stopped keeps sliding"
    F, n = w.out[0, 0:3], w.out[0, 4:7]
    fn = F @ n
    assert np.linalg.norm(F - fn * n) <= 1.8 * fn * (1 + 1e-9)  # and stays within the dynamic cone
