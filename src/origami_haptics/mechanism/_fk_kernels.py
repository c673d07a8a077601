"""Compiled kernels (numba) of the forward kinematics by the degree-8 polynomial: every real solution of one q.

Private to the ``mechanism`` subpackage; :func:`origami_haptics.mechanism.fk.fk_all` and friends are the checked
entry points. The polynomial (paper eq. 12) comes from ``tools/derive_fk_coefficients.py``. Only its real roots are
wanted, so they are isolated on the real line directly (:func:`real_thetas`): two charts, t = tan(θ/2) for
|θ| ≤ 90° and s = 1/t for |θ| ≥ 90°, each cut by a fixed grid into cells that a Taylor bound either proves empty,
proves to hold exactly one root (then found by bracketed Newton), or splits. Each root gives D by back-substitution
and every candidate pose is polished by Newton on the four leg constraints (``_kin_kernels.system_cs``).
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.jit import jit as _jit, jit_batch as _jit_batch
from origami_haptics.mechanism._fk_coefficients import fk_coefficients as _fk_coefficients_py
from origami_haptics.mechanism._kin_kernels import (
    _AU, _C, _HH, _L, _LR, _P, _RL, _SY, FK_RESIDUAL_TOL, det4, same_sign, solve4, system_cs, wrap,
)

__all__: list[str] = []

#: Two FK solutions closer than this [m, θ weighted by h/2] are one.
FK_DEDUP_TOL = 1e-8
MAX_SOL = 8

_fkc = _jit(_fk_coefficients_py)


@_jit
def fk_polynomial_cs(gp, cq, sq, G, coef):
    """The degree-8 polynomial in t = tan(θ/2) (paper eq. 12) from the cosines and sines of the leg angles: fills
    G_i = (A_i − C_i)/L (4×3) and coef (9, ascending). Lengths are divided by L so that the coefficients are of
    order one. The coefficients of wΔ and w²N come from the sympy-generated code (tools/derive_fk_coefficients.py),
    the products P = |w²N|² − l² (wΔ)² w² are exact polynomial arithmetic (no allocation)."""
    L = gp[_L]
    for i in range(4):
        G[i, 0] = (gp[_P + 3 * i] + L * gp[_AU + 2 * i] * cq[i] - gp[_C + 3 * i]) / L
        G[i, 1] = (gp[_P + 3 * i + 1] + L * gp[_AU + 2 * i + 1] * cq[i] - gp[_C + 3 * i + 1]) / L
        G[i, 2] = (gp[_P + 3 * i + 2] - L * sq[i] - gp[_C + 3 * i + 2]) / L
    c = _fkc(
        G[1, 0] - G[0, 0], G[1, 1] - G[0, 1], G[1, 2] - G[0, 2],
        G[2, 0] - G[0, 0], G[2, 1] - G[0, 1], G[2, 2] - G[0, 2],
        G[3, 0] - G[0, 0], G[3, 1] - G[0, 1], G[3, 2] - G[0, 2],
        2.0 * gp[_HH] / L,
    )
    lt2 = (gp[_LR] / L) ** 2
    for k in range(9):
        coef[k] = 0.0
    # − l² (wΔ)² (1 + t²)²: (wΔ)² has degree 4, (1 + t²)² = 1 + 2t² + t⁴
    for i in range(3):
        for j in range(3):
            dd = lt2 * c[i] * c[j]
            coef[i + j] -= dd
            coef[i + j + 2] -= 2.0 * dd
            coef[i + j + 4] -= dd
    for k in range(3):
        for i in range(5):
            for j in range(5):
                coef[i + j] += c[3 + 5 * k + i] * c[3 + 5 * k + j]


@_jit
def fk_polynomial(gp, q, G, coef):
    """:func:`fk_polynomial_cs` from the leg angles themselves."""
    cq = np.empty(4)
    sq = np.empty(4)
    for i in range(4):
        cq[i], sq[i] = math.cos(q[i]), math.sin(q[i])
    fk_polynomial_cs(gp, cq, sq, G, coef)


# ----------------------------------------------------------------------------------------------- real roots
# Each chart is cut into cells uniform in θ (5.6°). Per cell, with f, f', f'' at its ends and M3 ≥ |f'''| on it
# (from Σ k(k−1)(k−2)|c_k| R^(k−3), R the cell's largest |t|), the Taylor quadratic from each end, within
# M3 δ³/6, either stays away from zero over half the cell (no root), or f' keeps one sign (monotone: with a sign
# change, exactly one root). Otherwise the cell is halved. Rounding is covered by a margin of 1e-14 Σ|c_k||t|^k.
_NCELL = 32
_GRID = np.tan(np.linspace(-np.pi / 4, np.pi / 4, _NCELL + 1))
_GRID[0], _GRID[_NCELL // 2], _GRID[_NCELL] = -1.0, 0.0, 1.0  # exact ends, shared by the two charts
_KK = np.arange(9)[:, None]
_POW = _GRID[None, :] ** _KK  # (9, N+1): t_j^k
_D1 = np.zeros_like(_POW)
_D1[1:] = _KK[1:] * _GRID[None, :] ** (_KK[1:] - 1)
_D2 = np.zeros_like(_POW)
_D2[2:] = _KK[2:] * (_KK[2:] - 1) * _GRID[None, :] ** (_KK[2:] - 2)
_RMAX = np.maximum(np.abs(_GRID[:-1]), np.abs(_GRID[1:]))
_D3B = np.zeros((9, _NCELL))
_D3B[3:] = _KK[3:] * (_KK[3:] - 1) * (_KK[3:] - 2) * _RMAX[None, :] ** (_KK[3:] - 3)
# Noise of a computed value of p at |t| ≤ 1: Horner's rounding (≤ 16 u Σ|c_k| ≤ 2e-14 max|c_k|) plus that of the
# coefficients themselves (~1e-13 max|c_k|): where the polynomial has a double root, e.g. at the symmetric pose,
# the computed coefficients may miss it by that much, and a cell within the noise of zero is never declared empty.
_NOISE = 2e-13
_HALF = 0.5 * np.diff(_GRID)
#: Width [in t] below which a cell that is neither empty nor monotone is taken as a double root (the symmetric
#: pose) or a pair of roots the arithmetic cannot separate; its point is polished like any other candidate. Below
#: _NEAR already when both ends are within ten times the noise of zero, and candidates closer than _NEAR are one.
_TINY = 1e-9
_NEAR = 1e-6
_NSTACK = 40
_NROOT = 32


@_jit
def _eval(c, x, noise):
    """p(x), p'(x), p''(x) of the degree-8 polynomial c (ascending), and ``noise`` (the stack's layout)."""
    p = c[8]
    dp = 0.0
    d2 = 0.0
    for j in range(7, -1, -1):
        d2 = d2 * x + dp
        dp = dp * x + p
        p = p * x + c[j]
    return p, dp, 2.0 * d2, noise


@_jit
def _newton_in(c, a, b, fa, fb, da, db):
    """The root of c in [a, b], where c is monotone and fa, fb have opposite signs: Newton from the end with the
    smaller Newton step, bisection whenever a step would leave the bracket."""
    if abs(fa) * abs(db) <= abs(fb) * abs(da):
        x, fx, dx = a, fa, da
    else:
        x, fx, dx = b, fb, db
    lo, hi, flo = a, b, fa
    for _ in range(100):
        xn = x - fx / dx if dx != 0.0 else 0.5 * (lo + hi)
        if not (lo <= xn <= hi):
            xn = 0.5 * (lo + hi)
        if abs(xn - x) <= 1e-12 * (1.0 + abs(x)):  # quadratic convergence: the error is now far below this step
            return xn
        x = xn
        fx, dx, _e, _s = _eval(c, x, 0.0)
        if fx == 0.0:
            return x
        if (fx > 0.0) == (flo > 0.0):
            lo, flo = x, fx
        else:
            hi = x
    return x


@_jit
def _extremum(c, x, lo, hi) -> float:
    """Newton on p' from x, kept in [lo, hi]: the double root itself (a simple root of p'), not a point of the
    band around it where p is within rounding of zero (so that both mirror-image poses come out of one θ)."""
    for _ in range(20):
        _f, d, e, _n = _eval(c, x, 0.0)
        if e == 0.0:
            return x
        xn = min(max(x - d / e, lo), hi)
        if abs(xn - x) <= 1e-15 * (1.0 + abs(x)):
            return xn
        x = xn
    return x


@_jit
def _empty_half(f, d, e, noise, H, m3) -> bool:
    """True if p has no zero within H of a point where p = f, p' = d (along the direction of travel), p'' = e."""
    if f < 0.0:
        f, d, e = -f, -d, -e
    low = min(f, f + d * H + 0.5 * e * H * H)
    if e > 0.0:
        v = -d / e
        if 0.0 < v < H:
            low = min(low, f + 0.5 * d * v)
    return low > m3 * H * H * H / 6.0 + noise


