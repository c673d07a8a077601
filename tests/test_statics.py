"""Statics: torques, currents, and force capability against brute force."""

import numpy as np
import pytest
from hypothesis import given

import origami_haptics as oh
from origami_haptics.mechanism.statics import DIRECTIONS, LIMIT_NAMES, friction_output_torque, leg_torque_limits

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


def test_dry_friction_acts_before_the_gearhead(model):
    """Issue 26 item 11, derived here from the data-sheet figures and finite differences, not from statics: the
    motor's dry friction τ_c is the no-load current's torque on the motor shaft, τ_c = k_t (U − k_t ω₀)/R, and it
    passes through the gear with the motor torque, so the friction-aware output torque at the 0.1 A limit is
    η N (k_t i − τ_c) (not η N k_t i − N τ_c). With the current limit binding on every leg at the neutral pose the
    capability along each axis is min_k τ_k / |J[:, k]·u| with τ_k that output torque times |dψ_k/dq_k|."""
    m = model
    kt, n, eta, i = m.motor.torque_constant, m.gearhead.ratio, m.gearhead.efficiency, m.amplifier.current_limit
    w0 = 17500 * 2 * np.pi / 60  # no-load speed, 17 500 rpm (docs/device-facts.md §3)
    tau_c = kt * (3.0 - kt * w0) / 8.92  # 3 V nominal, 8.92 Ω
    pose = np.array(m.limits.neutral_pose)
    q = oh.ik(m, pose)
    h = 1e-7
    dq_dp = np.array([(oh.ik(m, pose + h * e) - oh.ik(m, pose - h * e)) / (2 * h) for e in np.eye(4)]).T
    J = np.linalg.inv(dq_dp)  # dp/dq
    rate = np.array([(oh.motor_angles(m, q + h * e) - oh.motor_angles(m, q - h * e))[k] / (2 * h)
                     for k, e in enumerate(np.eye(4))])
    tau = eta * n * (kt * i - tau_c) * np.abs(rate)
    assert np.all(eta * n * (kt * i - tau_c) < m.gearhead.max_continuous_torque)  # the current limit binds
    row = oh.force_capability(m, pose, friction=True).row("combined")
    for j, (key, axis) in enumerate((("F+x", 0), ("F+y", 1), ("F+z", 2))):
        assert row[key] == pytest.approx(np.min(tau / np.abs(J[axis, :])), rel=1e-5)
    assert row["Mz+"] == pytest.approx(np.min(tau / np.abs(J[3, :])), rel=1e-5)
    # the figures (recomputed by hand from first principles): 1.058 / 1.399 / 1.553 N, 9.26 N·mm
    assert [round(row[k], 3) for k in ("F+x", "F+y", "F+z")] == [1.058, 1.399, 1.553]
    assert round(row["Mz+"] * 1e3, 2) == 9.26
    # backdriven, the load turns the motor against its friction through the gear's losses: N τ_c / η
    assert friction_output_torque(m, "backdriving") == pytest.approx(n * tau_c / eta, rel=1e-3)
