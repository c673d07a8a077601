"""The god-object proxy (issue 13, finding 3): no stall on a sphere approached from above or at box edges, no force
while the finger is outside every grown object, the proxy never inside one, and on a frictionless sphere the proxy
is the nearest surface point (|F| = k·depth), each checked against an independent computation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_haptics.haptics.rendering import Box, FingerContact, Material, Mesh, Scene, Sphere

R8 = 0.008
K = 500.0
SLIPPERY = Material(K, 0.0, 0.0, 0.0)
GRIPPY = Material(K, 2.0, 1.8, 0.0)


def _box_mesh(centre, half, R, material):
    """A closed box as 12 outward-wound triangles (no mesh library: the winding is checked here)."""
    s = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    v = (s * half) @ R.T + centre
    faces = []
    for axis in range(3):
        for sign in (-1, 1):
            quad = [i for i in range(8) if s[i, axis] == sign]
            a, b, c, d = sorted(quad, key=lambda i: math.atan2(*np.delete(s[i], axis)))
            for tri in ((a, b, c), (a, c, d)):
                n = np.cross(v[tri[1]] - v[tri[0]], v[tri[2]] - v[tri[0]])
                faces.append(tri if n @ (R[:, axis] * sign) > 0 else tri[::-1])
    return Mesh(v, np.array(faces), material)


def _rot(ax, ay, az):
    cx, sx, cy, sy, cz, sz = math.cos(ax), math.sin(ax), math.cos(ay), math.sin(ay), math.cos(az), math.sin(az)
    return (np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]]) @ np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
            @ np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]]))


def _independent_distance(obj, x):
    """Distance from x to obj (outside > 0), written here from the shapes' definitions, not through the kernels."""
    if isinstance(obj, Sphere):
        return float(np.linalg.norm(x - np.array(obj.centre)) - obj.radius)
    if isinstance(obj, Box):
        q = np.abs(obj.R.T @ (x - np.array(obj.centre))) - np.array(obj.half_extents)
        return float(np.linalg.norm(np.maximum(q, 0.0)) + min(q.max(), 0.0))
    raise TypeError(obj)


def test_regression_sphere_from_above_does_not_stall():
    # the reproduction: 56 of 100 such approaches stalled at 14.2 N instead of 1.0 N
    sc = Scene((Sphere((0, 0, -0.03), 0.03, SLIPPERY),))
    c = np.array([0, 0, -0.03])
    fc = FingerContact(sc, [0, 0, 0.01], passivity=False)
    for a in np.radians(np.linspace(0, 45, 300)):
        o = fc.update(c + 0.036 * np.array([np.sin(a), 0, np.cos(a)]))
        assert np.linalg.norm(o.force) == pytest.approx(K * (0.03 + R8 - 0.036), rel=1e-5)
    for a in np.radians(np.linspace(0, 45, 100)):  # each approach from exactly above the centre, a fresh contact
        fc = FingerContact(sc, [0, 0, 0.01], passivity=False)
        fc.update([0, 0, 0.036 - 0.03 + 1e-12])
        o = fc.update(c + 0.036 * np.array([np.sin(a), 0, np.cos(a)]))
        assert np.linalg.norm(o.force) == pytest.approx(1.0, rel=1e-5)


def test_regression_proxy_nanometres_inside_an_edge_lets_go():
    # a proxy a rounding error inside a box's edge cylinder must not hold a finger that is outside the box
    box = Box((0, 0, -0.02), (0.02, 0.02, 0.02), material=GRIPPY)
    fc = FingerContact(Scene((box,)), [0.03, 0, 0.03], passivity=False)
    edge = np.array([0.02, 0.0, 0.0])
    inside = edge + (R8 - 2e-9) * np.array([math.sqrt(0.5), 0.0, math.sqrt(0.5)])
    fc._state[0:3] = inside
    fc._state[4] = 1.0  # in contact, stuck there
    finger = edge + (R8 + 7e-5) * np.array([1.0, 0.0, 0.0])  # 0.07 mm outside the grown box, beside the edge
    o = fc.update(finger)
    assert not o.in_contact and np.all(o.force == 0.0)
    fc._state[0:3] = inside
    fc._state[4] = 1.0
    o = fc.update(edge + (R8 - 1e-3) * np.array([1.0, 0.0, 0.0]))  # 1 mm inside, beside the edge
    assert o.in_contact and o.normal_force == pytest.approx(K * 1e-3, rel=1e-6)  # (and friction from the stuck proxy)
    assert o.tangential_force <= GRIPPY.static_friction * o.normal_force