@_jit
def _monotone_half(d, e, H, m3) -> bool:
    """True if p' has no zero within H of a point where p' = d, p'' = e (along the direction of travel)."""
    d2 = d + e * H
    if (d > 0.0) != (d2 > 0.0):
        return False
    return min(abs(d), abs(d2)) > 0.5 * m3 * H * H


@_jit
def _tables(c, noise, vals, m3, easy):
    """p, p', p'' and the noise of p at the grid (rows of vals), the bound on |p‴| per cell, and easy[j] > 0 where
    the first-order bound from both ends already proves cell j empty (most cells: one vectorised pass)."""
    f, d, e = vals[0], vals[1], vals[2]
    c0, c1, c2, c3, c4, c5, c6, c7, c8 = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8]
    # point by point with the sums in registers (independent products: the table's point, not Horner's chain)
    for j in range(_NCELL + 1):
        f[j] = (c0 + c1 * _POW[1, j] + c2 * _POW[2, j] + c3 * _POW[3, j] + c4 * _POW[4, j] + c5 * _POW[5, j]
                + c6 * _POW[6, j] + c7 * _POW[7, j] + c8 * _POW[8, j])
        d[j] = (c1 + c2 * _D1[2, j] + c3 * _D1[3, j] + c4 * _D1[4, j] + c5 * _D1[5, j] + c6 * _D1[6, j]
                + c7 * _D1[7, j] + c8 * _D1[8, j])
        e[j] = (2.0 * c2 + c3 * _D2[3, j] + c4 * _D2[4, j] + c5 * _D2[5, j] + c6 * _D2[6, j] + c7 * _D2[7, j]
                + c8 * _D2[8, j])
        vals[3, j] = noise
    a3, a4, a5, a6, a7, a8 = abs(c3), abs(c4), abs(c5), abs(c6), abs(c7), abs(c8)
    for j in range(_NCELL):
        m3[j] = (a3 * _D3B[3, j] + a4 * _D3B[4, j] + a5 * _D3B[5, j] + a6 * _D3B[6, j] + a7 * _D3B[7, j]
                 + a8 * _D3B[8, j])
    for j in range(_NCELL):
        H = _HALF[j]
        r3 = m3[j] * H * H * H / 6.0 + noise
        left = abs(f[j]) - (abs(d[j]) + 0.5 * abs(e[j]) * H) * H
        right = abs(f[j + 1]) - (abs(d[j + 1]) + 0.5 * abs(e[j + 1]) * H) * H
        easy[j] = min(left, right) - r3


