"""Fingerpad physics (issue 13 findings 1 and 2): every derived number of the model re-derived here, and the
unilateral, friction-limited pad of the simulated plant."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate

import origami_haptics as oh
from origami_haptics.control.pipeline import PoseCommander
from origami_haptics.sim.closed_loop import closed_loop
from origami_haptics.sim.plant import SimulatedPlant, pack_plant, pad_wrench

# ------------------------------------------------------------------------- every stored derived value, re-derived


def _disc_torque_per_twist(k_total: float, a: float) -> float:
    """Torque per unit twist of a disc whose total shear stiffness is k_total, by 2-D quadrature (no closed form)."""
    kappa = k_total / (math.pi * a * a)  # stiffness per area
    val, _ = integrate.dblquad(lambda r, phi: kappa * r * r * r, 0.0, 2 * math.pi, 0.0, a)  # ∫ κ r² dA, dA = r dr dφ
    return val


def test_fingerpad_torsion_is_the_disc_integral():
    fp = oh.default_model().fingerpad
    # docs/device-facts.md §4: k = 1580 N/m, a = 5 mm; k a²/2 = 1.975e-2 N·m/rad
    assert fp.stiffness == 1580.0 and fp.contact_radius == 0.005
    assert math.isclose(fp.torsional_stiffness, _disc_torque_per_twist(1580.0, 0.005), rel_tol=1e-9)
    assert math.isclose(fp.torsional_stiffness, 1.975e-2, rel_tol=1e-12)
    # the same integral turns the translational damping into the torsional one
    assert math.isclose(fp.torsional_damping, _disc_torque_per_twist(fp.damping, 0.005), rel_tol=1e-9)


def test_motor_dry_friction_is_the_no_load_loss():
    m = oh.default_model().motor
    # maxon data (docs §3): U = 3 V, R = 8.92 Ω, k_t = 1.56 mN·m/A, n0 = 17 500 rpm. No-load current
    # I0 = (U − k_t ω0)/R; the friction torque it balances is k_t I0
    w0 = 17500 * 2 * math.pi / 60
    i0 = (3.0 - 1.56e-3 * w0) / 8.92
    assert math.isclose(m.coulomb_friction, 1.56e-3 * i0, rel_tol=1e-12)
    assert 0.015 < i0 < 0.017  # 15.8 mA: before the gear, so η N k_t I0 = 0.96 mN·m at the output, 16 % of η N k_t 0.1 A


def test_plate_and_leg_inertia_from_their_stated_mass_distribution():
    mech = oh.default_model().mechanism
    # 4 g uniformly over a 31.8 × 27.4 mm rectangle, about its centre: ∫ ρ (x² + y²) dA
    w, h, mass = 0.0318, 0.0274, 0.004
    rho = mass / (w * h)
    val, _ = integrate.dblquad(lambda y, x: rho * (x * x + y * y), -w / 2, w / 2, -h / 2, h / 2)
    assert math.isclose(mech.plate_inertia, val, rel_tol=0.01)  # stored to 2 digits
    # 1.5 g per leg: 0.75 g as a uniform arm of length L about its end (∫ λ s² ds), 0.75 g as rods at radius L
    L = 0.0175
    arm, _ = integrate.quad(lambda s: 0.00075 / L * s * s, 0.0, L)
    assert math.isclose(mech.leg_inertia, arm + 0.00075 * L * L, rel_tol=0.02)


def test_every_derived_field_has_a_derivation_here():
    """A new field documented as derived must get its re-derivation in this file (or the list below says where)."""
    tested = {("fingerpad", "torsional_stiffness"), ("fingerpad", "torsional_damping"), ("motor", "coulomb_friction"),
              ("mechanism", "plate_inertia"), ("mechanism", "leg_inertia"),
              ("limits", "neutral_pose"),  # re-derived from the workspace analysis in tests/test_workspace.py
              ("fourbar", "assembly")}  # test_fourbar_assembly_is_the_home_branch below
    model = oh.default_model()
    derived = set()
    for sec in ("geometry", "limits", "fourbar", "motor", "gearhead", "encoder", "amplifier", "daq", "controller",
                "mechanism", "fingerpad"):
        for f in dataclasses.fields(getattr(model, sec)):
            if "derived" in f.metadata["source"]:
                derived.add((sec, f.name))
    assert derived == tested


def test_fourbar_assembly_is_the_home_branch():
    from origami_haptics.mechanism.fourbar import motor_angles

    model = oh.default_model()
    psi = motor_angles(model, np.full(4, math.radians(74.42547)))
    assert np.allclose(np.degrees(psi), 83.211, atol=2e-3)  # docs/device-facts.md §7 ref.fb0


# ------------------------------------------------------------------------- the pad law


def _pp(model, rest=(0.0, 0.0, -0.0235, 0.0)):
    return pack_plant(model, np.array(rest))


REST = np.array([0.0, 0.0, -0.0235, 0.0])


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-3e-3, 3e-3), min_size=4, max_size=4), st.lists(st.floats(-0.05, 0.05), min_size=4, max_size=4),
       st.lists(st.floats(-3e-3, 3e-3), min_size=3, max_size=3), st.sampled_from(["frictional", "bonded"]))
def test_pad_pushes_never_pulls_and_stays_in_its_limit_surface(d, v, anc, contact):
    model = oh.default_model()
    model = dataclasses.replace(model, fingerpad=dataclasses.replace(model.fingerpad, contact=contact))
    pp = _pp(model)
    pose = REST + np.array(d[:3] + [d[3] * 100])  # θ up to ±0.3 rad
    anchor = np.array([REST[0] + anc[0], REST[1] + anc[1], REST[3] + anc[2] * 100])
    a0 = anchor.copy()
    out = np.empty(4)
    touching = pad_wrench(pp, pose, np.array(v), anchor, out)
    assert out[2] >= 0.0  # never a pull
    if not touching:
        assert np.all(out == 0.0)  # no shear or torsion without normal load
        return
    fp = model.fingerpad
    if contact == "bonded":
        assert np.all(anchor == a0)  # a bonded pad never slips
    else:
        mu, fn = fp.friction, out[2]
        m_max = 2 / 3 * mu * fp.contact_radius * fn
        s2 = (out[0] ** 2 + out[1] ** 2) / (mu * fn) ** 2 + out[3] ** 2 / m_max**2
        assert s2 <= 1 + 1e-9
        if np.any(anchor != a0):  # it slid: then exactly on the limit surface, springs carrying that load
            assert math.isclose(s2, 1.0, rel_tol=1e-9)
            assert np.allclose(out[[0, 1]], fp.stiffness * (pose[:2] - anchor[:2]), atol=1e-12)
            assert math.isclose(out[3], fp.torsional_stiffness * (pose[3] - anchor[2]), abs_tol=1e-15)


def test_pad_torsion_is_k_a2_over_2_times_the_twist():
    model = oh.default_model()
    pp = _pp(model)
    out = np.empty(4)
    alpha = math.radians(5)
    pose = REST + np.array([0.0, 0.0, 0.002, alpha])  # 2 mm in: F_n = 3.16 N, M_max = 21.1 N·mm, sticking
    pad_wrench(pp, pose, np.zeros(4), np.array([REST[0], REST[1], REST[3]]), out)
    assert math.isclose(out[3], 1580.0 * 0.005**2 / 2 * alpha, rel_tol=1e-12)  # 1.72 N·mm at 5°
    assert math.isclose(out[2], 1580.0 * 0.002, rel_tol=1e-12)


def test_twisting_an_unloaded_pad_gives_nothing():
    model = oh.default_model()
    pp = _pp(model)
    out = np.empty(4)
    anchor = np.array([0.0, 0.0, 0.0])
    pad_wrench(pp, REST + np.array([0.001, 0.001, -1e-4, 0.3]), np.zeros(4), anchor, out)
    assert np.all(out == 0.0)
    assert np.allclose(anchor, [0.001, 0.001, 0.3])  # a frictional pad touches down afresh where it is


# ------------------------------------------------------------------------- through the closed loop


def _replay(model, result):
    """The demo's desired wrench through the command mapping, PID and plant with the pad, as the demos do."""
    from origami_haptics.mechanism.fourbar import motor_angles

    cmd = PoseCommander(model)
    targets = cmd.project(np.array([cmd.pose_for_wrench(w) for w in result.desired]))
    psi = motor_angles(model, oh.ik(model, targets))
    neutral = np.array(model.limits.neutral_pose)
    plant = SimulatedPlant(model, neutral, fingerpad_rest=neutral)
    return closed_loop(model, plant, psi)


