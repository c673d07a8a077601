"""Issue 26 items 7 and 8: one contact disc for the renderer and the simulated fingerpad. Its torsional stiffness,
torsional damping and torsional friction bound are re-derived here by quadrature over the disc (uniform shear
stiffness and uniform pressure), not taken from the code, and the renderer and the plant are both held to them."""

import dataclasses
import math

import numpy as np
import pytest
from scipy import integrate

import origami_haptics as oh
from origami_haptics.haptics import _kernels as RK
from origami_haptics.haptics.rendering import FingerContact, Material, Plane, Scene
from origami_haptics.sim.plant import pack_plant, pad_wrench

R8 = 0.008  # fingertip radius [m]


def _torque_per_twist(k_total: float, a: float) -> float:
    """∫ κ r² dA over a disc with κ = k_total/(πa²): a twist α moves radius r by rα against κ, lever arm r."""
    kappa = k_total / (math.pi * a * a)
    return integrate.dblquad(lambda r, phi: kappa * r**3, 0.0, 2 * math.pi, 0.0, a)[0]


def _friction_torque(mu: float, a: float, fn: float) -> float:
    """∫ μ p r dA with the pad's uniform pressure p = F_n/(πa²) (a flat disc on a linear spring bed)."""
    p = fn / (math.pi * a * a)
    return integrate.dblquad(lambda r, phi: mu * p * r * r, 0.0, 2 * math.pi, 0.0, a)[0]


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _pressed(k, depth, a, **kw):
    fc = FingerContact(Scene((Plane(material=Material(k, 2.0, 1.8, 0.0)),)), [0, 0, 0.02], contact_radius=a,
                       passivity=False, **kw)
    for z in np.linspace(0.02, R8 - depth, 30):
        fc.update([0, 0, z], np.eye(3))
    return fc


def test_renderer_torsional_stiffness_is_the_disc_integral():
    # the reproduction: plane 500 N/m, 4 mm in, twist 0.01 rad; it gave k a² × 0.01 = 1.25e-4 N·m
    k, a, depth, phi = 500.0, 0.005, 0.004, 0.01
    fc = _pressed(k, depth, a)
    out = fc.update([0, 0, R8 - depth], _rz(phi))
    assert not out.twist_sliding
    assert abs(out.torque_normal) == pytest.approx(_torque_per_twist(k, a) * phi, rel=1e-9)  # 6.25e-5 N·m
    assert out.torque_normal < 0  # it resists the twist


def test_plant_and_renderer_agree_on_the_disc():
    # the simulated pad's torsional stiffness and damping (model defaults) are the same integral of its k and c
    fp = oh.default_model().fingerpad
    assert fp.torsional_stiffness == pytest.approx(_torque_per_twist(fp.stiffness, fp.contact_radius), rel=1e-9)
    assert fp.torsional_damping == pytest.approx(_torque_per_twist(fp.damping, fp.contact_radius), rel=1e-9)
    # the renderer with the pad's own k and a renders the pad's k_θ
    fc = _pressed(fp.stiffness, 0.001, fp.contact_radius)
    out = fc.update([0, 0, R8 - 0.001], _rz(0.002))
    assert -out.torque_normal / 0.002 == pytest.approx(fp.torsional_stiffness, rel=1e-9)


def test_stuck_contact_torsional_damping_is_the_disc_integral():
    # a dynamic body's stuck contact: damping c on the relative velocity and, about the normal, the same integral
    out = np.zeros(RK.NOUT)
    c, a, spin = 3.0, 0.005, 2.0
    tau = RK._damp_stuck(out, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, spin, np.zeros(3), np.zeros(3), c, a, a, 1e9, True)
    assert tau == pytest.approx(-_torque_per_twist(c, a) * spin, rel=1e-9)


def test_torsional_friction_bound_is_the_uniform_pressure_integral_in_renderer_and_plant():
    a, depth, k = 0.005, 0.002, 500.0
    fc = _pressed(k, depth, a)
    for i in range(1, 300):  # twist far past the bound
        out = fc.update([0, 0, R8 - depth], _rz(0.004 * i))
    assert out.twist_sliding
    assert abs(out.torque_normal) == pytest.approx(_friction_torque(1.8, a, k * depth), rel=1e-9)
    # the plant's pad: twisted 1.5 rad from its anchor under 2 mm of load, it slips at the same bound
    model = oh.default_model()
    fp = model.fingerpad
    rest = np.array([0.0, 0.0, -0.0235, 0.0])
    pp = pack_plant(model, rest)
    anchor = np.array([0.0, 0.0, 0.0])
    w = np.empty(4)
    assert pad_wrench(pp, rest + np.array([0, 0, 0.002, 1.5]), np.zeros(4), anchor, w)
    assert abs(w[3]) == pytest.approx(_friction_torque(fp.friction, fp.contact_radius, w[2]), rel=1e-9)
    assert w[3] > 0 and anchor[2] > 0  # the turned tactor drags the finger along; the anchor slid after it


