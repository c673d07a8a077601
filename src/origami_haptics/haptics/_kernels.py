"""Compiled rendering: the one implementation of every contact formula (shapes, god-object proxy, friction cone,
torsional proxy). :mod:`rendering` packs scenes into arrays and calls these; its classes hold no geometry of their
own, so the Python API and the real-time path cannot disagree.

Packed scene: ``kinds`` (n,) int64 — PLANE, SPHERE, BOX, MESH; ``P`` (n, 16) float64 per object — plane: unit
normal (0:3), offset d = n·point (3); sphere: centre (0:3), radius (3); box: centre (0:3), half extents (3:6),
rotation row-major (6:15); mesh: first triangle (0), number of triangles (1); ``M`` (n, 4) — stiffness [N/m],
static and dynamic friction, damping [N·s/m]; ``T`` (m, 4, 3) — the meshes' triangles A, B, C and unit outward
normal.

Scalar arithmetic throughout: these are called thousands of times per second on 3-vectors, where numpy's
per-call overhead would dominate.
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.jit import jit as _jit  # noqa: E402

PLANE, SPHERE, BOX, MESH = 0, 1, 2, 3
NO_HIT = -1.0

# contact state: proxy (0:3), sliding, in contact, twist proxy, twist sliding, previous finger position (7:10), and
# whether there is one
S_PROXY, S_SLIDING, S_CONTACT, S_TWIST, S_TWIST_SLIDING, S_PREV, S_HAS_PREV = 0, 3, 4, 5, 6, 7, 10
NSTATE = 11
# output: force (0:3), torque about the normal, normal (4:7), proxy (7:10), depth, sliding, twist sliding,
# in contact, object index
O_FORCE, O_TORQUE, O_NORMAL, O_PROXY, O_DEPTH, O_SLIDING, O_TWIST_SLIDING, O_CONTACT, O_OBJECT = 0, 3, 4, 7, 10, 11, 12, 13, 14
NOUT = 15


# ----------------------------------------------------------------------------------------------- triangles


@_jit
def closest_on_triangle(T, k, x0, x1, x2):
    """Closest point to x on triangle k by its Voronoi regions (Ericson, Real-Time Collision Detection, §5.1.5)."""
    a0, a1, a2 = T[k, 0, 0], T[k, 0, 1], T[k, 0, 2]
    b0, b1, b2 = T[k, 1, 0], T[k, 1, 1], T[k, 1, 2]
    c0, c1, c2 = T[k, 2, 0], T[k, 2, 1], T[k, 2, 2]
    ab0, ab1, ab2 = b0 - a0, b1 - a1, b2 - a2
    ac0, ac1, ac2 = c0 - a0, c1 - a1, c2 - a2
    ap0, ap1, ap2 = x0 - a0, x1 - a1, x2 - a2
    d1 = ab0 * ap0 + ab1 * ap1 + ab2 * ap2
    d2 = ac0 * ap0 + ac1 * ap1 + ac2 * ap2
    if d1 <= 0.0 and d2 <= 0.0:
        return a0, a1, a2
    bp0, bp1, bp2 = x0 - b0, x1 - b1, x2 - b2
    d3 = ab0 * bp0 + ab1 * bp1 + ab2 * bp2
    d4 = ac0 * bp0 + ac1 * bp1 + ac2 * bp2
    if d3 >= 0.0 and d4 <= d3:
        return b0, b1, b2
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return a0 + v * ab0, a1 + v * ab1, a2 + v * ab2
    cp0, cp1, cp2 = x0 - c0, x1 - c1, x2 - c2
    d5 = ab0 * cp0 + ab1 * cp1 + ab2 * cp2
    d6 = ac0 * cp0 + ac1 * cp1 + ac2 * cp2
    if d6 >= 0.0 and d5 <= d6:
        return c0, c1, c2
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return a0 + w * ac0, a1 + w * ac1, a2 + w * ac2
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return b0 + w * (c0 - b0), b1 + w * (c1 - b1), b2 + w * (c2 - b2)
    den = 1.0 / (va + vb + vc)
    v = vb * den
    w = vc * den
    return a0 + ab0 * v + ac0 * w, a1 + ab1 * v + ac1 * w, a2 + ab2 * v + ac2 * w


@_jit
def _first_root(b, c):
    """Smallest t ≥ 0 with t² + 2 b t + c = 0 approached from outside (c > 0, b < 0), else NO_HIT."""
    disc = b * b - c
    if disc < 0.0 or b >= 0.0:
        return NO_HIT
    t = -b - math.sqrt(disc)
    return t if t >= 0.0 else NO_HIT


@_jit
def _ray_sphere(a0, a1, a2, u0, u1, u2, c0, c1, c2, rho):
    w0, w1, w2 = a0 - c0, a1 - c1, a2 - c2
    return _first_root(w0 * u0 + w1 * u1 + w2 * u2, w0 * w0 + w1 * w1 + w2 * w2 - rho * rho)


@_jit
def _ray_cylinder(a0, a1, a2, u0, u1, u2, p0, p1, p2, q0, q1, q2, rho):
    """First entry of the ray a + t u (|u| = 1) into the cylinder of radius rho about the segment p→q (its
    curved side only: the end caps are the vertex spheres)."""
    e0, e1, e2 = q0 - p0, q1 - p1, q2 - p2
    ee = e0 * e0 + e1 * e1 + e2 * e2
    w0, w1, w2 = a0 - p0, a1 - p1, a2 - p2
    we = w0 * e0 + w1 * e1 + w2 * e2
    ue = u0 * e0 + u1 * e1 + u2 * e2
    # components perpendicular to the axis
    uu = 1.0 - ue * ue / ee
    if uu < 1e-14:
        return NO_HIT  # moving along the axis: the caps decide
    wu = (w0 * u0 + w1 * u1 + w2 * u2) - we * ue / ee
    ww = (w0 * w0 + w1 * w1 + w2 * w2) - we * we / ee
    t = _first_root(wu / uu, (ww - rho * rho) / uu)
    if t == NO_HIT:
        return NO_HIT
    s = (we + t * ue) / ee
    return t if 0.0 <= s <= 1.0 else NO_HIT


@_jit
def _triangle_enter(T, k, a0, a1, a2, u0, u1, u2, length, r):
    """First t in [0, length] at which a + t u comes within r of triangle k (the triangle grown by a ball of
    radius r: two offset faces, three edge cylinders, three vertex spheres), or NO_HIT. Starting within r, it is
    a hit at 0 only if the segment heads closer (a proxy resting on the surface may slide along it)."""
    c0, c1, c2 = closest_on_triangle(T, k, a0, a1, a2)
    g0, g1, g2 = a0 - c0, a1 - c1, a2 - c2
    dist2 = g0 * g0 + g1 * g1 + g2 * g2
    if dist2 <= (r + 1e-10) * (r + 1e-10):
        return 0.0 if g0 * u0 + g1 * u1 + g2 * u2 < -1e-10 * math.sqrt(dist2) else NO_HIT
    best = NO_HIT
    n0, n1, n2 = T[k, 3, 0], T[k, 3, 1], T[k, 3, 2]
    h = (a0 - T[k, 0, 0]) * n0 + (a1 - T[k, 0, 1]) * n1 + (a2 - T[k, 0, 2]) * n2
    un = u0 * n0 + u1 * n1 + u2 * n2
    side = 1.0 if h >= 0.0 else -1.0
    if side * un < 0.0:
        t = (side * r - h) / un
        if t >= 0.0:
            x0, x1, x2 = a0 + t * u0 - side * r * n0, a1 + t * u1 - side * r * n1, a2 + t * u2 - side * r * n2
            q0, q1, q2 = closest_on_triangle(T, k, x0, x1, x2)
            if (q0 - x0) ** 2 + (q1 - x1) ** 2 + (q2 - x2) ** 2 <= 1e-20:
                best = t
    for e in range(3):
        i, j = e, (e + 1) % 3
        t = _ray_cylinder(a0, a1, a2, u0, u1, u2, T[k, i, 0], T[k, i, 1], T[k, i, 2], T[k, j, 0], T[k, j, 1],
                          T[k, j, 2], r)
        if t != NO_HIT and (best == NO_HIT or t < best):
            best = t
        t = _ray_sphere(a0, a1, a2, u0, u1, u2, T[k, i, 0], T[k, i, 1], T[k, i, 2], r)
        if t != NO_HIT and (best == NO_HIT or t < best):
            best = t
    return best if best <= length else NO_HIT


# ----------------------------------------------------------------------------------------------- shapes


@_jit
def sdf(kinds, P, T, i, x0, x1, x2):
    """(signed distance, outward unit normal) of object i at x."""
    kind = kinds[i]
    p = P[i]
    if kind == PLANE:
        return x0 * p[0] + x1 * p[1] + x2 * p[2] - p[3], p[0], p[1], p[2]
    if kind == SPHERE:
        d0, d1, d2 = x0 - p[0], x1 - p[1], x2 - p[2]
        r = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if r > 0.0:
            return r - p[3], d0 / r, d1 / r, d2 / r
        return -p[3], 0.0, 0.0, 1.0
    if kind == BOX:
        dx, dy, dz = x0 - p[0], x1 - p[1], x2 - p[2]
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = p[6], p[7], p[8], p[9], p[10], p[11], p[12], p[13], p[14]
        # box coordinates: Rᵀ (x − c)
        b0 = r00 * dx + r10 * dy + r20 * dz
        b1 = r01 * dx + r11 * dy + r21 * dz
        b2 = r02 * dx + r12 * dy + r22 * dz
        q0, q1, q2 = abs(b0) - p[3], abs(b1) - p[4], abs(b2) - p[5]
        o0, o1, o2 = max(q0, 0.0), max(q1, 0.0), max(q2, 0.0)
        no = math.sqrt(o0 * o0 + o1 * o1 + o2 * o2)
        m0 = m1 = m2 = 0.0
        if no > 0.0:
            m0, m1, m2 = math.copysign(o0, b0) / no, math.copysign(o1, b1) / no, math.copysign(o2, b2) / no
            d = no
        elif q0 >= q1 and q0 >= q2:
            m0, d = math.copysign(1.0, b0), q0
        elif q1 >= q2:
            m1, d = math.copysign(1.0, b1), q1
        else:
            m2, d = math.copysign(1.0, b2), q2
        return d, r00 * m0 + r01 * m1 + r02 * m2, r10 * m0 + r11 * m1 + r12 * m2, r20 * m0 + r21 * m1 + r22 * m2
    # mesh: the closest triangle; inside where x lies behind it
    first, count = int(p[0]), int(p[1])
    best, bk = np.inf, first
    c0 = c1 = c2 = 0.0
    for k in range(first, first + count):
        y0, y1, y2 = closest_on_triangle(T, k, x0, x1, x2)
        d2 = (x0 - y0) ** 2 + (x1 - y1) ** 2 + (x2 - y2) ** 2
        if d2 < best:
            best, bk, c0, c1, c2 = d2, k, y0, y1, y2
    d = math.sqrt(best)
    g0, g1, g2 = x0 - c0, x1 - c1, x2 - c2
    if d > 0.0:
        n0, n1, n2 = g0 / d, g1 / d, g2 / d
    else:
        n0, n1, n2 = T[bk, 3, 0], T[bk, 3, 1], T[bk, 3, 2]
    if g0 * T[bk, 3, 0] + g1 * T[bk, 3, 1] + g2 * T[bk, 3, 2] < 0.0:
        return -d, -n0, -n1, -n2
    return d, n0, n1, n2


@_jit
def nearest(kinds, P, T, x0, x1, x2):
    """(signed distance, normal, index) of the object nearest x; index −1 for an empty scene."""
    best, b0, b1, b2, bi = np.inf, 0.0, 0.0, 1.0, -1
    for i in range(kinds.shape[0]):
        d, n0, n1, n2 = sdf(kinds, P, T, i, x0, x1, x2)
        if d < best:
            best, b0, b1, b2, bi = d, n0, n1, n2, i
    return best, b0, b1, b2, bi


@_jit
def enter(kinds, P, T, i, a0, a1, a2, u0, u1, u2, length, r):
    """Where the segment a + t u (0 ≤ t ≤ length, |u| = 1) first enters object i grown by r, or NO_HIT."""
    kind = kinds[i]
    p = P[i]
    if kind == PLANE:
        dn = u0 * p[0] + u1 * p[1] + u2 * p[2]
        if dn >= 0.0:
            return NO_HIT  # parallel or moving away
        d0 = a0 * p[0] + a1 * p[1] + a2 * p[2] - p[3] - r
        t = max(-d0 / dn, 0.0)
        return t if t <= length else NO_HIT
    if kind == SPHERE:
        w0, w1, w2 = a0 - p[0], a1 - p[1], a2 - p[2]
        rho = p[3] + r
        b = w0 * u0 + w1 * u1 + w2 * u2
        c = w0 * w0 + w1 * w1 + w2 * w2 - rho * rho
        disc = b * b - c
        if disc < 0.0:
            return NO_HIT
        t = -b - math.sqrt(disc)
        if t < 0.0:
            if c <= 1e-12 * rho * rho and b < 0.0:
                t = 0.0  # on the surface, moving in
            else:
                return NO_HIT
        return t if t <= length else NO_HIT
    if kind == BOX:
        # slab test on the box grown by r along its axes; in an edge or corner region (where the grown box is
        # rounded) sphere tracing on the exact distance from there
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = p[6], p[7], p[8], p[9], p[10], p[11], p[12], p[13], p[14]
        d0, d1, d2 = a0 - p[0], a1 - p[1], a2 - p[2]
        pa0 = r00 * d0 + r10 * d1 + r20 * d2
        pa1 = r01 * d0 + r11 * d1 + r21 * d2
        pa2 = r02 * d0 + r12 * d1 + r22 * d2
        pu0 = r00 * u0 + r10 * u1 + r20 * u2
        pu1 = r01 * u0 + r11 * u1 + r21 * u2
        pu2 = r02 * u0 + r12 * u1 + r22 * u2
        t0, t1 = 0.0, length
        for k in range(3):
            pak = pa0 if k == 0 else (pa1 if k == 1 else pa2)
            puk = pu0 if k == 0 else (pu1 if k == 1 else pu2)
            h = p[3 + k] + r
            if abs(puk) < 1e-15:
                if abs(pak) > h:
                    return NO_HIT
                continue
            ta, tb = (-h - pak) / puk, (h - pak) / puk
            if ta > tb:
                ta, tb = tb, ta
            t0 = max(t0, ta)
            t1 = min(t1, tb)
            if t0 > t1:
                return NO_HIT
        outside = (abs(pa0 + t0 * pu0) > p[3]) + (abs(pa1 + t0 * pu1) > p[4]) + (abs(pa2 + t0 * pu2) > p[5])
        if outside <= 1:
            d, n0, n1, n2 = sdf(kinds, P, T, i, a0 + t0 * u0, a1 + t0 * u1, a2 + t0 * u2)
            return t0 if (n0 * u0 + n1 * u1 + n2 * u2) < 0.0 or d - r < -1e-12 else NO_HIT
        t = t0
        for _ in range(40):
            d, n0, n1, n2 = sdf(kinds, P, T, i, a0 + t * u0, a1 + t * u1, a2 + t * u2)
            gap = d - r
            if gap <= 1e-10:
                return t if (n0 * u0 + n1 * u1 + n2 * u2) < 0.0 else NO_HIT
            t += gap
            if t > t1:
                return NO_HIT
        return NO_HIT
    first, count = int(p[0]), int(p[1])
    best = NO_HIT
    for k in range(first, first + count):
        t = _triangle_enter(T, k, a0, a1, a2, u0, u1, u2, length, r)
        if t != NO_HIT and (best == NO_HIT or t < best):
            best = t
    return best


@_jit
def first_hit(kinds, P, T, a, b, r, x, n):
    """First point x on the segment a→b where a grown object is entered, and its normal n; False if none."""
    s0, s1, s2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    length = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    if length == 0.0:
        return False
    u0, u1, u2 = s0 / length, s1 / length, s2 / length
    best, hit = np.inf, -1
    for i in range(kinds.shape[0]):
        t = enter(kinds, P, T, i, a[0], a[1], a[2], u0, u1, u2, length, r)
        if t != NO_HIT and t < best:
            best, hit = t, i
    if hit < 0:
        return False
    x[0], x[1], x[2] = a[0] + best * u0, a[1] + best * u1, a[2] + best * u2
    _, n[0], n[1], n[2] = sdf(kinds, P, T, hit, x[0], x[1], x[2])
    return True


# ----------------------------------------------------------------------------------------------- god object


@_jit
def _solve_small(G, rhs, m, lam) -> bool:
    """G lam = rhs for m ≤ 3 by Gaussian elimination with partial pivoting; False if singular."""
    A = np.empty((3, 4))
    for i in range(m):
        for j in range(m):
            A[i, j] = G[i, j]
        A[i, 3] = rhs[i]
    for c in range(m):
        piv = c
        for rr in range(c + 1, m):
            if abs(A[rr, c]) > abs(A[piv, c]):
                piv = rr
        if abs(A[piv, c]) < 1e-12:
            return False
        if piv != c:
            for j in range(4):
                A[c, j], A[piv, j] = A[piv, j], A[c, j]
        for rr in range(c + 1, m):
            f = A[rr, c] / A[c, c]
            for j in range(c, 4):
                A[rr, j] -= f * A[c, j]
    for i in range(m - 1, -1, -1):
        s = A[i, 3]
        for j in range(i + 1, m):
            s -= A[i, j] * lam[j]
        lam[i] = s / A[i, i]
    return True


@_jit
def project(goal, PN, PP, m, out):
    """Nearest point to ``goal`` on the feasible side of the m constraint planes n·(x − p) ≥ 0 (rows of PN, PP):
    every subset of active planes is tried (at most 7 for three planes) and the nearest feasible point kept."""
    out[:] = goal
    if m == 0:
        return
    feasible = True
    for i in range(m):
        if PN[i, 0] * (goal[0] - PP[i, 0]) + PN[i, 1] * (goal[1] - PP[i, 1]) + PN[i, 2] * (goal[2] - PP[i, 2]) < 0.0:
            feasible = False
    if feasible:
        return
    if m == 1:
        s = PN[0, 0] * (PP[0, 0] - goal[0]) + PN[0, 1] * (PP[0, 1] - goal[1]) + PN[0, 2] * (PP[0, 2] - goal[2])
        for k in range(3):
            out[k] = goal[k] + max(0.0, s) * PN[0, k]
        return
    G = np.empty((3, 3))
    rhs = np.empty(3)
    lam = np.empty(3)
    idx = np.empty(3, dtype=np.int64)
    x = np.empty(3)
    best_d = np.inf
    for mask in range(1, 1 << m):
        na = 0
        for i in range(m):
            if mask >> i & 1:
                idx[na] = i
                na += 1
        for a in range(na):
            ia = idx[a]
            for b in range(na):
                ib = idx[b]
                G[a, b] = PN[ia, 0] * PN[ib, 0] + PN[ia, 1] * PN[ib, 1] + PN[ia, 2] * PN[ib, 2]
            rhs[a] = (PN[ia, 0] * (PP[ia, 0] - goal[0]) + PN[ia, 1] * (PP[ia, 1] - goal[1])
                      + PN[ia, 2] * (PP[ia, 2] - goal[2]))
        if not _solve_small(G, rhs, na, lam):
            continue
        for k in range(3):
            x[k] = goal[k]
            for a in range(na):
                x[k] += lam[a] * PN[idx[a], k]
        ok = True
        for i in range(m):
            if PN[i, 0] * (x[0] - PP[i, 0]) + PN[i, 1] * (x[1] - PP[i, 1]) + PN[i, 2] * (x[2] - PP[i, 2]) < -1e-12:
                ok = False
        if ok:
            d = (x[0] - goal[0]) ** 2 + (x[1] - goal[1]) ** 2 + (x[2] - goal[2]) ** 2
            if d < best_d:
                best_d = d
                out[:] = x


@_jit
def god_object(kinds, P, T, start, goal, r, out):
    """Move the proxy from ``start`` toward ``goal`` without entering any grown object (Zilles & Salisbury 1995).

    Each surface met adds its tangent plane as a constraint (up to three: edges and corners) and the proxy heads
    for the nearest point to the goal on the allowed side of them. On a curved surface the tangent plane leads
    away from the surface; when the proxy ends up off every constraining surface the planes are dropped and the
    search starts again from there, which walks it onto the surface point nearest the goal in a few rounds.
    """
    PN = np.empty((4, 3))
    PP = np.empty((4, 3))
    m = 0
    p = start.copy()
    target = np.empty(3)
    x = np.empty(3)
    n = np.empty(3)
    for _ in range(12):
        project(goal, PN, PP, m, target)
        if not first_hit(kinds, P, T, p, target, r, x, n):
            if m == 0:
                out[:] = target
                return
            d, _, _, _, _ = nearest(kinds, P, T, target[0], target[1], target[2])
            still = True  # (numpy.allclose's rule with atol 1e-12, rtol 1e-5)
            for k in range(3):
                if abs(target[k] - p[k]) > 1e-12 + 1e-5 * abs(p[k]):
                    still = False
            if d - r <= 1e-9 or still:
                out[:] = target
                return
            p[:] = target  # left the curved surface: re-linearise from here
            m = 0
            continue
        p[:] = x
        if m == 3:  # keep the three most recent planes
            for i in range(2):
                PN[i, :] = PN[i + 1, :]
                PP[i, :] = PP[i + 1, :]
            m = 2
        PN[m, :] = n
        PP[m, :] = x
        m += 1
    out[:] = p


@_jit
def push_out(kinds, P, T, x, r):
    """Safeguard: if ``x`` lies inside a grown object (where two surfaces meet at an angle the tangent-plane steps
    can cut a corner), move it out along the deepest object's normal until it is outside everything."""
    for _ in range(16):
        d, n0, n1, n2, _ = nearest(kinds, P, T, x[0], x[1], x[2])
        gap = d - r
        if gap >= -1e-12:
            return
        s = -gap + 1e-12
        x[0] += s * n0
        x[1] += s * n1
        x[2] += s * n2


