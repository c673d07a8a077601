"""Passive rendering at the loop rate (issue 13, finding 4): with the wrench held over each tick (zero-order hold),
the energy the rendering port delivers to the finger over a closed in/out cycle is never positive; without the
passivity controller it is +k·D·v·T, as the sampled-spring analysis predicts.

The energy is integrated here, independently of the kernel's observer: W = Σ F_k·(x_{k+1} − x_k) + τ_k Δφ_k, the
wrench displayed at tick k held while the finger moves to its next position."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_haptics.haptics.rendering import Box, FingerContact, Material, Plane, Scene, Sphere, twist_about

R8 = 0.008
K = 500.0
RATE = 1900.0
T = 1.0 / RATE


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _work(fc, xs, Rs=None):
    """Energy [J] the port delivers to the finger along the path, zero-order hold, and the outputs."""
    outs = [fc.update(x, None if Rs is None else Rs[i]) for i, x in enumerate(xs)]
    w = 0.0
    for i in range(len(xs) - 1):
        w += outs[i].force @ (xs[i + 1] - xs[i])
        if Rs is not None and outs[i].in_contact:
            w += outs[i].torque_normal * twist_about(Rs[i + 1] @ Rs[i].T, outs[i].normal)
    return w, outs


def _cycle(depth, speed, lateral=0.0):
    """Constant-speed straight in/out path into the plane z = 0 from 3 mm above contact: down to ``depth``, back."""
    step = speed * T
    z_top = R8 + 0.003
    n = int(math.ceil((z_top - (R8 - depth)) / step))
    z = np.concatenate([z_top - step * np.arange(n + 1), z_top - step * np.arange(n, -1, -1)])
    z = np.maximum(z, R8 - depth)
    y = lateral * np.abs(z - z_top) / max(depth, 1e-9)
    return np.column_stack([np.zeros(z.size), y, z])


@pytest.mark.parametrize("speed", [0.01, 0.1, 0.3, 1.0])
@pytest.mark.parametrize("depth", [0.002, 0.004])
def test_closed_cycle_takes_energy_in_with_the_controller(speed, depth):
    xs = _cycle(depth, speed)
    fc = FingerContact(Scene((Plane(material=Material(K, 0.0, 0.0)),)), xs[0], rate=RATE)
    w, outs = _work(fc, xs)
    assert w <= 1e-15, f"the port gave {w:.3g} J at {speed} m/s into {depth * 1e3} mm"
    assert max(o.normal_force for o in outs) == pytest.approx(K * depth, rel=1e-9)  # the wall is still the wall


@pytest.mark.parametrize("speed", [0.1, 1.0])
def test_without_the_controller_the_sampled_wall_is_active_by_k_d_v_t(speed):
    depth = 0.002
    xs = _cycle(depth, speed)
    fc = FingerContact(Scene((Plane(material=Material(K, 0.0, 0.0)),)), xs[0], rate=RATE, passivity=False)
    w, _ = _work(fc, xs)
    # independent: the spring k·depth read at the start of each step and held over it
    gain = sum(K * max(0.0, R8 - xs[i, 2]) * (xs[i + 1, 2] - xs[i, 2]) for i in range(len(xs) - 1))
    assert w == pytest.approx(gain, rel=1e-9)
    assert w == pytest.approx(K * depth * speed * T, rel=0.35)  # the estimate k·D·v·T
    assert w > 0.0


def _smooth_path(rng, vmax):
    """A random smooth finger path: a sum of random sinusoids (within ±5 mm) plunging 1–8 mm into the objects at
    the origin and out again, timed so that its peak speed is ``vmax`` [m/s]; it starts and ends at rest 4 mm
    above them. One position per tick."""
    s = np.linspace(0.0, 1.0, 20001)
    x = np.zeros((s.size, 3))
    for _ in range(4):
        f = rng.uniform(1.0, 8.0)
        x += rng.normal(0, 1, 3) * np.sin(2 * math.pi * f * s + rng.uniform(0, 2 * math.pi))[:, None]
    x -= x[0]
    env = np.sin(math.pi * s) ** 2  # start and end at rest, out of contact
    x = x * env[:, None]
    x *= 0.005 / np.abs(x).max()
    x[:, 2] -= rng.uniform(0.01, 0.012) * env
    duration = np.linalg.norm(np.diff(x, axis=0), axis=1).max() * (s.size - 1) / vmax
    si = np.linspace(0.0, 1.0, int(duration * RATE) + 2)
    return np.column_stack([np.interp(si, s, x[:, k]) for k in range(3)]) + np.array([0.0, 0.0, R8 + 0.004])


@given(seed=st.integers(0, 2**31 - 1), vmax=st.floats(0.02, 1.0), kind=st.sampled_from(["plane", "box", "sphere"]))
@settings(max_examples=40, deadline=None)
def test_random_finger_paths_never_get_energy_from_the_port(seed, vmax, kind):
    rng = np.random.default_rng(seed)
    mat = Material(K, 2.0, 1.8, 0.0) if rng.random() < 0.7 else Material(K, 0.0, 0.0, 0.0)
    obj = {"plane": Plane(material=mat), "box": Box((0.0, 0.0, -0.01), (0.01, 0.012, 0.01), material=mat),
           "sphere": Sphere((0.0, 0.0, -0.012), 0.012, mat)}[kind]
    xs = _smooth_path(rng, vmax)
    twist = 0.6 * np.sin(np.linspace(0, rng.uniform(2, 12), xs.shape[0]))
    Rs = np.array([_rz(a) for a in twist])
    fc = FingerContact(Scene((obj,)), xs[0], rate=RATE)
    w, outs = _work(fc, xs, Rs)
    assert any(o.in_contact for o in outs)
    # The controller predicts one tick ahead, so the first tick of each contact cannot be corrected. Derived: the
    # finger was outside at tick k−1, so at the onset tick k it is at most |x_k − x_{k−1}| ≤ v T deep (the proxy
    # stops where the segment enters the grown object), and the wrench displayed is the spring's K d along the
    # normal alone (the friction and torsional proxies start where the finger is). Held over the next tick, while
    # the finger moves at most v T, it does at most K d v T ≤ K (v T)² of work: not ½ K (v T)², which
    # test_one_tick_escape_is_k_v_t_squared reaches exactly. Everything else must be passive. Without the controller
    # the same paths gain ~k·D·v·T per contact, 10² to 10³ times more (the test above), so this still catches a
    # controller that does not work.
    onsets = sum(1 for a, b in zip(outs, outs[1:]) if b.in_contact and not a.in_contact) + int(outs[0].in_contact)
    bound = onsets * K * (vmax * T) ** 2
    assert w <= bound + 1e-12, f"the port gave {w:.3g} J over {onsets} contact onsets (bound {bound:.3g} J)"


def test_observer_counts_the_energy_a_contact_takes_in():
    # slow press and hold on a plane: the observer's energy is what the finger put in, −Σ F·Δx, to rounding
    xs = _cycle(0.002, 0.01)[:900]  # in and held, not yet out
    fc = FingerContact(Scene((Plane(material=Material(K, 0.0, 0.0)),)), xs[0], rate=RATE)
    w, outs = _work(fc, xs)
    assert outs[-1].port_energy == pytest.approx(-w, rel=1e-9)
    assert outs[-1].port_energy > 0 and outs[-1].passivity_scale == 1.0


@pytest.mark.parametrize("speed", [0.1, 1.0])
def test_one_tick_escape_is_k_v_t_squared(speed):
    # issue 26 item 9: the finger touches the plane and reverses within one tick. Tick k−1 exactly on the surface,
    # tick k v T deep, then back out at the same speed. The port displays K v T at tick k (no history to predict
    # from) and the finger takes it over v T on the way out: W = K (v T)² = 1385 nJ at 0.1 m/s, twice the ½ K (v T)²
    # the README used to state. Integrated here from the positions, not the kernel's observer.
    step = speed * T
    xs = np.array([[0, 0, R8 + 3 * step], [0, 0, R8 + 2 * step], [0, 0, R8 + step], [0, 0, R8], [0, 0, R8 - step],
                   [0, 0, R8], [0, 0, R8 + step], [0, 0, R8 + 2 * step]])
    fc = FingerContact(Scene((Plane(material=Material(K, 0.0, 0.0)),)), xs[0], rate=RATE)
    w, outs = _work(fc, xs)
    assert w == pytest.approx(K * step**2, rel=1e-9)
    assert w > 1.9 * 0.5 * K * step**2  # the old statement's bound does not hold
    if speed == 0.1:
        assert w == pytest.approx(1385e-9, rel=1e-3)
    # the observer has counted the escape: a debt of exactly that energy
    assert outs[5].port_energy == pytest.approx(-w, rel=1e-9)


def test_through_the_simulated_device_the_pad_is_not_passive():
    """Issue 26 item 9: "passive" holds at the virtual port, not at the fingerpad. A finger pressing 2 mm into the
    surface demo's block and withdrawing, three times at 0.1 m/s, through the whole pipeline on the simulated
    device: the commanded wrench does ≤ 0 work on the finger, but the pad's, which lags the command (the position
    loop), gives the finger energy (2.6 mJ at the version that reported it). Integrated here from the logged
    wrenches and the finger's positions (zero-order hold), and cross-checked against experiments.finger_work."""
    import origami_haptics as oh
    from origami_haptics.experiments.demos import run_surface_demo
    from origami_haptics.experiments.tracking import finger_work

    model = oh.default_model()
    rate = model.controller.rate
    step = 0.1 / rate
    down = np.arange(R8 + 0.003, R8 - 0.002, -step)
    z = np.concatenate([np.full(300, down[0])] + [down, down[::-1]] * 3 + [np.full(300, down[0])])
    pos = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
    res = run_surface_demo(model, trajectory=(np.arange(z.size) / rate, pos, np.tile(np.eye(3), (z.size, 1, 1))))
    dz = np.diff(res.finger[:, 2])
    virtual = float(np.sum(res.desired[:-1, 2] * dz))  # the finger moves along z only, untwisted
    pad = float(np.sum(res.achieved[:-1, 2] * dz))
    assert res.desired[:, 2].max() > 0.5 and res.achieved[:, 2].max() > 0.3  # it was pressed, three times
    assert virtual <= 1e-12
    assert pad > 1e-4  # the device lags: the pad is active by the order of mJ
    fw = finger_work(res)
    assert fw["virtual"] == pytest.approx(virtual, abs=1e-12) and fw["pad"] == pytest.approx(pad, rel=1e-9)
