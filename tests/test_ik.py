"""Inverse kinematics: reference values, root choice, reachability, bad input."""

import numpy as np
import pytest
from hypothesis import given

import origami_haptics as oh
from origami_haptics.mechanism._status import LegStatus
from origami_haptics.mechanism.kinematics import constraint_residuals

from .conftest import mm_deg, working_poses

# docs/device-facts.md §7 (derived from §1, 6 decimals of a degree)
REFERENCE = [
    ((0, 0, -31, 0), [74.42547] * 4),
    ((0, 0, -21, 0), [45.697555] * 4),
    ((2, -1.5, -21, 10), [48.719949, 50.230104, 50.097394, 37.654279]),
    ((-4, 5, -25, -20), [49.235231, 45.933010, 66.349650, 77.398790]),
]


@pytest.mark.parametrize("pose, q_deg", REFERENCE)
def test_reference_leg_angles(model, pose, q_deg):
    q = oh.ik(model, mm_deg(*pose))
    assert np.allclose(np.degrees(q), q_deg, atol=5e-6)


def test_batch_any_leading_shape(model):
    poses = np.array([mm_deg(*p) for p, _ in REFERENCE]).reshape(2, 2, 4)
    q = oh.ik(model, poses)
    assert q.shape == (2, 2, 4)
    for (p, qd), qq in zip(REFERENCE, q.reshape(4, 4)):
        assert np.allclose(np.degrees(qq), qd, atol=5e-6)


@given(working_poses)
def test_ik_satisfies_every_leg_constraint(model, pose):
    q, ok = oh.ik(model, pose, return_mask=True)
    if ok:
        assert np.max(np.abs(constraint_residuals(model, pose, q))) < 1e-12
        # the working branch: arms pointing outward and down
        assert np.all((q > 0) & (q < np.pi / 2))


def test_unreachable_discriminant_names_pose_leg_reason(model):
    with pytest.raises(oh.UnreachableError) as info:
        oh.ik(model, mm_deg(0, 0, -40, 0))
    err = info.value
    assert err.leg == 1 and "discriminant" in err.reason
    assert "z=-40 mm" in str(err) and "leg 1" in str(err)
    assert np.allclose(err.pose, mm_deg(0, 0, -40, 0))


def test_unreachable_by_limit(model):
    # x = +8 mm at z = -15 mm: legs 1 and 4 need about 23.5°, below the 27° limit, though they still reach.
    pose = mm_deg(8, 0, -15, 0)
    sol = oh.solve_ik(model, pose)
    assert not sol.reachable
    assert sol.status.tolist() == [LegStatus.BELOW_LIMIT, 0, 0, LegStatus.BELOW_LIMIT]
    with pytest.raises(oh.UnreachableError, match="leg 1 would need an angle below the lower leg-angle limit"):
        oh.ik(model, pose)
    q = oh.ik(model, pose, limits=False)
    assert np.all(np.isfinite(q))


@pytest.mark.parametrize("z_mm, limit", [(-15.0, "lower"), (-29.0, "upper")])
def test_poses_just_inside_and_outside_the_limits(model, z_mm, limit):
    # Along x at fixed z, leg 1's angle crosses a limit: find the crossing, then step 0.1 mm to either side.
    xs = np.linspace(-0.012, 0.012, 24001)
    poses = np.zeros((xs.size, 4))
    poses[:, 0], poses[:, 2] = xs, z_mm * 1e-3
    q1 = oh.solve_ik(model, poses, limits=False, mode=False).q[:, 0]
    target = model.limits.leg_angle_min if limit == "lower" else model.limits.leg_angle_max
    crossing = np.flatnonzero(np.diff(np.sign(q1 - target)) != 0)
    assert crossing.size, "the test path must cross the limit"
    i = crossing[0]
    x_lim = xs[i] + (target - q1[i]) * (xs[i + 1] - xs[i]) / (q1[i + 1] - q1[i])
    slope = np.sign(q1[i + 1] - q1[i])
    inward = -slope if limit == "upper" else slope  # direction of x that moves q1 into the range
    inside = np.array([x_lim + inward * 1e-4, 0, z_mm * 1e-3, 0])
    outside = np.array([x_lim - inward * 1e-4, 0, z_mm * 1e-3, 0])
    q_in = oh.ik(model, inside)
    assert model.limits.leg_angle_min < q_in[0] < model.limits.leg_angle_max
    with pytest.raises(oh.UnreachableError, match=f"leg 1 would need an angle (below|above) the {limit}"):
        oh.ik(model, outside)


def test_beyond_the_parallel_singularity_is_refused(model):
    pose = mm_deg(0, 0, -5, 0)  # legs reach and sit inside the limits, but the plate is above the singularity
    with pytest.raises(oh.UnreachableError, match="beyond the parallel singularity") as info:
        oh.ik(model, pose)
    assert info.value.leg is None
    q = oh.ik(model, pose, mode=False)
    assert np.all(np.isfinite(q))


def test_mask_mode_never_returns_stale_values(model):
    poses = np.array([mm_deg(0, 0, -21, 0), mm_deg(0, 0, -40, 0), mm_deg(0, 0, -21, 0)])
    q, ok = oh.ik(model, poses, return_mask=True)
    assert ok.tolist() == [True, False, True]
    assert np.all(np.isnan(q[1]))  # no made-up or previous value for the unreachable pose
    assert np.allclose(q[0], q[2])


def test_batch_error_names_the_index(model):
    poses = np.array([mm_deg(0, 0, -21, 0), mm_deg(0, 0, -40, 0)])
    with pytest.raises(oh.UnreachableError) as info:
        oh.ik(model, poses)
    assert info.value.index == (1,) and "batch index (1,)" in str(info.value)


@pytest.mark.parametrize(
    "bad, fragment",
    [
        ([0.0, 0.0, np.nan, 0.0], "must be finite"),
        ([0.0, 0.0, np.inf, 0.0], "must be finite"),
        ([0.0, 0.0, -0.02], "shape (..., 4)"),
        (np.zeros((3, 5)), "shape (..., 4)"),
        (3.0, "shape (..., 4)"),
        (["a", "b", "c", "d"], "array of numbers"),
    ],
)
def test_bad_input(model, bad, fragment):
    with pytest.raises(ValueError) as info:
        oh.ik(model, bad)
    assert fragment in str(info.value) and "pose" in str(info.value)
