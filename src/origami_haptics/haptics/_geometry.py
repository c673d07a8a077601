"""Compiled geometry of the rendering: signed distances, nearest objects and exact segment entry tests for the
packed shapes (the one implementation: :mod:`shapes` packs, these compute).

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

from origami_haptics._util.jit import jit as _jit
from origami_haptics.haptics.kinds import ShapeKind

__all__: list[str] = []  # private kernels, imported by name

PLANE, SPHERE, BOX, MESH = int(ShapeKind.PLANE), int(ShapeKind.SPHERE), int(ShapeKind.BOX), int(ShapeKind.MESH)
NO_HIT = -1.0
#: A segment starting this close to a grown surface [m] (or inside it) counts as starting on it.
ON_SURFACE = 1e-9
#: ... and enters at its start only if n·u is below −HEADING_IN (a tangent move has |n·u| at rounding level).
HEADING_IN = 1e-9
#: A box's rounded edge or corner is entered where the grown surface is within this [m] (Newton's method on the
#: distance, from outside: the point reported is at most this far outside the surface, never inside).
ENTRY_TOL = 1e-10
#: Newton steps for that entry: quadratic convergence needs a handful; at a tangent entry (a double root) the
#: rate is 1/2 per step, and 60 steps take a 1 m gap below ENTRY_TOL.
MAX_NEWTON = 60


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
    if dist2 <= (r + ON_SURFACE) * (r + ON_SURFACE):
        return 0.0 if g0 * u0 + g1 * u1 + g2 * u2 < -HEADING_IN * math.sqrt(dist2) else NO_HIT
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
    """Where the segment a + t u (0 ≤ t ≤ length, |u| = 1) first enters object i grown by r, or NO_HIT.

    A start on the grown surface or inside it (within ``ON_SURFACE``) is a hit at t = 0 only if the segment heads
    deeper, n·u < −``HEADING_IN``: every grown shape here is convex (a mesh is tested triangle by triangle, each
    grown triangle convex), so its signed distance is convex along the segment and a segment that does not head
    in at its start never gets deeper. A proxy resting on a surface then slides along its tangent plane (which lies
    outside a convex shape) instead of stalling at t = 0, and a proxy a rounding error inside can leave.
    """
    kind = kinds[i]
    p = P[i]
    if kind != MESH:
        d, n0, n1, n2 = sdf(kinds, P, T, i, a0, a1, a2)
        if d - r <= ON_SURFACE:
            return 0.0 if n0 * u0 + n1 * u1 + n2 * u2 < -HEADING_IN else NO_HIT
    if kind == PLANE:
        dn = u0 * p[0] + u1 * p[1] + u2 * p[2]
        if dn >= 0.0:
            return NO_HIT  # parallel or moving away
        t = -(a0 * p[0] + a1 * p[1] + a2 * p[2] - p[3] - r) / dn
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
        return t if 0.0 <= t <= length else NO_HIT  # (the start is outside: t < 0 means moving away)
    if kind == BOX:
        # slab test on the box grown by r along its axes; in an edge or corner region (where the grown box is
        # rounded) Newton's method on the exact distance from there (see below)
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
        # f(t) = sdf − r along the segment is convex (the grown box is convex) and, outside the box, smooth with
        # f' = n·u. f lies above its tangent, so from a point outside (f > 0) heading in (f' < 0) the tangent's
        # zero t − f/f' never passes the entry, and f' ≥ 0 means f never falls again: no entry. Newton converges
        # quadratically; sphere tracing (t += f) only by a factor 1 − |n·u| per step, and at a grazing entry
        # (|n·u| ≈ 0.3 at an edge) 40 steps left it short of the tolerance and the entry was missed: the proxy was
        # then carried inside the box and push_out moved it off sideways, out of the friction cone.
        t = t0
        for _ in range(MAX_NEWTON):
            d, n0, n1, n2 = sdf(kinds, P, T, i, a0 + t * u0, a1 + t * u1, a2 + t * u2)
            gap = d - r
            slope = n0 * u0 + n1 * u1 + n2 * u2
            if gap <= ENTRY_TOL:
                return t if slope < 0.0 else NO_HIT
            if slope >= 0.0:
                return NO_HIT
            t -= gap / slope
            if t > t1:
                return NO_HIT
        # not converged (an entry all but tangent, where Newton's rate falls to 1/2 per step): t is still outside
        # and before the entry, which exists if the segment's end of the slab interval is inside
        d, _, _, _ = sdf(kinds, P, T, i, a0 + t1 * u0, a1 + t1 * u1, a2 + t1 * u2)
        return t if d - r < 0.0 else NO_HIT
    return _mesh_enter(T, int(p[0]), int(p[1]), a0, a1, a2, u0, u1, u2, length, r)[0]


@_jit
def _mesh_enter(T, first, count, a0, a1, a2, u0, u1, u2, length, r):
    """(t, triangle) of the first grown triangle of a mesh the segment enters; (NO_HIT, −1) if none."""
    best, bk = NO_HIT, -1
    for k in range(first, first + count):
        t = _triangle_enter(T, k, a0, a1, a2, u0, u1, u2, length, r)
        if t != NO_HIT and (best == NO_HIT or t < best):
            best, bk = t, k
    return best, bk


@_jit
def first_hit(kinds, P, T, a, b, r, x, n):
    """First point x on the segment a→b where a grown object is entered, and its normal n; False if none."""
    s0, s1, s2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    length = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    if length == 0.0:
        return False
    u0, u1, u2 = s0 / length, s1 / length, s2 / length
    best, hit, tri = np.inf, -1, -1
    for i in range(kinds.shape[0]):
        if kinds[i] == MESH:
            t, k = _mesh_enter(T, int(P[i, 0]), int(P[i, 1]), a[0], a[1], a[2], u0, u1, u2, length, r)
        else:
            t, k = enter(kinds, P, T, i, a[0], a[1], a[2], u0, u1, u2, length, r), -1
        if t != NO_HIT and t < best:
            best, hit, tri = t, i, k
    if hit < 0:
        return False
    x[0], x[1], x[2] = a[0] + best * u0, a[1] + best * u1, a[2] + best * u2
    if tri < 0:
        _, n[0], n[1], n[2] = sdf(kinds, P, T, hit, x[0], x[1], x[2])
        return True
    # a mesh: the normal of the grown triangle that was entered, not of the mesh's nearest triangle (at an edge
    # the two tie, and the other one's plane would not constrain the move: the proxy would stall)
    c0, c1, c2 = closest_on_triangle(T, tri, x[0], x[1], x[2])
    g0, g1, g2 = x[0] - c0, x[1] - c1, x[2] - c2
    gl = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
    if gl > 0.0:
        n[0], n[1], n[2] = g0 / gl, g1 / gl, g2 / gl
    else:
        n[0], n[1], n[2] = T[tri, 3, 0], T[tri, 3, 1], T[tri, 3, 2]
    return True


