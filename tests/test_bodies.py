"""Dynamic rigid bodies: free motion conserves momentum, contact only removes energy, fingers push bodies the
right way, and the world's compiled tick renders exactly like a lone FingerContact."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_haptics.haptics.bodies import RigidBody, World
from origami_haptics.haptics.rendering import Box, FingerContact, Material, Plane, Scene, Sphere

DT = 1 / 1900


@given(st.lists(st.floats(-3, 3), min_size=3, max_size=3), st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3))
@settings(max_examples=25)
def test_free_body_conserves_momentum(spin, vel):
    b = RigidBody(Box((0, 0, 1.0), (0.03, 0.02, 0.01)), mass=0.1, velocity=np.array(vel),
                  angular_velocity=np.array(spin), angular_damping=0.0)
    w = World([], [b], gravity=0.0)
    I_body = b.par[1:4]

    def L():
        R = b.rotation
        return R @ (I_body * (R.T @ b.spin))

    L0, p0, e0 = L(), b.mass * b.linear_velocity, b.energy(0.0)
    for _ in range(400):
        w.step(DT)
    assert np.allclose(b.mass * b.linear_velocity, p0, atol=1e-12)
    # torque-free, undamped: L is a constant of the motion (the splitting keeps it to rounding) and the energy too
    # (the symplectic step keeps it to O(Δt²) without drift; explicit Euler gained 0.82 % in 2 s)
    assert np.linalg.norm(L() - L0) <= 1e-11 * max(np.linalg.norm(L0), 1e-9) + 1e-15
    assert abs(b.energy(0.0) - e0) <= 1e-6 * max(e0, 1e-12) + 1e-15


def test_free_rotation_follows_eulers_equations_and_keeps_its_invariants():
    """Issue 26 item 12. Independent: Euler's equations I ω̇_b = (I ω_b) × ω_b integrated by scipy (rtol 1e-12) for
    an asymmetric box spinning near its intermediate axis (the tumbling case, the hardest for a step), against the
    body's spin in body axes after 2 s; and the two invariants, L in the world and ½ ω·I ω, over 2 s and 20 s."""
    from scipy.integrate import solve_ivp

    b = RigidBody(Box((0, 0, 1.0), (0.03, 0.02, 0.01)), mass=0.1, angular_velocity=np.array([0.05, 4.0, 0.1]),
                  angular_damping=0.0)
    w = World([], [b], gravity=0.0)
    I = b.par[1:4]
    R0 = b.rotation
    wb0 = R0.T @ b.spin

    def rhs(t, x):
        return np.cross(I * x, x) / I

    L0, e0 = b.rotation @ (I * (b.rotation.T @ b.spin)), b.energy(0.0)
    n = int(round(2.0 / DT))
    for _ in range(n):
        w.step(DT)
    ref = solve_ivp(rhs, (0.0, n * DT), wb0, rtol=1e-12, atol=1e-12).y[:, -1]
    got = b.rotation.T @ b.spin
    assert np.linalg.norm(got - ref) <= 2e-3 * np.linalg.norm(ref)
    L = b.rotation @ (I * got)
    assert np.linalg.norm(L - L0) <= 1e-11 * np.linalg.norm(L0)
    assert abs(b.energy(0.0) - e0) <= 1e-6 * e0
    for _ in range(9 * n):  # 20 s: no drift
        w.step(DT)
    assert abs(b.energy(0.0) - e0) <= 1e-6 * e0
    assert np.linalg.norm(b.rotation @ (I * (b.rotation.T @ b.spin)) - L0) <= 1e-10 * np.linalg.norm(L0)


@pytest.mark.parametrize("kind", ["box", "sphere"])
@pytest.mark.parametrize("friction", [0.0, 0.8])
def test_bounces_never_end_above_the_start_energy_without_ground_damping(kind, friction):
    # issue 26 item 12: the explicit penalty contact gained up to 1.9 % of the start energy per bounce; with no
    # ground damping the energy (kinetic + potential, measured at every tick, in contact too) may only fall
    shape = Box((0, 0, 0.05), (0.02, 0.015, 0.01)) if kind == "box" else Sphere((0, 0, 0.05), 0.01)
    b = RigidBody(shape, mass=0.05, ground_damping=0.0, ground_friction=friction, angular_damping=0.0,
                  angular_velocity=np.array([4.0, 2.0, 1.0]) if kind == "box" else np.zeros(3))
    w = World([Plane()], [b])
    e0 = b.energy()
    worst = -np.inf
    for _ in range(int(3.0 / DT)):
        w.step(DT)
        worst = max(worst, b.energy() - e0)
    assert worst <= 1e-12 * e0


