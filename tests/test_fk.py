"""Forward kinematics: all solutions, device mode, round trips, special poses, tracking."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import origami_haptics as oh
from origami_haptics.mechanism.kinematics import (
    constraint_jacobians,
    FK_RESIDUAL_TOL,
    TrackStatus,
    newton_polish,
    constraint_residuals,
    pose_distance,
)

from origami_haptics.mechanism import _fk_kernels as FK
from origami_haptics.mechanism.compiled import compiled

from .conftest import mm_deg, working_poses


@given(working_poses)
def test_fk_of_ik_is_identity(model, pose):
    q, ok = oh.ik(model, pose, return_mask=True)
    if not ok:
        return
    p = oh.fk(model, q)
    assert np.max(np.abs(p[:3] - pose[:3])) < 1e-12
    assert abs(p[3] - pose[3]) < 1e-12


@given(st.lists(st.floats(np.radians(30), np.radians(84)), min_size=4, max_size=4))
def test_ik_of_fk_is_identity(model, qlist):
    q = np.array(qlist)
    try:
        p = oh.fk(model, q)
    except oh.ForwardKinematicsError:
        return  # these leg angles do not assemble in the device's mode
    q2 = oh.ik(model, p, limits=False)
    assert np.max(np.abs(q2 - q)) < 1e-10


@given(working_poses)
def test_every_solution_meets_the_constraints_and_the_device_mode_is_among_them(model, pose):
    q, ok = oh.ik(model, pose, return_mask=True)
    if not ok:
        return
    sols = oh.fk_all(model, q)
    assert 1 <= sols.shape[0] <= 8
    res = np.abs(constraint_residuals(model, sols, np.broadcast_to(q, sols.shape)))
    assert np.max(res) <= FK_RESIDUAL_TOL
    assert np.min(pose_distance(model.geometry, sols, pose)) < 1e-12
    # sorted by z and free of duplicates
    assert np.all(np.diff(sols[:, 2]) >= 0)
    if sols.shape[0] > 1:
        d = pose_distance(model.geometry, sols[:, None, :], sols[None, :, :])
        assert np.min(d[~np.eye(len(sols), dtype=bool)]) > 1e-8


def _brute_force(model, q, n=2000, seed=0):
    """Every solution Newton finds from many random starts (independent of the polynomial)."""
    rng = np.random.default_rng(seed)
    p0 = np.column_stack(
        [rng.uniform(-0.04, 0.04, n), rng.uniform(-0.04, 0.04, n), rng.uniform(-0.06, 0.03, n), rng.uniform(-np.pi, np.pi, n)]
    )
    p, r = newton_polish(model, p0, np.tile(q, (n, 1)), max_iter=60)
    p = p[r < 1e-10]
    p[:, 3] = (p[:, 3] + np.pi) % (2 * np.pi) - np.pi
    out = []
    for s in p:
        if all(pose_distance(model.geometry, s, o) > 1e-7 for o in out):
            out.append(s)
    return np.array(out)


@pytest.mark.parametrize(
    "q_deg",
    [
        [74.42547] * 4,  # home: the symmetric pose where the published elimination divides by zero
        [45.697555] * 4,
        [60.0] * 4,
        [48.719949, 50.230104, 50.097394, 37.654279],
        [49.235231, 45.933010, 66.349650, 77.398790],
        [40.0, 70.0, 55.0, 35.0],
        [60.0, 60.0, 60.000001, 60.0],  # just off the symmetric pose: two nearby roots of the polynomial
    ],
)
def test_fk_all_finds_every_solution_newton_can_find(model, q_deg):
    q = np.radians(q_deg)
    ours = oh.fk_all(model, q)
    brute = _brute_force(model, q)
    assert ours.shape[0] == brute.shape[0]
    for b in brute:
        assert np.min(pose_distance(model.geometry, ours, b)) < 1e-9


def test_symmetric_home_pose_has_the_mirror_solution(model):
    q = np.radians([74.42547] * 4)
    sols = oh.fk_all(model, q)
    home = oh.fk(model, q)
    assert np.allclose(home, [0, 0, -0.031, 0], atol=1e-8)
    # the mirror image about the arms' plane: same x, y, θ; z reflected about A_z = -L sin q
    a_z = -model.geometry.arm_length * np.sin(q[0])
    assert any(np.allclose(s, [0, 0, 2 * a_z - home[2], 0], atol=1e-9) for s in sols)


def test_reference_second_solution(model):
    # docs/device-facts.md §7: for (2, -1.5, -21, 10) the other real root is near (0.38, -0.24, -3.95, 1.9)
    q = oh.ik(model, mm_deg(2, -1.5, -21, 10))
    sols = oh.fk_all(model, q)
    assert sols.shape[0] == 2
    other = sols[1] * np.array([1e3, 1e3, 1e3, 180 / np.pi])
    assert np.allclose(other, [0.38, -0.24, -3.95, 1.9], atol=0.01)


@pytest.mark.parametrize("theta_deg", [180.0, 179.999, -179.99, -179.0, 178.0, -178.0, 90.0])
def test_rotation_near_half_turn(model, theta_deg):
    # t = tan(θ/2) goes to infinity at ±180°: the reversed polynomial must take over.
    pose = mm_deg(0.0, 0.0, -18.0, theta_deg)
    # Such rotations need leg angles beyond the range in which this device's four-bar closes, which the public
    # functions refuse (a real device cannot be there): the algorithm itself is tested through its kernels.
    q, ok = oh.ik(model, pose, limits=False, mode=False, return_mask=True)
    assert ok
    gp = compiled(model).geometry
    out = np.empty((8, 4))
    n = FK.fk_all_one(gp, q, out, np.empty(8), np.empty(8))
    assert np.min(pose_distance(model.geometry, out[:n], pose)) < 1e-10
    pick = np.empty((1, 4))
    assert FK.fk_pick_into(gp, q.reshape(1, 4), pose.reshape(1, 4), 1.0, False, pick) == -1
    assert pose_distance(model.geometry, pick[0], pose) < 1e-10
    lo, hi = compiled(model).leg_range
    if np.any((q < lo) | (q > hi)):
        with pytest.raises(oh.InputError, match="geometric range of a leg angle"):
            oh.fk_all(model, q)


def test_fk_guess_picks_the_nearest(model):
    q = oh.ik(model, mm_deg(2, -1.5, -21, 10))
    sols = oh.fk_all(model, q)
    assert np.allclose(oh.fk(model, q, guess=sols[1] + 1e-4), sols[1])
    assert np.allclose(oh.fk(model, q, guess=sols[0] + 1e-4), sols[0])


def test_fk_batch(model):
    poses = np.array([mm_deg(2, -1.5, -21, 10), mm_deg(-4, 5, -25, -20), mm_deg(0, 0, -31, 0)])
    q = oh.ik(model, poses)
    assert np.allclose(oh.fk(model, q), poses, atol=1e-12)
    sols = oh.fk_all_batch(model, q.reshape(3, 1, 4))
    assert sols.poses.shape == (3, 1, 8, 4) and sols.count.shape == (3, 1)
    assert np.all(np.isnan(sols.poses[0, 0, sols.count[0, 0]:]))


def test_no_solution_raises(model):
    # opposite legs at the two ends of the limits: each four-bar closes, but the plate cannot span the arms
    q = np.radians([27.0, 87.0, 27.0, 87.0])
    with pytest.raises(oh.ForwardKinematicsError, match="no real pose"):
        oh.fk(model, q)
    assert oh.fk_all(model, q).shape == (0, 4)


def test_fk_bad_input(model):
    with pytest.raises(ValueError, match="q must be finite"):
        oh.fk(model, [0.5, 0.5, np.nan, 0.5])
    with pytest.raises(ValueError, match="shape"):
        oh.fk_all(model, np.zeros((2, 4)))


@given(working_poses, st.tuples(*[st.floats(-1e-3, 1e-3)] * 4))
def test_tracking_matches_the_polynomial(model, pose, dq):
    q0, ok0 = oh.ik(model, pose, return_mask=True)
    if not ok0:
        return
    q1 = q0 + np.array(dq)
    p, status = oh.fk_track(model, q1, pose)
    ref = oh.fk(model, q1, guess=pose)
    assert np.allclose(p, ref, atol=1e-12)
    assert status == TrackStatus.NEWTON


def test_tracker_follows_a_trajectory_and_falls_back_on_a_jump(model):
    t = np.linspace(0, 1, 200)
    traj = np.column_stack([3e-3 * np.sin(2 * np.pi * t), 3e-3 * np.cos(2 * np.pi * t) - 1e-3,
                            -0.024 + 3e-3 * np.sin(4 * np.pi * t), np.radians(15) * np.sin(2 * np.pi * t)])
    qs = oh.ik(model, traj)
    tr = oh.FKTracker(model, traj[0])
    for p, q in zip(traj, qs):
        assert np.allclose(tr.update(q), p, atol=1e-12)
    assert tr.fallbacks == 0
    # A jump across the workspace: Newton from far away must not be trusted blindly.
    far = oh.ik(model, mm_deg(-4, 5, -25, -20))
    tr2 = oh.FKTracker(model, mm_deg(0, 0, -5.0, 0))  # a previous pose beyond the singularity
    p = tr2.update(far)
    assert np.max(np.abs(constraint_residuals(model, p, far))) < 1e-9


def test_tracking_falls_back_when_newton_fails(model):
    q = oh.ik(model, mm_deg(2, -1.5, -21, 10))
    start = mm_deg(30, -30, 20, 150)  # nowhere near a solution: Newton does not converge in its few iterations
    p, status = oh.fk_track(model, q, start)
    assert status == TrackStatus.FALLBACK
    assert np.allclose(p, oh.fk(model, q, guess=start))


def test_tracking_refuses_to_cross_the_singularity(model):
    # From just above the parallel singularity, the leg angles of a pose just below it: Newton could slide across,
    # which would change det A's sign; the tracker must then answer from the polynomial instead.
    z_sing = oh.distance_to_singularity(model, mm_deg(0, 0, -9.7, 0)).pose[2]
    below = np.array([0.0, 0.0, z_sing - 2e-4, 0.0])
    above = np.array([0.0, 0.0, z_sing + 2e-4, 0.0])
    q = oh.ik(model, below)
    p, status = oh.fk_track(model, q, above)
    d_prev = np.linalg.det(constraint_jacobians(model, above, oh.ik(model, above, mode=False))[0])
    d_new = np.linalg.det(constraint_jacobians(model, p, q)[0])
    assert status == TrackStatus.FALLBACK or np.sign(d_prev) == np.sign(d_new)
    assert np.max(np.abs(constraint_residuals(model, p, q))) < 1e-9