def _scene(kind, rng):
    R = _rot(*rng.uniform(-math.pi, math.pi, 3))
    if kind == "sphere":
        return Scene((Sphere((0, 0, 0), rng.uniform(0.004, 0.03), GRIPPY),))
    if kind == "box":
        return Scene((Box((0, 0, 0), tuple(rng.uniform(0.004, 0.02, 3)), material=GRIPPY, rotation=R),))
    if kind == "two boxes":  # a step: concave edges and corners between two objects
        return Scene((Box((0, 0, -0.01), (0.02, 0.02, 0.01), material=GRIPPY),
                      Box((0.012, 0.004, 0.004), (0.008, 0.012, 0.004), material=GRIPPY,
                          rotation=_rot(0, 0, rng.uniform(-1, 1)))))
    if kind == "box and sphere":
        return Scene((Box((0, 0, -0.01), (0.02, 0.02, 0.01), material=GRIPPY),
                      Sphere((rng.uniform(-0.01, 0.01), rng.uniform(-0.01, 0.01), 0.0), 0.006, GRIPPY)))
    return Scene((_box_mesh(np.zeros(3), rng.uniform(0.005, 0.02, 3), R, GRIPPY),))


def _walk(rng, scene, n, start, step, max_depth=0.005):
    """A random walk near the objects at the origin, with occasional fast jumps, that never goes deeper than
    ``max_depth`` into the grown objects (a user is pushed back; deeper, a finger could pass right through one)."""
    x = np.array(start, dtype=float)
    out = []
    while len(out) < n:
        s = rng.normal(0, step, 3) - 0.1 * x / max(np.linalg.norm(x), 1e-9) * step
        if rng.random() < 0.02:
            s *= 5
        if scene.nearest(x + s)[0] < R8 - max_depth:
            continue
        x = x + s
        out.append(x.copy())
    return np.array(out)


@pytest.mark.parametrize("kind", ["sphere", "box", "two boxes", "box and sphere", "mesh"])
@given(seed=st.integers(0, 2**31 - 1))
@settings(max_examples=12, deadline=None)
def test_random_walks_no_force_outside_and_proxy_never_inside(kind, seed):
    rng = np.random.default_rng(seed)
    scene = _scene(kind, rng)
    start = np.array([0.0, 0.0, 0.06])
    fc = FingerContact(scene, start)
    for x in _walk(rng, scene, 600, start, 0.0015):
        o = fc.update(x)
        d_proxy, _, _ = scene.nearest(o.proxy)
        assert d_proxy >= R8 - 1e-9, "the proxy's sphere is inside an object"
        if kind != "mesh":  # an independent distance for the analytic shapes
            assert min(_independent_distance(ob, o.proxy) for ob in scene.objects) >= R8 - 1e-9
        d_finger, _, _ = scene.nearest(x)
        if d_finger > R8:
            assert not o.in_contact and np.all(o.force == 0.0), f"force {o.force} on a finger {d_finger - R8:.3g} m outside"
        # The cone is checked against the contact normal where the proxy touches one object. Where it rests on two
        # (a concave corner between the step's boxes) the second object's normal reaction lies in the first one's
        # tangent plane, so "tangential to the first normal" is not friction (seed 4623 of the step: 1.0 N of the
        # side wall's push measured as 1.805 × F_n tangential). That force does decompose into one force inside each
        # object's cone (a feasible split was found for that tick); a sum of two cones 90° apart with μ = 1.8 admits
        # any such force through internal squeeze, so it would be a check that cannot fail and is not made here.
        touching = sum(_independent_distance(ob, o.proxy) <= R8 + 1e-9 for ob in scene.objects) if kind != "mesh" else 1
        if o.in_contact and o.normal_force > 0 and touching == 1:
            mu = GRIPPY.dynamic_friction if o.sliding else GRIPPY.static_friction
            assert o.tangential_force <= mu * o.normal_force * (1 + 1e-9) + 1e-12


