"""Friction-aware force capability (issue 13 finding 6), derived independently by finite differences of IK."""

import math

import numpy as np
import pytest

import origami_haptics as oh
from origami_haptics.mechanism.fourbar import motor_angles
from origami_haptics.mechanism.statics import force_capability


def _motor_torque_per_unit(model, pose, direction):
    """Gearhead output torque per leg [N·m] per unit wrench component, by virtual work with ψ(p) differentiated
    numerically: τ_ψ = (∂ψ/∂p)⁻ᵀ e, i.e. solve (∂ψ/∂p)ᵀ τ = e."""
    h = np.array([1e-7, 1e-7, 1e-7, 1e-6])
    D = np.empty((4, 4))
    for j in range(4):
        dp = np.zeros(4)
        dp[j] = h[j]
        D[:, j] = (motor_angles(model, oh.ik(model, pose + dp)) - motor_angles(model, oh.ik(model, pose - dp))) / (2 * h[j])
    e = np.zeros(4)
    e[direction] = 1.0
    return np.linalg.solve(D.T, e)  # power: τ·ψ̇ = w·ṗ


@pytest.mark.parametrize("label", ["neutral_pose", "home_pose"])
def test_friction_aware_capability_from_first_principles(model, label):
    pose = np.array(getattr(model.limits, label))
    m, g = model.motor, model.gearhead
    # maxon/authors' figures (docs/device-facts.md §3), written out here: η N k_t i_max, and the dry friction on the
    # motor shaft, before the gear, so η N (k_t i_max − τ_c) at the output (issue 26 item 11)
    out_free = 0.68 * 57.385 * 1.56e-3 * 0.1
    tau_c = 1.56e-3 * (3.0 - 1.56e-3 * 17500 * 2 * math.pi / 60) / 8.92
    out_fric = 0.68 * 57.385 * (1.56e-3 * 0.1 - tau_c)
    assert 0.15 < 0.68 * 57.385 * tau_c / out_free < 0.17  # 16 % of the 0.1 A torque
    free = force_capability(model, pose).row("combined")
    fric = force_capability(model, pose, friction=True).row("combined")
    for j, key in ((0, "F+x"), (1, "F+y"), (2, "F+z"), (3, "Mz+")):
        per = np.abs(_motor_torque_per_unit(model, pose, j))
        # the amplifier limit binds for these poses (0.1 A is below 0.228 A, and 6.09 mN·m below 10 mN·m)
        assert math.isclose(free[key], out_free / per.max(), rel_tol=1e-5)
        assert math.isclose(fric[key], out_fric / per.max(), rel_tol=1e-5)
    assert m.coulomb_friction > 0 and g.efficiency == 0.68


def test_friction_aware_neutral_capability_is_near_table_ii(model):
    fric = force_capability(model, np.array(model.limits.neutral_pose), friction=True).row("combined")
    # paper Table II: x 1.05, y 1.25/1.61, z 1.39 N, Mz 5.6/8.2 N·mm. With the friction before the gearhead
    # (η N (k_t i − τ_c)) the model gives 1.06 / 1.40 / 1.55 N, 9.26 N·mm: x and y within the spread, z 12 % and
    # Mz 13 % above the largest measured value (the model has no origami compliance or leg-finger contact)
    assert 0.9 < fric["F+x"] < 1.1 and 1.2 < fric["F+y"] < 1.65 and 1.3 < fric["F+z"] < 1.6
    assert 5.0e-3 < fric["Mz+"] < 9.5e-3
    free = force_capability(model, np.array(model.limits.neutral_pose)).row("combined")
    # the frictionless figure overshoots by k_t i / (k_t i − τ_c) − 1 = 19 %
    assert free["F+z"] > 1.15 * fric["F+z"]


def test_backdriven_friction_helps_holding(model):
    pose = np.array(model.limits.neutral_pose)
    a = force_capability(model, pose, power_flow="backdriving").row("amplifier current limit")
    b = force_capability(model, pose, power_flow="backdriving", friction=True).row("amplifier current limit")
    assert b["F+z"] > a["F+z"]