@_jit
def _chart_roots(c, noise, vals, m3, easy, stack, out) -> int:
    """Real roots in [−1, 1] of the degree-8 polynomial c, into out; the chart's end 1 is included, −1 too."""
    n = 0
    last_leaf = -3.0  # the last candidate from an unresolved cell (none yet)
    for j in range(_NCELL):
        if easy[j] > 0.0:
            continue
        for r in range(4):
            stack[0, r] = vals[r, j]
            stack[0, 5 + r] = vals[r, j + 1]
        stack[0, 4], stack[0, 9] = _GRID[j], _GRID[j + 1]
        ns = 1
        while ns > 0 and n < out.shape[0]:
            ns -= 1
            fa, da, ea, sa, a = stack[ns, 0], stack[ns, 1], stack[ns, 2], stack[ns, 3], stack[ns, 4]
            fb, db, eb, sb, b = stack[ns, 5], stack[ns, 6], stack[ns, 7], stack[ns, 8], stack[ns, 9]
            H = 0.5 * (b - a)
            if fa == 0.0:
                out[n] = a
                n += 1
                continue
            if fb == 0.0:
                if b == 1.0:  # a zero at an interior end is the next cell's left end
                    out[n] = b
                    n += 1
                continue
            if (fa > 0.0) != (fb > 0.0):
                if _monotone_half(da, ea, H, m3[j]) and _monotone_half(-db, eb, H, m3[j]):
                    out[n] = _newton_in(c, a, b, fa, fb, da, db)
                    n += 1
                    continue
            elif _empty_half(fa, da, ea, sa, H, m3[j]) and _empty_half(fb, -db, eb, sb, H, m3[j]):
                continue
            flat = 2.0 * H <= _NEAR and abs(fa) <= 10.0 * sa and abs(fb) <= 10.0 * sb
            if flat or 2.0 * H <= _TINY or ns + 2 > stack.shape[0]:
                # One candidate per run of such cells: around a double root the polynomial stays within rounding
                # of zero over ~√(rounding) in t, which would otherwise give a hundred candidates of one pose.
                x = _extremum(c, a if abs(fa) <= abs(fb) else b, _GRID[j], _GRID[j + 1])
                if not (last_leaf > -2.0 and abs(x - last_leaf) <= _NEAR):
                    out[n] = x
                    n += 1
                last_leaf = x
                continue
            mid = a + H
            fm, dm, em, sm = _eval(c, mid, noise)
            # the right half [mid, b] keeps slot ns (its right end is already there), the left half goes on top
            stack[ns, 0], stack[ns, 1], stack[ns, 2], stack[ns, 3], stack[ns, 4] = fm, dm, em, sm, mid
            stack[ns + 1, 0], stack[ns + 1, 1], stack[ns + 1, 2], stack[ns + 1, 3], stack[ns + 1, 4] = fa, da, ea, sa, a
            stack[ns + 1, 5], stack[ns + 1, 6], stack[ns + 1, 7], stack[ns + 1, 8], stack[ns + 1, 9] = fm, dm, em, sm, mid
            ns += 2
    return n


