"""Jacobian against finite differences, singularity measures."""

import numpy as np
import pytest
from hypothesis import given

import origami_haptics as oh
from origami_haptics.mechanism.kinematics import constraint_jacobians, constraint_values

from .conftest import mm_deg, working_poses


def _f(model, pose, q):
    return constraint_values(model, pose, q)


@given(working_poses)
def test_constraint_jacobians_match_central_differences(model, pose):
    q, ok = oh.ik(model, pose, return_mask=True)
    if not ok:
        return
    A, B = constraint_jacobians(model, pose, q)
    h = 1e-7
    A_fd = np.column_stack([(_f(model, pose + h * e, q) - _f(model, pose - h * e, q)) / (2 * h) for e in np.eye(4)])
    B_fd = -np.column_stack([(_f(model, pose, q + h * e) - _f(model, pose, q - h * e)) / (2 * h) for e in np.eye(4)])
    assert np.allclose(A, A_fd, rtol=1e-6, atol=1e-12)
    assert np.allclose(B, np.diag(B_fd), rtol=1e-6, atol=1e-12)
    assert np.allclose(B_fd - np.diag(np.diag(B_fd)), 0, atol=1e-15)  # each leg's constraint sees only its q


@given(working_poses)
def test_jacobian_matches_differences_of_fk(model, pose):
    q, ok = oh.ik(model, pose, return_mask=True)
    if not ok:
        return
    J = oh.jacobian(model, pose)
    h = 1e-6
    cols = []
    for e in np.eye(4):
        cols.append((oh.fk(model, q + h * e, guess=pose) - oh.fk(model, q - h * e, guess=pose)) / (2 * h))
    J_fd = np.column_stack(cols)
    assert np.allclose(J, J_fd, rtol=1e-5, atol=1e-9)


@given(working_poses)
def test_virtual_work(model, pose):
    # τ·q̇ = w·ṗ with τ from joint_torques and ṗ from a finite difference of IK: two independent paths.
    q, ok = oh.ik(model, pose, return_mask=True)
    if not ok:
        return
    rng = np.random.default_rng(0)
    w = rng.normal(size=4) * np.array([1, 1, 1, 0.005])
    pdot = rng.normal(size=4) * np.array([0.01, 0.01, 0.01, 1.0])
    h = 1e-7
    qdot = (oh.ik(model, pose + h * pdot, limits=False) - oh.ik(model, pose - h * pdot, limits=False)) / (2 * h)
    tau = oh.joint_torques(model, pose, w)
    assert tau @ qdot == pytest.approx(w @ pdot, rel=1e-6, abs=1e-12)


def test_motor_jacobian_uses_the_four_bar(model):
    pose = mm_deg(2, -1.5, -21, 10)
    q = oh.ik(model, pose)
    h = 1e-6
    psi = oh.motor_angles(model, q)
    cols = [(oh.fk(model, oh.leg_angles(model, psi + h * e)) - oh.fk(model, oh.leg_angles(model, psi - h * e))) / (2 * h)
            for e in np.eye(4)]
    assert np.allclose(oh.jacobian_motor(model, pose), np.column_stack(cols), rtol=1e-5, atol=1e-9)


def test_parallel_singularity_near_minus_9_5_mm(model):
    # docs/device-facts.md §1: at x = y = θ = 0 a parallel singularity near z ≈ -9.5 mm, condition number > 100 there.
    zs = np.linspace(-0.0120, -0.0085, 351)
    poses = np.column_stack([np.zeros_like(zs), np.zeros_like(zs), zs, np.zeros_like(zs)])
    sm = oh.singularity_measures(model, poses)
    z_sing = zs[np.argmin(np.abs(sm.det_A))]
    assert -0.0100 < z_sing < -0.0090
    assert np.max(sm.condition) > 100
    # det A changes sign across it, and the working region keeps the home sign
    assert np.sign(sm.det_A[0]) == oh.assembly_sign(model) != np.sign(sm.det_A[-1])
    d = oh.distance_to_singularity(model, mm_deg(0, 0, -9.7, 0))
    assert d.converged and abs(d.pose[2] - z_sing) < 2e-5 and d.distance < 5e-4


def test_conditioning_is_good_in_the_working_region(model):
    sm = oh.singularity_measures(model, mm_deg(0, 0, -21, 0))
    assert sm.condition < 3 and sm.det_A > 0.5 and sm.det_B > 0.5


def test_within_half_a_millimetre_of_the_singularity(model):
    # Documented behaviour: FK still round-trips (the other root approaches but stays distinct) and the
    # condition number warns the caller.
    z_sing = oh.distance_to_singularity(model, mm_deg(0, 0, -10.0, 0)).pose[2]
    pose = np.array([0.0, 0.0, z_sing - 5e-4, 0.0])
    q = oh.ik(model, pose)
    assert np.allclose(oh.fk(model, q), pose, atol=1e-9)
    assert oh.singularity_measures(model, pose).condition > 20


def test_jacobian_bad_input(model):
    with pytest.raises(ValueError, match="pose must be finite"):
        oh.jacobian(model, [0, 0, np.inf, 0])
    with pytest.raises(oh.UnreachableError):
        oh.jacobian(model, mm_deg(0, 0, -50, 0))


@given(working_poses)
def test_builtin_jacobian_check(model, pose):
    if not oh.ik(model, pose, return_mask=True)[1]:
        return
    err = oh.check_jacobians(model, pose)
    assert err["A"] < 1e-7 and err["B"] < 1e-7 and err["J"] < 1e-6