@pytest.fixture(scope="module")
def surface_replay():
    from origami_haptics.experiments.demos import run_surface_demo

    model = oh.default_model()
    res = run_surface_demo(model)
    return model, res, _replay(model, res)


def test_the_surface_demo_never_pulls_the_finger(surface_replay):
    model, res, run = surface_replay
    assert run.completed
    w = run.fingerpad_wrench
    neutral = np.array(model.limits.neutral_pose)
    # the tactor does leave the pad (the release at 10 s; a bilateral pad pulled with 0.55 N there)...
    assert np.min(run.pose[:, 2] - neutral[2]) < 0.0
    # ...but the finger is never pulled, and out of contact there is no shear or torsion
    assert np.all(w[:, 2] >= 0.0)
    off = w[:, 2] == 0.0
    assert off.any() and np.all(w[off] == 0.0)


def test_the_surface_demo_delivers_the_rendered_torsion(surface_replay):
    model, res, run = surface_replay
    twist = (res.t >= 6.0) & (res.t < 10.0)
    want = np.max(np.abs(res.rendered[twist, 3]))
    got = np.max(np.abs(run.fingerpad_wrench[twist, 3]))
    # the rendering asks for k a²/2 × 40° = 4.4 N·mm (500 N/m, a = 5 mm, the uniform disc; below its friction bound
    # (2/3) μ a F_n; the clip rule commands less: the normal force too)
    assert want > 4e-3
    # with the 10× too soft pad the device delivered 0.99 N·mm; now the twist reaches 0.26 of the 0.30 rad target
    # and the torque is capped by the skin's friction limit at the normal force the sagging position loop achieves
    assert got > 3e-3