@_jit
def real_thetas(coef, thetas, ws) -> int:
    """Every real root θ ∈ (−π, π] of P(tan(θ/2)) = 0, P of degree 8 with ascending coefficients ``coef``, into
    ``thetas`` (≥ 2·_NROOT); returns their number. ``ws`` is scratch (≥ _WS_ROOTS floats).

    The t-chart |t| ≤ 1 holds |θ| ≤ 90°, the chart s = 1/t, |s| ≤ 1 (polynomial s⁸ P(1/s): the coefficients
    reversed) the rest, θ = ±180° included as s = 0. Both charts share the values at t = s = ±1, so a root at
    θ = ±90° is found once (or twice, then merged), never lost between them.
    """
    nv = _NCELL + 1
    vals = ws[: 4 * nv].reshape((4, nv))
    o = 4 * nv
    m3 = ws[o : o + _NCELL]
    o += _NCELL
    stack = ws[o : o + 10 * _NSTACK].reshape((_NSTACK, 10))
    o += 10 * _NSTACK
    rev = ws[o : o + 9]
    o += 9
    roots = ws[o : o + _NROOT]
    o += _NROOT
    easy = ws[o : o + _NCELL]
    cmax = 0.0
    for k in range(9):
        cmax = max(cmax, abs(coef[k]))
    noise = _NOISE * cmax
    _tables(coef, noise, vals, m3, easy)
    n = 0
    for i in range(_chart_roots(coef, noise, vals, m3, easy, stack, roots)):
        n = _add_theta(thetas, n, 2.0 * math.atan(roots[i]))
    p_lo, p_hi = vals[0, 0], vals[0, _NCELL]
    for k in range(9):
        rev[k] = coef[8 - k]
    _tables(rev, noise, vals, m3, easy)
    vals[0, 0], vals[0, _NCELL] = p_lo, p_hi  # the same numbers up to rounding, which the noise allows for
    for i in range(_chart_roots(rev, noise, vals, m3, easy, stack, roots)):
        th = 2.0 * math.atan2(1.0, roots[i])
        n = _add_theta(thetas, n, th - 2.0 * math.pi if th > math.pi else th)
    return n


