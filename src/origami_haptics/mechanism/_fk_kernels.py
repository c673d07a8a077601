"""Compiled kernels (numba) of the forward kinematics by the degree-8 polynomial: every real solution of one q.

Private to the ``mechanism`` subpackage; :func:`origami_haptics.mechanism.fk.fk_all` and friends are the checked
entry points. The polynomial (paper eq. 12) comes from ``tools/derive_fk_coefficients.py``; its real roots are found
on the unit circle by Aberth–Ehrlich (:func:`circle_roots`), each candidate pose is polished by Newton on the leg
constraints (:mod:`._kin_kernels`).
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.jit import jit as _jit, jit_batch as _jit_batch
from origami_haptics.mechanism._fk_coefficients import fk_coefficients as _fk_coefficients_py
from origami_haptics.mechanism._kin_kernels import (
    _AU, _C, _HH, _IR, _L, _LR, _P, _RL, _SY, FK_RESIDUAL_TOL, det4, newton, residual, same_sign, system, wrap,
)

__all__: list[str] = []

#: Two FK solutions closer than this [m, θ weighted by h/2] are one.
FK_DEDUP_TOL = 1e-8
MAX_SOL = 8

_fkc = _jit(_fk_coefficients_py)


@_jit
def fk_polynomial(gp, q, G, coef):
    """The degree-8 polynomial in t = tan(θ/2) (paper eq. 12) for leg angles q: fills G_i = (A_i − C_i)/L (4×3)
    and coef (9, ascending). Lengths are divided by L so that the coefficients are of order one. The
    coefficients of wΔ and w²N come from the sympy-generated code (tools/derive_fk_coefficients.py), the
    products P = |w²N|² − l² (wΔ)² w² are exact polynomial arithmetic."""
    L = gp[_L]
    for i in range(4):
        cq, sq = math.cos(q[i]), math.sin(q[i])
        G[i, 0] = (gp[_P + 3 * i] + L * gp[_AU + 2 * i] * cq - gp[_C + 3 * i]) / L
        G[i, 1] = (gp[_P + 3 * i + 1] + L * gp[_AU + 2 * i + 1] * cq - gp[_C + 3 * i + 1]) / L
        G[i, 2] = (gp[_P + 3 * i + 2] - L * sq - gp[_C + 3 * i + 2]) / L
    res = _fkc(
        G[1, 0] - G[0, 0], G[1, 1] - G[0, 1], G[1, 2] - G[0, 2],
        G[2, 0] - G[0, 0], G[2, 1] - G[0, 1], G[2, 2] - G[0, 2],
        G[3, 0] - G[0, 0], G[3, 1] - G[0, 1], G[3, 2] - G[0, 2],
        2.0 * gp[_HH] / L,
    )
    c = np.empty(18)
    for k in range(18):
        c[k] = res[k]
    lt2 = (gp[_LR] / L) ** 2
    dd = np.zeros(5)
    for i in range(3):
        for j in range(3):
            dd[i + j] += c[i] * c[j]
    w2 = np.array([1.0, 0.0, 2.0, 0.0, 1.0])  # (1 + t²)²
    coef[:] = 0.0
    for i in range(5):
        for j in range(5):
            coef[i + j] -= lt2 * dd[i] * w2[j]
    for k in range(3):
        for i in range(5):
            for j in range(5):
                coef[i + j] += c[3 + 5 * k + i] * c[3 + 5 * k + j]


def _half_angle_to_circle() -> np.ndarray:
    """The 9×9 complex matrix that maps a polynomial in t = tan(θ/2) to one in z = e^{iθ}.

    t = −i (z − 1)/(z + 1) and 1 + t² = 4z/(z + 1)², so P(t)/(1 + t²)⁴ = Z(z)/(256 z⁴) with
    Z(z) = Σ_k c_k (−i)^k (z − 1)^k (z + 1)^{8−k}: real θ are the roots of Z on the unit circle, and θ = ±π
    (z = −1, t = ∞) is an ordinary root, as well conditioned as any other.
    """
    P = np.polynomial.polynomial
    M = np.zeros((9, 9), dtype=np.complex128)
    for k in range(9):
        col = P.polymul(P.polypow([-1.0, 1.0], k), P.polypow([1.0, 1.0], 8 - k)) * (-1j) ** k
        M[: col.size, k] = col
    return M


_T_TO_Z = _half_angle_to_circle()
_T_TO_Z_RE = np.ascontiguousarray(_T_TO_Z.real)
_T_TO_Z_IM = np.ascontiguousarray(_T_TO_Z.imag)


@_jit
def circle_roots(coef, thetas) -> int:
    """Real roots θ of the trigonometric polynomial whose half-angle form has coefficients ``coef`` (9,
    ascending in tan(θ/2)); fills ``thetas`` (8) and returns how many were found.

    The roots are those of Z(z) (see :func:`_half_angle_to_circle`) on the unit circle, found by the
    Aberth–Ehrlich simultaneous iteration (all roots at once, cubic convergence for simple roots, linear for the
    double roots of the symmetric pose); a root counts as real when | |z| − 1 | ≤ 1e-4. The roots need only be
    good starting points: every candidate is polished on the full kinematics afterwards.
    """
    ar = np.zeros(9)
    ai = np.zeros(9)
    amax = 0.0
    for j in range(9):
        for k in range(9):
            ar[j] += _T_TO_Z_RE[j, k] * coef[k]
            ai[j] += _T_TO_Z_IM[j, k] * coef[k]
        amax = max(amax, math.sqrt(ar[j] ** 2 + ai[j] ** 2))
    if amax == 0.0:
        return 0
    hi = 8
    while hi > 0 and math.sqrt(ar[hi] ** 2 + ai[hi] ** 2) < 1e-13 * amax:
        hi -= 1
    lo = 0
    while lo < hi and math.sqrt(ar[lo] ** 2 + ai[lo] ** 2) < 1e-13 * amax:
        lo += 1  # roots at z = 0 are not on the circle
    deg = hi - lo
    if deg == 0:
        return 0
    cr = np.empty(deg + 1)
    ci = np.empty(deg + 1)
    for k in range(deg + 1):
        cr[k], ci[k] = ar[lo + k] / amax, ai[lo + k] / amax
    zr = np.empty(deg)
    zi = np.empty(deg)
    _aberth_start(cr, ci, deg, zr, zi)
    for _ in range(300):
        worst = 0.0
        for k in range(deg):
            # Horner for p and p' at z_k, in real arithmetic (complex division is the costly operation)
            pr, pi_ = cr[deg], ci[deg]
            dr, di = 0.0, 0.0
            xr, xi = zr[k], zi[k]
            for j in range(deg - 1, -1, -1):
                dr, di = dr * xr - di * xi + pr, dr * xi + di * xr + pi_
                pr, pi_ = pr * xr - pi_ * xi + cr[j], pr * xi + pi_ * xr + ci[j]
            if pr == 0.0 and pi_ == 0.0:
                continue
            den = dr * dr + di * di
            if den == 0.0:
                continue
            rr = (pr * dr + pi_ * di) / den  # ratio = p / p'
            ri = (pi_ * dr - pr * di) / den
            sr, si = 0.0, 0.0
            for j in range(deg):
                if j != k:
                    ur, ui = xr - zr[j], xi - zi[j]
                    un = ur * ur + ui * ui
                    if un > 0.0:
                        sr += ur / un
                        si -= ui / un
            # w = ratio / (1 − ratio · s): the Aberth correction
            er, ei = 1.0 - (rr * sr - ri * si), -(rr * si + ri * sr)
            en = er * er + ei * ei
            if en > 0.0:
                wr, wi = (rr * er + ri * ei) / en, (ri * er - rr * ei) / en
            else:
                wr, wi = rr, ri
            if not (math.isfinite(wr) and math.isfinite(wi)):
                wr, wi = rr, ri
            zr[k] -= wr
            zi[k] -= wi
            worst = max(worst, math.sqrt(wr * wr + wi * wi) / (1.0 + math.sqrt(zr[k] ** 2 + zi[k] ** 2)))
        # 1e-7 is plenty for starting points (simple roots converge cubically, so they are exact by then), and
        # double roots, which converge only linearly and jitter at √eps, stop in a few dozen iterations.
        if worst < 1e-7:
            break
    n = 0
    for k in range(deg):
        if abs(math.sqrt(zr[k] ** 2 + zi[k] ** 2) - 1.0) <= 1e-4:
            thetas[n] = math.atan2(zi[k], zr[k])
            n += 1
    return n


@_jit
def _aberth_start(cr, ci, deg, zr, zi):
    """Starting points from the Newton polygon of |coefficients| (Bini 1996): roots are put on circles whose
    radii follow the upper convex hull of (k, log|c_k|), which cuts the Aberth iterations several-fold."""
    lg = np.empty(deg + 1)
    for k in range(deg + 1):
        m = math.sqrt(cr[k] ** 2 + ci[k] ** 2)
        lg[k] = math.log(m) if m > 0.0 else -1e300
    hull = np.empty(deg + 1, dtype=np.int64)
    nh = 0
    for k in range(deg + 1):
        while nh >= 2:
            i, j = hull[nh - 2], hull[nh - 1]
            # drop j if it lies on or below the chord from i to k
            if (lg[j] - lg[i]) * (k - i) <= (lg[k] - lg[i]) * (j - i):
                nh -= 1
            else:
                break
        hull[nh] = k
        nh += 1
    idx = 0
    for h in range(nh - 1):
        i, j = hull[h], hull[h + 1]
        radius = math.exp((lg[i] - lg[j]) / (j - i))
        cnt = j - i
        for m in range(cnt):
            ang = 2.0 * math.pi * m / cnt + 2.0 * math.pi * h / deg + 0.4
            zr[idx] = radius * math.cos(ang)
            zi[idx] = radius * math.sin(ang)
            idx += 1


@_jit
def _pose_dist(rl, a, b) -> float:
    dth = wrap(a[3] - b[3])
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2 + (rl * dth) ** 2)


@_jit
def fk_all_one(gp, q, out, out_res, out_det) -> int:
    """Every real FK solution of one q into out (8, 4), sorted by z; returns their number.

    Real roots θ of the degree-8 polynomial (:func:`circle_roots`); per root, D from U X = b: X in the plane of
    the two rows of U whose cross product is largest (solved exactly there), plus ±√(l² − |X_p|²) along that
    cross product, which is the third row's direction only in the degenerate case. One of the two signs is the
    solution; where det U ≡ 0 (the symmetric pose) both are, the mirror-image pair. Each candidate is polished
    by Newton on the four constraints, kept if every residual ≤ FK_RESIDUAL_TOL, and de-duplicated.
    """
    L, hh, rl = gp[_L], gp[_HH], gp[_RL]
    G = np.empty((4, 3))
    coef = np.empty(9)
    fk_polynomial(gp, q, G, coef)
    thetas = np.empty(8)
    nroot = circle_roots(coef, thetas)
    lt2 = (gp[_LR] / L) ** 2
    count = 0
    cand = np.empty(4)
    f = np.empty(4)
    A = np.empty((4, 4))
    B = np.empty(4)
    U = np.empty((3, 3))
    b = np.empty(3)
    Q1 = np.empty(3)
    nrm = np.empty(3)
    pair = np.empty((2, 4))
    pres = np.empty(2)
    for r in range(nroot):
        th = thetas[r]
        st, ct = math.sin(th), math.cos(th)
        # Q_i = G_i − σy_i (h/2) e(θ), e = (−sin θ, cos θ, 0), lengths / L; X = D − Q_1; u_k = Q_k − Q_1
        for i in range(4):
            sy = gp[_SY + i] * hh / L
            qx, qy, qz = G[i, 0] + sy * st, G[i, 1] - sy * ct, G[i, 2]
            if i == 0:
                Q1[0], Q1[1], Q1[2] = qx, qy, qz
            else:
                U[i - 1, 0], U[i - 1, 1], U[i - 1, 2] = qx - Q1[0], qy - Q1[1], qz - Q1[2]
        for i in range(3):
            b[i] = 0.5 * (U[i, 0] ** 2 + U[i, 1] ** 2 + U[i, 2] ** 2)
        best, bi, bj = -1.0, 0, 1
        for i in range(3):
            for j in range(i + 1, 3):
                cx = U[i, 1] * U[j, 2] - U[i, 2] * U[j, 1]
                cy = U[i, 2] * U[j, 0] - U[i, 0] * U[j, 2]
                cz = U[i, 0] * U[j, 1] - U[i, 1] * U[j, 0]
                n2 = cx * cx + cy * cy + cz * cz
                if n2 > best:
                    best, bi, bj = n2, i, j
                    nrm[0], nrm[1], nrm[2] = cx, cy, cz
        if not best > 0.0:
            continue
        nn = math.sqrt(best)
        gii = U[bi, 0] ** 2 + U[bi, 1] ** 2 + U[bi, 2] ** 2
        gjj = U[bj, 0] ** 2 + U[bj, 1] ** 2 + U[bj, 2] ** 2
        gij = U[bi, 0] * U[bj, 0] + U[bi, 1] * U[bj, 1] + U[bi, 2] * U[bj, 2]
        gdet = gii * gjj - gij * gij  # = |u_i × u_j|² > 0
        al = (gjj * b[bi] - gij * b[bj]) / gdet
        be = (gii * b[bj] - gij * b[bi]) / gdet
        xp0 = al * U[bi, 0] + be * U[bj, 0]
        xp1 = al * U[bi, 1] + be * U[bj, 1]
        xp2 = al * U[bi, 2] + be * U[bj, 2]
        lam = math.sqrt(max(lt2 - (xp0 * xp0 + xp1 * xp1 + xp2 * xp2), 0.0)) / nn
        # Of the two signs, the solution satisfies all four constraints at once; the other misses the third row
        # of U unless U is (nearly) singular. Polish only the candidates within a factor of the better one, so
        # that Newton does not wander from a start that is no solution at all.
        for sgn_i in range(2):
            sgn = 1.0 - 2.0 * sgn_i
            pair[sgn_i, 0] = (Q1[0] + xp0 + sgn * lam * nrm[0]) * L
            pair[sgn_i, 1] = (Q1[1] + xp1 + sgn * lam * nrm[1]) * L
            pair[sgn_i, 2] = (Q1[2] + xp2 + sgn * lam * nrm[2]) * L
            pair[sgn_i, 3] = th / gp[_IR]  # the polynomial's root is the plate's θ; poses carry the tactor's (r θ)
            pres[sgn_i] = residual(gp, pair[sgn_i], q)
        floor = min(pres[0], pres[1])
        for sgn_i in range(2):
            if pres[sgn_i] > 10.0 * floor + 1e-6 * gp[_LR]:
                continue
            cand[:] = pair[sgn_i]
            newton(gp, cand, q, 15, 1e-15)
            res = residual(gp, cand, q)
            if not res <= FK_RESIDUAL_TOL:
                continue
            cand[3] = wrap(cand[3] * gp[_IR]) / gp[_IR]  # wrapped as a plate angle (exact when r = 1)
            dup = False
            for s in range(count):
                if _pose_dist(rl, cand, out[s]) <= FK_DEDUP_TOL:
                    dup = True
                    break
            if dup or count >= MAX_SOL:
                continue
            pos = count  # insertion by z, lowest first
            while pos > 0 and out[pos - 1, 2] > cand[2]:
                out[pos] = out[pos - 1]
                out_res[pos] = out_res[pos - 1]
                out_det[pos] = out_det[pos - 1]
                pos -= 1
            out[pos] = cand
            out_res[pos] = res
            system(gp, cand, q, f, A, B)
            out_det[pos] = det4(A)
            count += 1
    return count


@_jit_batch
def fk_all_batch(gp, qs):
    n = qs.shape[0]
    out = np.full((n, MAX_SOL, 4), np.nan)
    res = np.full((n, MAX_SOL), np.nan)
    dets = np.full((n, MAX_SOL), np.nan)
    count = np.zeros(n, dtype=np.int64)
    for k in range(n):
        count[k] = fk_all_one(gp, qs[k], out[k], res[k], dets[k])
    return out, res, dets, count


@_jit_batch
def fk_pick_into(gp, qs, refs, mode_sign, use_mode, out) -> int:
    """For each q, into out (n, 4): the FK solution nearest refs[k]; with use_mode only those whose det A has
    mode_sign. Returns the index of the first q without such a solution, or −1."""
    first_missing = -1
    sols = np.empty((MAX_SOL, 4))
    res = np.empty(MAX_SOL)
    dets = np.empty(MAX_SOL)
    rl = gp[_RL]
    for k in range(qs.shape[0]):
        cnt = fk_all_one(gp, qs[k], sols, res, dets)
        best = np.inf
        for s in range(cnt):
            if use_mode and not same_sign(dets[s], mode_sign):
                continue
            dist = _pose_dist(rl, sols[s], refs[k])
            if dist < best:
                best = dist
                out[k] = sols[s]
        if best == np.inf:
            out[k] = np.nan
            if first_missing < 0:
                first_missing = k
    return first_missing