def test_one_owner():
    # no module keeps its own copy of the pressure factor: the renderer's and the plant's bounds move together
    import origami_haptics.haptics.contact as C

    assert C.disc_torsion_arm(0.003) == pytest.approx(_friction_torque(1.0, 0.003, 1.0), rel=1e-9)
    assert C.disc_torsion(1580.0, 0.004) == pytest.approx(_torque_per_twist(1580.0, 0.004), rel=1e-9)
    model = oh.default_model()
    wide = dataclasses.replace(model, fingerpad=dataclasses.replace(model.fingerpad, contact_radius=0.003))
    pp = pack_plant(wide, np.array([0.0, 0.0, -0.0235, 0.0]))
    w = np.empty(4)
    pad_wrench(pp, np.array([0.0, 0.0, -0.0215, 1.5]), np.zeros(4), np.zeros(3), w)
    assert abs(w[3]) == pytest.approx(_friction_torque(wide.fingerpad.friction, 0.003, w[2]), rel=1e-9)


# ------------------------------------------------------------------ slip along the limit surface's normal (item 12)


def _closest_on_ellipse(ft, mz, fmax, mmax, k, kth):
    """Brute force: the point of the ellipse (F/fmax)² + (M/mmax)² = 1 nearest the trial in the compliance metric
    ½ ΔF²/k + ½ ΔM²/k_θ, i.e. the wrench whose slip (ΔF/k, ΔM/k_θ) dissipates the most (maximum dissipation);
    dense sampling refined by a bounded scalar search."""
    from scipy.optimize import minimize_scalar

    def dist(a):
        return (ft - fmax * math.cos(a)) ** 2 / k + (mz - mmax * math.sin(a)) ** 2 / kth

    grid = np.linspace(-math.pi, math.pi, 20001)
    a0 = grid[np.argmin([dist(a) for a in grid])]
    a = minimize_scalar(dist, bounds=(a0 - 1e-3, a0 + 1e-3), method="bounded", options={"xatol": 1e-13}).x
    return fmax * math.cos(a), mmax * math.sin(a)


@pytest.mark.parametrize("ft, mz", [(3.0, 0.02), (1.0, 0.05), (5.0, 0.001), (2.5, -0.03)])
def test_slip_is_the_maximum_dissipation_return_in_the_plant(ft, mz):
    model = oh.default_model()
    fp = model.fingerpad
    rest = np.array([0.0, 0.0, -0.0235, 0.0])
    pp = pack_plant(model, rest)
    k, kth = fp.stiffness, fp.torsional_stiffness
    depth = 0.001
    fn = k * depth
    anchor = np.zeros(3)
    pose = rest + np.array([ft / k, 0.0, depth, mz / kth])  # the trial wrench (ft, 0, fn, mz), no velocity
    w = np.empty(4)
    pad_wrench(pp, pose, np.zeros(4), anchor, w)
    fmax, mmax = fp.friction * fn, _friction_torque(fp.friction, fp.contact_radius, fn)
    assert (ft / fmax) ** 2 + (mz / mmax) ** 2 > 1.0  # outside: it slips
    want = _closest_on_ellipse(ft, mz, fmax, mmax, k, kth)
    assert w[0] == pytest.approx(want[0], rel=1e-6, abs=1e-9) and w[3] == pytest.approx(want[1], rel=1e-6, abs=1e-12)
    assert w[1] == 0.0
    # the springs carry the returned wrench: the anchor slid by the slip, which is normal to the ellipse there
    slip = np.array([anchor[0], anchor[2]])
    normal = np.array([w[0] / fmax**2, w[3] / mmax**2])
    assert abs(slip[0] * normal[1] - slip[1] * normal[0]) <= 1e-9 * np.linalg.norm(slip) * np.linalg.norm(normal)


def test_slip_is_the_maximum_dissipation_return_in_the_renderer():
    k, a, depth, mus, mud = 500.0, 0.005, 0.002, 2.0, 1.8
    kth = k * a * a / 2
    fn = k * depth
    for du, phi in ((0.02, 0.9), (0.01, 2.0), (0.03, 0.3)):
        fc = _pressed(k, depth, a)
        out = fc.update([0.0, du, R8 - depth], _rz(phi))  # one tick far outside the static ellipse
        assert out.sliding and out.twist_sliding
        want = _closest_on_ellipse(k * du, kth * phi, mud * fn, _friction_torque(mud, a, fn), k, kth)
        assert out.tangential_force == pytest.approx(want[0], rel=1e-6)
        assert -out.torque_normal == pytest.approx(want[1], rel=1e-6)