@_jit
def _add_theta(thetas, n, th) -> int:
    """Append θ unless it is within 1e-9 rad of one already there (the same root seen from both sides of a grid
    point or of the seam between the charts; two distinct roots that close are one pose to 1e-11 m)."""
    for r in range(n):
        if abs(wrap(th - thetas[r])) < 1e-9:
            return n
    thetas[n] = th
    return n + 1


_WS_ROOTS = 4 * (_NCELL + 1) + 2 * _NCELL + 10 * _NSTACK + 9 + _NROOT


@_jit
def _pose_dist(rl, a, b) -> float:
    dth = wrap(a[3] - b[3])
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2 + (rl * dth) ** 2)


@_jit
def _worst(f, l) -> float:
    """Largest | |B_i − A_i| − l | [m] from f_i = |B_i − A_i|² − l² (the measure of ``_kin_kernels.residual``,
    here from constraint values already computed, so without the trigonometry of q again)."""
    worst = 0.0
    for i in range(4):
        d2 = f[i] + l * l
        if not (d2 >= 0.0):  # NaN anywhere in the pose must never pass as a small residual
            return math.inf
        worst = max(worst, abs(math.sqrt(d2) - l))
    return worst


@_jit
def _polish(gp, pose, cq, sq, f, A, B, step, M):
    """Newton on the four leg constraints in place on ``pose`` until a step is below 1e-12 m (θ weighted by h/2;
    at most 15 steps): convergence is quadratic, so the error left after such a step is ~1e-20 m and one more step
    would change nothing. Returns the residual [m] and det A at the final pose, both from one last evaluation."""
    rl = gp[_RL]
    for _ in range(15):
        system_cs(gp, pose, cq, sq, f, A, B)
        if not solve4(A, f, step, M):
            break
        ok = True
        for j in range(4):
            ok = ok and math.isfinite(step[j])
        if not ok:
            break
        for j in range(4):
            pose[j] -= step[j]
        if max(abs(step[0]), abs(step[1]), abs(step[2])) + rl * abs(step[3]) < 1e-12:
            break
    system_cs(gp, pose, cq, sq, f, A, B)
    return _worst(f, gp[_LR]), det4(A)


_WS = _WS_ROOTS + 2 * _NROOT + 12 + 9 + 9 + 4 + 4 + 4 + 16 + 4 + 4 + 20 + 9 + 3 + 3 + 3 + 8 + 2 * MAX_SOL