def test_no_force_after_release(model):
    """Pressed in, sheared and twisted, then the tactor is taken back past the pad's rest: nothing remains."""
    neutral = np.array(model.limits.neutral_pose)
    plant = SimulatedPlant(model, neutral, fingerpad_rest=neutral)
    cmd = PoseCommander(model)
    press = cmd.motor_targets(neutral + np.array([0.0005, 0.0005, 0.0015, 0.1]))
    back = cmd.motor_targets(neutral + np.array([0.0, 0.0, -0.0005, 0.0]))
    n = int(0.4 * model.controller.rate)
    run = closed_loop(model, plant, np.vstack([np.tile(press, (n, 1)), np.tile(back, (n, 1))]))
    assert run.completed
    w = run.fingerpad_wrench
    assert w[n - 1, 2] > 1.0 and abs(w[n - 1, 3]) > 5e-4 and np.hypot(*w[n - 1, :2]) > 0.3
    assert np.all(w[-int(0.1 * model.controller.rate):] == 0.0)
    assert np.all(plant.fingerpad_wrench() == 0.0)


def test_the_pad_wrench_now_is_the_pad_law_at_the_state_and_moves_nothing(model):
    """Plant.fingerpad_wrench (one compiled call) = pad_wrench at the tactor's pose and velocity ṗ = (dp/dψ) ω_link,
    on copies: the state, the anchor included, is the same after the call (a study logs it every tick)."""
    from origami_haptics.sim import plant as P

    neutral = np.array(model.limits.neutral_pose)
    plant = SimulatedPlant(model, neutral, fingerpad_rest=neutral + np.array([0.0003, -0.0002, -0.001, 0.05]))
    plant.state[P._WM : P._WM + 4] = plant.state[P._WL : P._WL + 4] = [3.0, -2.0, 1.0, 2.5]  # moving, so ṗ ≠ 0
    before = plant.state.copy()
    got = plant.fingerpad_wrench()
    np.testing.assert_array_equal(plant.state, before)
    pose, anchor, want = before[P._POSE : P._POSE + 4].copy(), before[P._ANC : P._ANC + 3].copy(), np.zeros(4)
    pdot = P.jacobian_rate(plant.pp, plant.fbp, plant.gp, before)
    assert np.all(np.isfinite(pdot)) and np.any(np.abs(pdot) > 1e-4)
    assert pad_wrench(plant.pp, pose, pdot, anchor, want)
    np.testing.assert_array_equal(got, want)
    assert got[2] > 1.0
    plant.set_fingerpad(False)
    assert np.all(plant.fingerpad_wrench() == 0.0)