@given(seed=st.integers(0, 2**31 - 1), radius=st.floats(0.004, 0.04))
@settings(max_examples=40, deadline=None)
def test_frictionless_sphere_proxy_is_the_nearest_surface_point(seed, radius):
    rng = np.random.default_rng(seed)
    c = rng.uniform(-0.01, 0.01, 3)
    scene = Scene((Sphere(tuple(c), radius, SLIPPERY),))
    rho = radius + R8
    start = c + np.array([0.0, 0.0, rho + 0.01])
    fc = FingerContact(scene, start, passivity=False)  # the contact law itself (the controller only scales it)
    x = start.copy()
    for _ in range(500):
        step = rng.normal(0, 0.001, 3)
        if not rho - 0.005 <= np.linalg.norm(x + step - c) <= rho + 0.005:  # stay near the surface
            step = -step
        x = x + step
        o = fc.update(x)
        dist = np.linalg.norm(x - c)
        if dist < rho:
            nearest = c + rho * (x - c) / dist  # the closest point of the grown sphere
            assert np.linalg.norm(o.proxy - nearest) <= 1e-8
            assert np.linalg.norm(o.force) == pytest.approx(K * (rho - dist), abs=1e-5)
        else:
            assert np.all(o.force == 0.0)


@given(seed=st.integers(0, 2**31 - 1), cosine=st.floats(0.02, 0.6), corner=st.booleans())
@settings(max_examples=60, deadline=None)
def test_segment_grazing_into_a_box_edge_or_corner_is_stopped_at_the_entry(seed, cosine, corner):
    # Seeds 6016, 8669 and 8702 of test_rendering's walk: a friction target 0.16-0.32 mm inside a box's rounded
    # vertical edge, reached at n·u ≈ −0.28, was not found by the entry test (sphere tracing, 40 steps of a factor
    # 1 − |n·u|, stopped short of its 1e-10 m tolerance), and push_out then moved the proxy sideways out of the
    # cone. Here the entry point is built on a rounded edge or corner and approached at a chosen grazing cosine.
    from origami_haptics.haptics._geometry import first_hit

    rng = np.random.default_rng(seed)
    half = rng.uniform(0.004, 0.03, 3)
    R = _rot(*rng.uniform(-math.pi, math.pi, 3))
    box = Box(tuple(rng.uniform(-0.01, 0.01, 3)), tuple(half), material=GRIPPY, rotation=tuple(map(tuple, R)))
    sign = rng.choice([-1.0, 1.0], 3)
    q = rng.uniform(-1.0, 1.0, 3) * half  # a point on an edge (two coordinates at a face) or a corner (three)
    rounded = [0, 1, 2] if corner else list(rng.choice(3, 2, replace=False))
    q[rounded] = sign[rounded] * half[rounded]
    nb = np.zeros(3)
    nb[rounded] = sign[rounded] * rng.uniform(0.05, 1.0, len(rounded))  # outward, inside that edge's or corner's cone
    nb /= np.linalg.norm(nb)
    n = R @ nb
    entry = np.array(box.centre) + R @ (q + R8 * nb)  # on the grown box, where its normal is n
    w = np.cross(n, rng.normal(size=3))
    w /= np.linalg.norm(w)
    u = -cosine * n + math.sqrt(1.0 - cosine * cosine) * w  # heading in at n·u = −cosine
    start = entry - rng.uniform(0.001, 0.02) * u
    end = entry + rng.uniform(1e-5, 0.003) * u
    assert _independent_distance(box, start) > R8  # (a convex shape: before its entry the line is outside)
    kinds, P, _, T = Scene((box,)).packed
    x, hit_normal = np.empty(3), np.empty(3)
    assert first_hit(kinds, P, T, start, end, R8, x, hit_normal), "the segment enters the box and was let through"
    gap = _independent_distance(box, x) - R8
    assert -1e-12 <= gap <= 1e-9  # stopped on the surface, from outside
    assert np.linalg.norm(x - entry) <= 1e-9 / cosine + 1e-12  # at the entry (along the segment: gap / cosine)