@_jit
def fk_all_ws(gp, q, out, out_res, out_det, ws) -> int:
    """Every real FK solution of one q into out (8, 4), sorted by z; returns their number. ``ws``: _WS floats.

    Real roots θ of the degree-8 polynomial (:func:`real_thetas`); per root, D from U X = b: X in the plane of
    the two rows of U whose cross product is largest (solved exactly there), plus ±√(l² − |X_p|²) along that
    cross product, which is the third row's direction only in the degenerate case. One of the two signs is the
    solution; where det U ≡ 0 (the symmetric pose) both are, the mirror-image pair. Each candidate is polished
    by Newton on the four constraints, kept if every residual ≤ FK_RESIDUAL_TOL, and de-duplicated.
    """
    L, hh, rl = gp[_L], gp[_HH], gp[_RL]
    o = _WS_ROOTS
    thetas = ws[o : o + 2 * _NROOT]
    o += 2 * _NROOT
    G = ws[o : o + 12].reshape((4, 3))
    o += 12
    coef = ws[o : o + 9]
    o += 9
    U = ws[o : o + 9].reshape((3, 3))
    o += 9
    cq, sq, cand, f = ws[o : o + 4], ws[o + 4 : o + 8], ws[o + 8 : o + 12], ws[o + 12 : o + 16]
    o += 16
    A = ws[o : o + 16].reshape((4, 4))
    o += 16
    B, step = ws[o : o + 4], ws[o + 4 : o + 8]
    o += 8
    M = ws[o : o + 20].reshape((4, 5))
    o += 20
    b, Q1, nrm = ws[o : o + 3], ws[o + 3 : o + 6], ws[o + 6 : o + 9]
    for i in range(4):
        cq[i], sq[i] = math.cos(q[i]), math.sin(q[i])
    fk_polynomial_cs(gp, cq, sq, G, coef)
    nroot = real_thetas(coef, thetas, ws)
    lt2 = (gp[_LR] / L) ** 2
    count = 0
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
        # Rows bi, bj of U X = b hold by construction and |X| = l by the choice of λ (unless clamped), so the
        # leg left over, row k3, measures each sign's miss: u·X − b = (l² − |X − u|²)/2 ≈ −l ΔL (normalised).
        k3 = 3 - bi - bj
        base = U[k3, 0] * xp0 + U[k3, 1] * xp1 + U[k3, 2] * xp2 - b[k3]
        along = lam * (U[k3, 0] * nrm[0] + U[k3, 1] * nrm[1] + U[k3, 2] * nrm[2])
        lt = math.sqrt(lt2)
        leg1 = max(math.sqrt(xp0 * xp0 + xp1 * xp1 + xp2 * xp2) - lt, 0.0)  # > 0 only where λ was clamped
        res0 = max(abs(base + along) / lt, leg1) * L
        res1 = max(abs(base - along) / lt, leg1) * L
        floor = min(res0, res1)
        for sgn_i in range(2):
            if (res0 if sgn_i == 0 else res1) > 10.0 * floor + 1e-6 * gp[_LR]:
                continue
            sgn = 1.0 - 2.0 * sgn_i
            cand[0] = (Q1[0] + xp0 + sgn * lam * nrm[0]) * L
            cand[1] = (Q1[1] + xp1 + sgn * lam * nrm[1]) * L
            cand[2] = (Q1[2] + xp2 + sgn * lam * nrm[2]) * L
            cand[3] = th
            res, det = _polish(gp, cand, cq, sq, f, A, B, step, M)
            if not res <= FK_RESIDUAL_TOL:
                continue
            cand[3] = wrap(cand[3])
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
            out_det[pos] = det
            count += 1
    return count


@_jit
def fk_all_one(gp, q, out, out_res, out_det) -> int:
    """:func:`fk_all_ws` with its own scratch."""
    return fk_all_ws(gp, q, out, out_res, out_det, np.empty(_WS))


@_jit
def fk_all_checked(gp, lo, hi, q, out) -> int:
    """The fast path of ``fk.fk_all``: −1 if a leg angle is outside [lo, hi] or not finite (the caller then
    raises the checked error), else :func:`fk_all_ws` into out (8, 4)."""
    for i in range(4):
        if not (lo <= q[i] <= hi):
            return -1
    ws = np.empty(_WS)
    return fk_all_ws(gp, q, out, ws[_WS - 2 * MAX_SOL : _WS - MAX_SOL], ws[_WS - MAX_SOL :], ws)


@_jit_batch
def fk_all_batch(gp, qs):
    n = qs.shape[0]
    out = np.full((n, MAX_SOL, 4), np.nan)
    res = np.full((n, MAX_SOL), np.nan)
    dets = np.full((n, MAX_SOL), np.nan)
    count = np.zeros(n, dtype=np.int64)
    ws = np.empty(_WS)
    for k in range(n):
        count[k] = fk_all_ws(gp, qs[k], out[k], res[k], dets[k], ws)
    return out, res, dets, count


@_jit_batch
def fk_pick_into(gp, qs, refs, mode_sign, use_mode, out) -> int:
    """For each q, into out (n, 4): the FK solution nearest refs[k]; with use_mode only those whose det A has
    mode_sign. Returns the index of the first q without such a solution, or −1."""
    first_missing = -1
    sols = np.empty((MAX_SOL, 4))
    res = np.empty(MAX_SOL)
    dets = np.empty(MAX_SOL)
    ws = np.empty(_WS)
    rl = gp[_RL]
    for k in range(qs.shape[0]):
        cnt = fk_all_ws(gp, qs[k], sols, res, dets, ws)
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