def test_default_angular_damping_is_air_like():
    # 0.05 1/s: a free spin keeps e^(−0.05) = 95 % of its angular momentum after 1 s (the former 2.0 kept 14 %)
    b = RigidBody(Sphere((0, 0, 1.0), 0.02), mass=0.05, angular_velocity=np.array([0.0, 0.0, 5.0]))
    w = World([], [b], gravity=0.0)
    for _ in range(1900):
        w.step(DT)
    assert b.spin[2] == pytest.approx(5.0 * math.exp(-0.05 * 1900 * DT), rel=1e-9)


def test_sphere_dropped_on_the_ground_settles_at_its_radius():
    b = RigidBody(Sphere((0.0, 0.0, 0.05), 0.01), mass=0.02)
    w = World([Plane()], [b])
    for _ in range(int(2 / DT)):
        w.step(DT)
    assert b.centre[2] == pytest.approx(0.01 - 0.02 * 9.81 / 5000, abs=2e-4)  # resting on the penalty spring


def test_a_finger_pushes_a_block_along_the_ground():
    mat = Material(500.0, 0.3, 0.3)
    b = RigidBody(Box((0.0, 0.0, 0.01), (0.01, 0.01, 0.01), material=mat), mass=0.02, ground_friction=0.2)
    w = World([Plane(material=mat)], [b])
    w.add_finger([-0.03, 0.0, 0.01])
    fx = []
    for k in range(int(1.0 / DT)):
        x = -0.03 + 0.04 * min(k * DT / 0.8, 1.0)  # the finger moves +x into the block's side
        w.tick([[x, 0.0, 0.01]], dt=DT)
        o = w.output(0)
        fx.append(o.force[0])
        assert o.normal_force >= -1e-12  # the block only ever pushes back on the finger
    assert b.centre[0] > 0.005 and abs(b.centre[1]) < 1e-3  # pushed along +x, not sideways
    # (along x, up to the contact damping's part along the face of a block that tilts a little as it is pushed)
    assert min(fx) < -0.05 and max(fx) <= 1e-5


def test_world_renders_like_a_lone_contact():
    scene_objs = [Box((0, 0, -0.02), (0.06, 0.06, 0.02), material=Material(500, 2.0, 1.8))]
    w = World(scene_objs)
    w.add_finger([0.0, 0.0, 0.03])
    fc = FingerContact(Scene(tuple(scene_objs)), [0.0, 0.0, 0.03])
    rng = np.random.default_rng(1)
    p = np.array([0.0, 0.0, 0.03])
    for _ in range(2000):
        p = p + rng.normal(0, 4e-4, 3) - np.array([0, 0, 2e-5])
        R = np.eye(3)
        a = fc.update(p, R)
        w.tick([p], [R], dt=DT)
        b = w.output(0)
        assert np.array_equal(a.force, b.force) and a.torque_normal == b.torque_normal


def test_bad_bodies():
    with pytest.raises(ValueError, match="mass"):
        RigidBody(Box((0, 0, 0.1), (0.01, 0.01, 0.01)), mass=0.0)
    with pytest.raises(ValueError, match="Box or a Sphere"):
        RigidBody(Plane(), mass=1.0)
    with pytest.raises(ValueError, match="gravity"):
        World([], [], gravity=math.nan)
    w = World([Plane()], [RigidBody(Sphere((0, 0, 0.1), 0.01), mass=0.01)])
    with pytest.raises(ValueError, match="dt"):
        w.step(0.0)


def test_scene_files_with_bodies(tmp_path):
    from origami_haptics.haptics.bodies import load_world
    from origami_haptics.haptics.rendering import load_scene

    f = tmp_path / "world.toml"
    f.write_text('[[objects]]\ntype = "plane"\n\n[[objects]]\ntype = "box"\ncentre = [0, 0, 0.05]\n'
                 'half_extents = [0.01, 0.01, 0.01]\nmass = 0.03\nvelocity = [0.1, 0, 0]\n'
                 'rotation = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n')
    w = load_world(f)
    assert len(w.grounded) == 1 and len(w.bodies) == 1 and w.bodies[0].mass == 0.03
    assert np.allclose(w.bodies[0].linear_velocity, [0.1, 0, 0])
    with pytest.raises(ValueError, match="dynamic body: load the file with bodies.load_world"):
        load_scene(f)
    bad = tmp_path / "bad.toml"
    bad.write_text('[[objects]]\ntype = "plane"\nmass = 1.0\n')
    with pytest.raises(ValueError, match="a plane cannot be a dynamic body"):
        load_world(bad)
    bad.write_text('[[objects]]\ntype = "sphere"\ncentre = [0, 0, 0.1]\nradius = 0.01\nvelocity = [1, 0, 0]\n')
    with pytest.raises(ValueError, match="needs a 'mass'"):
        load_world(bad)
    bad.write_text('[[objects]]\ntype = "sphere"\ncentre = [0, 0, 0.1]\nradius = 0.01\nmass = -2\n')
    with pytest.raises(ValueError, match="mass"):
        load_world(bad)


