"""Compiled god-object search (Zilles & Salisbury 1995): the proxy moved toward the finger without entering any
grown object, with up to three tangent-plane constraints (edges, corners)."""

from __future__ import annotations

import numpy as np

from origami_haptics._util.jit import jit as _jit
from origami_haptics.haptics._geometry import ON_SURFACE, first_hit, nearest

__all__: list[str] = []  # private kernels, imported by name

#: Rounds of the proxy search: on a flat face it settles in 2, on a sphere each round shrinks the angle to the
#: nearest point by about depth / (radius + r).
MAX_ROUNDS = 40
#: A round that moves the proxy less than this [m] ends the search.
CONVERGED = 1e-10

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
    for _ in range(MAX_ROUNDS):
        project(goal, PN, PP, m, target)
        if not first_hit(kinds, P, T, p, target, r, x, n):
            if m == 0:
                out[:] = target
                return
            step2 = (target[0] - p[0]) ** 2 + (target[1] - p[1]) ** 2 + (target[2] - p[2]) ** 2
            if m == 1:
                # on a flat face the target, on the surface with the plane's own normal, is the answer
                d, e0, e1, e2, _ = nearest(kinds, P, T, target[0], target[1], target[2])
                if d - r <= ON_SURFACE and e0 * PN[0, 0] + e1 * PN[0, 1] + e2 * PN[0, 2] >= 1.0 - 1e-15:
                    out[:] = target
                    return
            if step2 <= CONVERGED * CONVERGED:
                out[:] = target
                return
            # Re-linearise from here: on a curved surface the tangent plane has led off it, and only a round that
            # no longer moves the proxy shows it rests where the goal is nearest (stopping as soon as the target
            # is within a tolerance of the surface would leave it short by sqrt(2 ρ tol), micrometres)
            p[:] = target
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

