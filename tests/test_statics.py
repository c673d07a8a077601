"""Statics: torques, currents, and force capability against brute force."""

import numpy as np
import pytest
from hypothesis import given

import origami_haptics as oh
from origami_haptics.mechanism.statics import DIRECTIONS, LIMIT_NAMES, leg_torque_limits

from .conftest import mm_deg, working_poses

POSES = [mm_deg(0, 0, -21, 0), mm_deg(2, -1.5, -21, 10), mm_deg(-3, 4, -26, -15)]


@given(working_poses)
def test_currents_round_trip(model, pose):
    if not oh.ik(model, pose, return_mask=True)[1]:
        return
    w = np.array([0.3, -0.2, 1.0, 0.002])
    for flow in ("motoring", "backdriving"):
        i = oh.motor_currents(model, pose, w, power_flow=flow)
        assert np.allclose(oh.wrench_from_currents(model, pose, i, power_flow=flow), w, rtol=1e-10)


def test_efficiency_direction(model):
    pose, w = POSES[0], np.array([0, 0, 1.0, 0])
    i_m = oh.motor_currents(model, pose, w, power_flow="motoring")
    i_b = oh.motor_currents(model, pose, w, power_flow="backdriving")
    assert np.allclose(i_b / i_m, model.gearhead.efficiency**2)
    with pytest.raises(ValueError, match="power_flow"):
        oh.motor_currents(model, pose, w, power_flow="sideways")


def test_current_chain_by_hand(model):
    pose, w = POSES[1], np.array([0.5, 0.1, 1.0, 0.001])
    tau_q = oh.joint_torques(model, pose, w)
    q = oh.ik(model, pose)
    rate = oh.motor_angle_rate(model, q)
    i = oh.motor_currents(model, pose, w)
    n, eta, kt = model.gearhead.ratio, model.gearhead.efficiency, model.motor.torque_constant
    assert np.allclose(i, tau_q / rate / (n * eta) / kt)


@pytest.mark.parametrize("pose", POSES)
def test_capability_against_brute_force(model, pose):
    cap = oh.force_capability(model, pose)
    J = oh.jacobian(model, pose)
    limits = leg_torque_limits(model, oh.ik(model, pose))
    rng = np.random.default_rng(1)
    u = rng.normal(size=(20000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    for k in range(len(cap.limit_names)):
        # brute force: scale each direction until the first leg hits its limit
        tau_per_unit = u @ J[:3, :]  # (n, 4)
        f = np.min(limits[k] / np.abs(tau_per_unit), axis=1)
        assert cap.isotropic_force[k] <= f.min() + 1e-12
        assert cap.isotropic_force[k] == pytest.approx(f.min(), rel=2e-2)
        assert cap.peak_force[k] >= f.max() - 1e-12
        assert cap.peak_force[k] == pytest.approx(f.max(), rel=2e-2)
        # the directional numbers: the force along ±x… really is feasible and 0.1 % more is not
        for j, d in enumerate(np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])):
            F = cap.directional_force[k, j] * d
            tau = J.T @ np.r_[F, 0]
            assert np.all(np.abs(tau) <= limits[k] * (1 + 1e-9))
            assert np.any(np.abs(J.T @ np.r_[1.001 * F, 0]) > limits[k])
        tau = J.T @ np.array([0, 0, 0, cap.torque[k, 0]])
        assert np.all(np.abs(tau) <= limits[k] * (1 + 1e-9))


def test_each_limit_is_reported_and_combined_is_the_tightest(model):
    cap = oh.force_capability(model, POSES[0])
    assert cap.limit_names == LIMIT_NAMES + ("combined",)
    assert np.allclose(cap.directional_force[-1], np.min(cap.directional_force[:3], axis=0))
    # with the paper's numbers the 0.1 A amplifier limit binds (0.228 A motor, 10 mN·m gearhead are looser)
    assert np.allclose(cap.directional_force[-1], cap.directional_force[0])
    row = cap.row("combined")
    assert set(row) >= {f"F{d}" for d in DIRECTIONS} | {"Mz+", "Mz-", "isotropic", "peak"}


def test_symmetric_pose_capability_is_symmetric(model):
    cap = oh.force_capability(model, POSES[0])
    f = cap.directional_force[-1]
    assert f[0] == pytest.approx(f[1]) and f[2] == pytest.approx(f[3])
    # y force is larger than x force: the plate is a rectangle (paper Section V)
    assert f[2] > f[0]