def test_material_damping_pushes_back_and_never_pulls():
    k, b = 500.0, 5.0
    fc = FingerContact(Scene((Plane(material=Material(k, 0.0, 0.0, damping=b)),)), [0, 0, 0.02], rate=1000.0)
    v = 0.05  # m/s into the plane, then out
    zs = [0.008 - v * i / 1000.0 for i in range(40)]
    for z in zs:
        out = fc.update([0.0, 0.0, z])
    depth = 0.008 - zs[-1]
    assert out.force[2] == pytest.approx(k * depth + b * v, rel=1e-9)
    for i in range(1, 200):
        out = fc.update([0.0, 0.0, zs[-1] + 0.5 * i / 1000.0])  # pulled out fast: spring force < b v
        assert out.force[2] >= 0.0
    undamped = FingerContact(Scene((Plane(material=Material(k, 0.0, 0.0)),)), [0, 0, 0.02])
    for z in zs:
        o2 = undamped.update([0.0, 0.0, z])
    assert o2.force[2] == pytest.approx(k * depth, rel=1e-9)
    with pytest.raises(ValueError, match="rate"):
        FingerContact(Scene((Plane(),)), [0, 0, 0.02], rate=0.0)


def _held_block(contact_damping):
    """A 50 g block held between two fingertips pressing 3 mm into its ±y faces (no gravity), then kicked along x."""
    mat = Material(500.0, 2.0, 1.8)
    b = RigidBody(Box((0.0, 0.0, 0.0), (0.02, 0.015, 0.02), material=mat), mass=0.05, angular_damping=0.0,
                  contact_damping=contact_damping)
    w = World([], [b], gravity=0.0)
    y0 = 0.015 + 0.008
    w.add_finger([0.0, y0 + 0.005, 0.0])
    w.add_finger([0.0, -y0 - 0.005, 0.0])
    for k in range(400):
        s = min(k / 300, 1.0)
        y = y0 + 0.005 - 0.008 * s
        w.tick([[0.0, y, 0.0], [0.0, -y, 0.0]], dt=DT)
    b.state[7:13] = 0.0
    b.state[7] = 0.01  # a kick along x, the contacts' tangential direction
    xs = []
    for _ in range(int(0.4 / DT)):
        w.tick([[0.0, y, 0.0], [0.0, -y, 0.0]], dt=DT)
        xs.append(b.centre[0])
        assert not w.output(0).sliding and not w.output(1).sliding  # stuck: no stick-slip
    return np.array(xs)


def test_block_held_by_stuck_fingertips_rings_without_contact_damping_and_settles_with_it():
    # issue 13, finding 10: the pick demo's hold chatter is this mode. Two stuck friction proxies are tangential
    # springs k each, so the block oscillates at f = √(2k/m) / 2π (22.5 Hz), losslessly without contact damping
    k, m, c = 500.0, 0.05, 3.0
    x = _held_block(0.0)
    x = x - x.mean()
    crossings = np.flatnonzero(np.diff(np.sign(x)) != 0)
    f = (len(crossings) - 1) / 2 / ((crossings[-1] - crossings[0]) * DT)
    assert f == pytest.approx(math.sqrt(2 * k / m) / (2 * math.pi), rel=0.03)
    n = len(x) // 4
    assert np.ptp(x[-n:]) > 0.9 * np.ptp(x[:n])  # no decay: it rings for as long as it is held
    # with the default contact damping c per finger the envelope decays as exp(−(2c / 2m) t) = exp(−(c/m) t)
    xd = _held_block(c)
    a1, a2 = np.abs(xd[:80]).max(), np.abs(xd[190:270]).max()
    assert a2 / a1 == pytest.approx(math.exp(-(c / m) * 190 * DT), rel=0.35)
    assert np.abs(xd[-100:]).max() < 1e-3 * np.abs(xd[:100]).max()