@_jit
def twist_about(R, a0, a1, a2):
    """Twist angle [rad] of rotation R about the unit axis a (swing-twist decomposition of its quaternion)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        w = 0.25 * s
        v0, v1, v2 = (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        s = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2.0
        w = (R[2, 1] - R[1, 2]) / s
        v0, v1, v2 = 0.25 * s, (R[1, 0] + R[0, 1]) / s, (R[2, 0] + R[0, 2]) / s
    elif R[1, 1] >= R[2, 2]:
        s = math.sqrt(1.0 + R[1, 1] - R[2, 2] - R[0, 0]) * 2.0
        w = (R[0, 2] - R[2, 0]) / s
        v0, v1, v2 = (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[2, 1] + R[1, 2]) / s
    else:
        s = math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2.0
        w = (R[1, 0] - R[0, 1]) / s
        v0, v1, v2 = (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s
    if w < 0.0:
        w, v0, v1, v2 = -w, -v0, -v1, -v2
    return 2.0 * math.atan2(v0 * a0 + v1 * a1 + v2 * a2, w)


@_jit
def _wrap(a):
    """a wrapped to [−π, π]."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


@_jit
def render_tick(kinds, P, M, T, state, goal, R, has_rotation, radius, contact_radius, k_twist, torsion_slip, dt, out):
    """One rendering tick for a spherical fingertip at ``goal`` (rotation R if ``has_rotation``).

    Frictionless proxy by the god object, then the friction cone (Harwin & Melder 2002): the proxy sticks while
    the tangential pull k·|stuck − free| stays within μ_s k·depth, slides at the dynamic cone's edge μ_d once it
    breaks away, and sticks again when the pull falls within the dynamic cone (hysteresis). The torsional proxy
    about the contact normal is the soft-finger model (Barbagli et al. 2004) with the torsional friction bound of a
    Hertzian contact disc of radius a, (3π/16) μ a F_n (Howe & Cutkosky), with the same stick/slip rule and a switch
    to disable slip. ``k_twist`` < 0 means the default k a². The material's damping b adds −b v_n along the normal,
    v_n the finger's velocity into the surface over the tick ``dt`` [s], limited so that the normal force never
    pulls the finger in (friction bounds stay those of the spring force). ``state`` (NSTATE) is updated, ``out``
    (NOUT) filled.
    """
    v0 = v1 = v2 = 0.0
    if state[S_HAS_PREV] != 0.0 and dt > 0.0:
        v0, v1, v2 = (goal[0] - state[S_PREV]) / dt, (goal[1] - state[S_PREV + 1]) / dt, (goal[2] - state[S_PREV + 2]) / dt
    state[S_PREV], state[S_PREV + 1], state[S_PREV + 2] = goal[0], goal[1], goal[2]
    state[S_HAS_PREV] = 1.0
    free = np.empty(3)
    god_object(kinds, P, T, state[0:3], goal, radius, free)
    push_out(kinds, P, T, free, radius)
    d, n0, n1, n2, idx = nearest(kinds, P, T, free[0], free[1], free[2])
    g0, g1, g2 = free[0] - goal[0], free[1] - goal[1], free[2] - goal[2]
    depth2 = g0 * g0 + g1 * g1 + g2 * g2
    out[:] = 0.0
    out[O_OBJECT] = idx
    if depth2 <= 1e-24:  # nothing holds the proxy back: free space
        state[0:3] = free
        state[S_CONTACT] = 0.0
        state[S_SLIDING] = 0.0
        out[O_NORMAL], out[O_NORMAL + 1], out[O_NORMAL + 2] = n0, n1, n2
        out[O_PROXY : O_PROXY + 3] = free
        return
    k, mus, mud = M[idx, 0], M[idx, 1], M[idx, 2]
    # The frictionless force k (free − goal) defines the contact normal for friction (at an edge or corner it is
    # not any single face's normal), and its length the depth: then F_n = k·depth and F_t = k·|proxy − free|.
    depth = math.sqrt(depth2)
    if depth > 1e-15:
        n0, n1, n2 = g0 / depth, g1 / depth, g2 / depth
    if state[S_CONTACT] == 0.0:
        state[0:3] = free
        state[S_SLIDING] = 0.0
        if has_rotation:
            state[S_TWIST] = twist_about(R, n0, n1, n2)
    # the stuck proxy stays where it was, moved into the plane through the frictionless proxy normal to n
    s = (state[0] - free[0]) * n0 + (state[1] - free[1]) * n1 + (state[2] - free[2]) * n2
    st0, st1, st2 = state[0] - s * n0, state[1] - s * n1, state[2] - s * n2
    t0, t1, t2 = st0 - free[0], st1 - free[1], st2 - free[2]
    t_len = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    limit_s, limit_d = mus * depth, mud * depth
    target = np.empty(3)
    if state[S_SLIDING] != 0.0 and t_len <= limit_d:
        state[S_SLIDING] = 0.0
    elif state[S_SLIDING] == 0.0 and t_len > limit_s:
        state[S_SLIDING] = 1.0
    if state[S_SLIDING] == 0.0:
        target[0], target[1], target[2] = st0, st1, st2
    else:
        f = limit_d / t_len
        target[0], target[1], target[2] = free[0] + f * t0, free[1] + f * t1, free[2] + f * t2
    # move from the frictionless proxy toward the friction target without entering anything
    x = np.empty(3)
    nn = np.empty(3)
    proxy = x if first_hit(kinds, P, T, free, target, radius, x, nn) else target
    push_out(kinds, P, T, proxy, radius)
    state[0:3] = proxy
    state[S_CONTACT] = 1.0
    for i in range(3):
        out[O_FORCE + i] = k * (proxy[i] - goal[i])
    b = M[idx, 3]
    if b > 0.0:
        fs = out[0] * n0 + out[1] * n1 + out[2] * n2
        fd = max(-b * (v0 * n0 + v1 * n1 + v2 * n2), -fs)  # pushes back on a finger moving in, never pulls
        out[0] += fd * n0
        out[1] += fd * n1
        out[2] += fd * n2
    torque = 0.0
    if has_rotation:
        kt = k_twist if k_twist >= 0.0 else k * contact_radius * contact_radius
        phi_f = twist_about(R, n0, n1, n2)
        fn = max(out[0] * n0 + out[1] * n1 + out[2] * n2, 0.0)
        mu = mud if state[S_TWIST_SLIDING] != 0.0 else mus
        tmax = 3.0 * math.pi / 16.0 * mu * contact_radius * fn
        diff = _wrap(state[S_TWIST] - phi_f)
        if torsion_slip and kt * abs(diff) > tmax:
            state[S_TWIST_SLIDING] = 1.0
            tmax_d = 3.0 * math.pi / 16.0 * mud * contact_radius * fn
            diff = math.copysign(tmax_d / kt, diff) if kt > 0.0 else 0.0
            state[S_TWIST] = phi_f + diff
        else:
            state[S_TWIST_SLIDING] = 0.0
        torque = kt * diff
    out[O_TORQUE] = torque
    out[O_NORMAL], out[O_NORMAL + 1], out[O_NORMAL + 2] = n0, n1, n2
    out[O_PROXY : O_PROXY + 3] = proxy
    out[O_DEPTH] = depth
    out[O_SLIDING] = state[S_SLIDING]
    out[O_TWIST_SLIDING] = state[S_TWIST_SLIDING]
    out[O_CONTACT] = 1.0


@_jit
def carry_state(state, c_old, c_new, R_delta, twist_delta):
    """Move a stuck contact with the object it touches: the proxy rides along (rotated by R_delta about the
    object's old centre, then translated to the new one) and the torsional proxy turns by twist_delta."""
    if state[S_CONTACT] == 0.0:
        return
    d0, d1, d2 = state[0] - c_old[0], state[1] - c_old[1], state[2] - c_old[2]
    for k in range(3):
        state[k] = R_delta[k, 0] * d0 + R_delta[k, 1] * d1 + R_delta[k, 2] * d2 + c_new[k]
    state[S_TWIST] += twist_delta
