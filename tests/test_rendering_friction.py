"""Coupled linear and torsional slip (issue 13, finding 5): the contact wrench stays inside the elliptical limit
surface of a soft finger, (F_t/(μF_n))² + (τ/τ_max)² ≤ 1 with τ_max = (2/3) μ a F_n (uniform disc; Howe & Cutkosky;
docs/device-facts.md §4 soft.limit, soft.uniform), while the finger slides and twists together."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_haptics.haptics.rendering import FingerContact, Material, Plane, Scene

R8 = 0.008
A = 0.005
MU_S, MU_D = 2.0, 1.8
MAT = Material(500.0, MU_S, MU_D, 0.0)


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _limit_measure(out, mu):
    """(F_t/(μF_n))² + (τ/τ_max)², from the rendered wrench alone (the uniform-disc bound written out here)."""
    fn = out.normal_force
    tau_max = 2.0 / 3.0 * mu * A * fn
    return (out.tangential_force / (mu * fn)) ** 2 + (out.torque_normal / tau_max) ** 2


def _pressed(depth, **kw):
    fc = FingerContact(Scene((Plane(material=MAT),)), [0, 0, 0.02], contact_radius=A, **kw)
    for z in np.linspace(0.02, R8 - depth, 30):
        fc.update([0, 0, z], np.eye(3))
    return fc


def test_regression_sliding_and_twisting_together_stay_on_the_ellipse():
    # the issue: sliding at the cone's edge while twisting at the torsional bound reached 2 (both limits at once)
    depth = 0.002
    fc = _pressed(depth)
    worst = 0.0
    for i in range(1, 400):
        out = fc.update([0.0, 2e-5 * i, R8 - depth], _rz(0.004 * i))
        mu = MU_D if out.sliding else MU_S
        worst = max(worst, _limit_measure(out, mu))
    assert out.sliding and out.twist_sliding  # one contact, one slip state
    assert _limit_measure(out, MU_D) == pytest.approx(1.0, abs=1e-9)  # sliding: on the dynamic ellipse
    assert worst <= 1.0 + 1e-9
    # both parts share the limit: neither reaches its own bound alone
    assert out.tangential_force < MU_D * out.normal_force * 0.999
    assert abs(out.torque_normal) < 2 / 3 * MU_D * A * out.normal_force * 0.999


@given(seed=st.integers(0, 2**31 - 1), depth=st.floats(0.0005, 0.004), slide=st.floats(0.0, 4e-5),
       spin=st.floats(0.0, 0.01))
@settings(max_examples=60, deadline=None)
def test_limit_surface_holds_while_sliding_and_twisting(seed, depth, slide, spin):
    rng = np.random.default_rng(seed)
    fc = _pressed(depth)
    p = np.array([0.0, 0.0, R8 - depth])
    phi = 0.0
    heading = rng.uniform(0, 2 * math.pi)
    for _ in range(300):
        heading += rng.normal(0, 0.3)
        p = p + slide * np.array([math.cos(heading), math.sin(heading), 0.0])
        p[2] = R8 - depth * (1 + 0.3 * math.sin(phi * 7))  # the normal load changes as well
        phi += spin * rng.normal(1.0, 1.0)
        out = fc.update(p, _rz(phi))
        assert out.in_contact
        if out.sliding:
            assert out.twist_sliding
            assert _limit_measure(out, MU_D) <= 1.0 + 1e-9
        else:
            assert _limit_measure(out, MU_S) <= 1.0 + 1e-9


def test_pure_shear_and_pure_torsion_keep_their_own_bounds():
    depth = 0.002
    fn = 500.0 * depth
    fc = _pressed(depth)
    for i in range(1, 300):
        out = fc.update([0.0, 3e-5 * i, R8 - depth], np.eye(3))
    assert out.sliding and out.tangential_force == pytest.approx(MU_D * fn, rel=1e-9) and out.torque_normal == 0.0
    fc = _pressed(depth)
    for i in range(1, 300):
        out = fc.update([0.0, 0.0, R8 - depth], _rz(0.006 * i))
    assert out.twist_sliding and abs(out.torque_normal) == pytest.approx(2 / 3 * MU_D * A * fn, rel=1e-9)
    assert out.tangential_force == pytest.approx(0.0, abs=1e-12)


def test_without_torsional_slip_the_cone_alone_applies():
    # the paper's rendering (no torsional slip): torsion is unbounded and the linear cone is the only limit
    depth = 0.002
    fc = _pressed(depth, torsion_slip=False)
    for i in range(1, 300):
        out = fc.update([0.0, 3e-5 * i, R8 - depth], _rz(0.003 * i))
    assert out.sliding and not out.twist_sliding
    assert out.tangential_force == pytest.approx(MU_D * out.normal_force, rel=1e-9)
    assert _limit_measure(out, MU_D) > 1.0


def test_hertz_contact_radius_grows_with_the_cube_root_of_the_load():
    # with hertz_load F0, the torsional slip torque is (2/3) μ_d a0 (F_n/F0)^⅓ F_n: ∝ F_n^(4/3)
    f0 = 1.0
    torques = {}
    for depth in (0.001, 0.004):
        fc = _pressed(depth, hertz_load=f0)
        for i in range(1, 300):
            out = fc.update([0.0, 0.0, R8 - depth], _rz(0.01 * i))
        fn = 500.0 * depth
        assert out.twist_sliding
        assert abs(out.torque_normal) == pytest.approx(2 / 3 * MU_D * A * (fn / f0) ** (1 / 3) * fn,
                                                       rel=1e-9)
        torques[depth] = abs(out.torque_normal)
    assert torques[0.004] / torques[0.001] == pytest.approx(4 ** (4 / 3), rel=1e-9)
    with pytest.raises(ValueError, match="Hertz reference load"):
        FingerContact(Scene((Plane(),)), [0, 0, 0.02], hertz_load=0.0)
