"""Unit slips are refused (issue 14): values no device of this kind can have raise an InputError naming the slip."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import origami_haptics as oh
from origami_haptics._util import checks
from origami_haptics.errors import InputError, OrigamiHapticsError
from origami_haptics.mechanism import fourbar_state
from origami_haptics.mechanism.compiled import compiled

from .conftest import mm_deg, working_poses

Q_DEG = [45.7, 45.7, 45.7, 45.7]  # the home leg angles, in degrees


def test_input_error_is_a_value_error_under_the_root():
    assert issubclass(InputError, ValueError) and issubclass(InputError, OrigamiHapticsError)
    assert oh.InputError is InputError


@pytest.mark.parametrize(
    "call",
    [
        lambda m: oh.fk(m, Q_DEG),
        lambda m: oh.fk_all(m, Q_DEG),
        lambda m: oh.fk_all_batch(m, [Q_DEG, Q_DEG]),
        lambda m: oh.fk_track(m, Q_DEG, m.limits.home_pose),
        lambda m: oh.FKTracker(m, m.limits.home_pose).update(Q_DEG),
        lambda m: oh.jacobian(m, m.limits.home_pose, q=Q_DEG),
        lambda m: oh.motor_angles(m, Q_DEG),
        lambda m: oh.motor_angle_rate(m, Q_DEG),
        lambda m: oh.leg_angles(m, [40.0] * 4),
        lambda m: oh.ik(m, [0.0, 0.0, -0.021, 30.0]),
        lambda m: oh.solve_ik(m, [0.0, 0.0, -0.021, -30.0]),
    ],
)
def test_degrees_for_radians_are_refused_with_a_hint(model, call):
    with pytest.raises(InputError, match="did you pass degrees"):
        call(model)


@pytest.mark.parametrize(
    "call",
    [
        lambda m: oh.ik(m, [0.0, 0.0, -21.0, 0.0]),
        lambda m: oh.jacobian(m, [2.0, 0.0, -21.0, 0.0]),
        lambda m: oh.FKTracker(m, [0.0, 0.0, -21.0, 0.0]),
        lambda m: oh.fk(m, oh.ik(m, m.limits.neutral_pose), guess=[0.0, 0.0, -23.5, 0.0]),
        lambda m: oh.fk_track(m, oh.ik(m, m.limits.neutral_pose), [0.0, 0.0, -23.5, 0.0]),
        lambda m: oh.motor_currents(m, [0.0, 0.0, -23.5, 0.0], [0.0, 0.0, 1.0, 0.0]),
        lambda m: oh.singularity_measures(m, [0.0, 0.0, -23.5, 0.0]),
    ],
)
def test_millimetres_for_metres_are_refused_with_a_hint(model, call):
    with pytest.raises(InputError, match="did you pass millimetres") as info:
        call(model)
    assert "0.2 m" in str(info.value)


def test_the_message_names_the_value_and_the_converted_one(model):
    with pytest.raises(InputError) as info:
        oh.fk(model, Q_DEG)
    msg = str(info.value)
    assert "45.7" in msg and f"{math.radians(45.7):.6g}" in msg and "q[0]" in msg


def test_leg_angles_outside_the_four_bar_range_are_refused(model):
    lo, hi = compiled(model).leg_range
    for q in (hi + 0.05, lo - 0.05):
        with pytest.raises(InputError, match="geometric range of a leg angle"):
            oh.fk(model, [q, 0.8, 0.8, 0.8])
        with pytest.raises(InputError, match="geometric range"):
            oh.jacobian(model, model.limits.neutral_pose, q=[0.8, 0.8, q, 0.8])
    # motor_angles keeps its own error there: the four-bar does not close (a TransmissionError)
    with pytest.raises(oh.TransmissionError):
        oh.motor_angles(model, [hi + 0.05, 0.8, 0.8, 0.8])


def test_leg_range_is_where_the_four_bar_closes(model):
    # Independent of the kernels: the loop closure A1 + A2 cos ψ' + A3 sin ψ' = 0 (docs/device-facts.md §2) has a
    # real ψ' exactly when |A1| ≤ √(A2² + A3²); at each end of the range the two are equal.
    fb = model.fourbar
    af, bf, cf, df = fb.leg_link, fb.coupler, fb.motor_link, fb.ground

    def margin(q):
        t = q - fb.motor_offset + fb.leg_offset
        a1 = af**2 - bf**2 + cf**2 + df**2 - 2 * af * df * math.cos(t)
        a2 = 2 * cf * df - 2 * af * cf * math.cos(t)
        a3 = -2 * af * cf * math.sin(t)
        return math.hypot(a2, a3) - abs(a1)

    lo, hi = compiled(model).leg_range
    assert lo < model.limits.leg_angle_min < model.limits.leg_angle_max < hi
    for edge in (lo, hi):
        assert abs(margin(edge)) < 1e-9 * (af + cf) ** 2
    assert margin(lo + 1e-3) > 0 and margin(hi - 1e-3) > 0
    assert margin(lo - 1e-3) < 0 and margin(hi + 1e-3) < 0


@given(working_poses)
def test_plausible_poses_pass_unchanged(model, pose):
    arr = np.asarray(pose, dtype=float)
    assert checks.as_poses(arr) is arr
    # the same pose in mm and degrees is refused (every working pose has |z| ≥ 10 mm)
    with pytest.raises(InputError):
        checks.as_poses(arr * np.array([1e3, 1e3, 1e3, 180 / np.pi]) + np.array([0, 0, 0, 400.0]))


@given(
    st.lists(st.floats(-0.3, 0.3) | st.just(float("nan")), min_size=3, max_size=3),
    st.floats(-7.0, 7.0) | st.just(float("nan")),
    st.integers(1, 40),
)
def test_small_and_large_batches_decide_alike(xyz, theta, n):
    pose = np.array([*xyz, theta])
    batch = np.tile(pose, (n, 1))  # n > 16 poses takes the numpy path
    expect = bool(np.all(np.abs(pose[:3]) <= 0.2) and abs(theta) <= 2 * np.pi)
    for arr in (pose, batch):
        try:
            checks.as_poses(arr)
            ok = True
        except InputError:
            ok = False
        assert ok == expect


def test_bounds_are_inclusive():
    checks.as_poses([0.2, -0.2, 0.2, 2 * np.pi])
    with pytest.raises(InputError, match="y ="):
        checks.as_poses([0.0, 0.2000001, 0.0, 0.0])
    with pytest.raises(InputError, match="finite"):
        checks.as_poses([0.0, 0.0, np.inf, 0.0])
    with pytest.raises(InputError, match="shape"):
        checks.as_poses([0.0, 0.0, 0.0])


def test_nan_leg_angles_still_pass_fourbar_state(model):
    # batch analyses hand IK's NaN (no angle) to fourbar_state, which reports instead of raising
    _, _, closes = fourbar_state(model, np.array([0.8, np.nan]))
    assert closes.tolist() == [True, False]
    with pytest.raises(InputError, match="degrees"):
        fourbar_state(model, np.array([0.8, 45.7]))


def test_unreachable_pose_in_metres_is_still_an_unreachable_error(model):
    # a plausible pose that the device cannot reach is the kinematics' business, not a unit slip
    with pytest.raises(oh.UnreachableError):
        oh.ik(model, mm_deg(0, 0, -40, 0))
