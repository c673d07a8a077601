"""Compiled kernel (numba) of the real roots of the degree-8 FK polynomial: :func:`real_thetas`.

Private to the ``mechanism`` subpackage (used by :mod:`._fk_kernels`). Only real roots are wanted, so they are
isolated on the real line directly instead of finding all eight complex roots: two charts, t = tan(θ/2) for
|θ| ≤ 90° and s = 1/t for |θ| ≥ 90°, each cut by a fixed grid into cells that a Taylor bound proves empty, proves
to hold exactly one root (then found by bracketed Newton), or splits; double roots (the symmetric pose) come out
as the extremum of a band of cells within rounding of zero.
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.jit import jit as _jit

__all__: list[str] = []

# Each chart is cut into cells uniform in θ (5.6°). Per cell, with f, f', f'' at its ends and M3 ≥ |f'''| on it
# (from Σ k(k−1)(k−2)|c_k| R^(k−3), R the cell's largest |t|), the Taylor quadratic from each end, within
# M3 δ³/6, either stays away from zero over half the cell (no root), or f' keeps one sign (monotone: with a sign
# change, exactly one root). Otherwise the cell is halved. Rounding is covered by the margin _NOISE below.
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
_NV = _NCELL + 1  # grid points per chart
_NROOT = 32
# Layout of the scratch of real_thetas (flat, so that each helper takes one array, not five: every array passed to
# a compiled function costs a reference count up and down, ~10 ns): p, p', p'', noise at the grid points (row r at
# r·_NV), the bound on |p‴| per cell, the bisection stack (_NSTACK cells of 10: f, p', p'', noise, x at each end),
# the reversed coefficients, the chart's roots, the cells that the first-order bound proves empty.
_O_M3 = 4 * _NV
_O_STACK = _O_M3 + _NCELL
_O_REV = _O_STACK + 10 * _NSTACK
_O_ROOTS = _O_REV + 9
_O_EASY = _O_ROOTS + _NROOT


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
def _newton_in(c, a, b, fa, fb, da, db, ea, eb):
    """The root of c in [a, b], where c is monotone and fa, fb have opposite signs.

    From the end with the smaller Newton step, a first step to the root of the Taylor quadratic there (p'' is known
    at the ends, so its error is third order in the step), then Newton, bisection whenever a step would leave the
    bracket. Newton's error after a step s is about |p''/(2p')| s², so the last step is taken without evaluating p
    again once that is below 1e-14 (1 + |x|): each root costs two evaluations of p instead of four or five, and the
    FK polish (Newton on the pose) takes any rounding left.
    """
    if abs(fa) * abs(db) <= abs(fb) * abs(da):
        x, fx, dx, ex = a, fa, da, ea
    else:
        x, fx, dx, ex = b, fb, db, eb
    lo, hi, flo = a, b, fa
    disc = dx * dx - 2.0 * fx * ex
    quadratic = disc >= 0.0 and dx != 0.0
    for it in range(100):
        if it == 0 and quadratic:
            sq = math.sqrt(disc)
            xn = x - 2.0 * fx / (dx + sq if dx > 0.0 else dx - sq)  # the quadratic's root nearer x (stable form)
        else:
            xn = x - fx / dx if dx != 0.0 else 0.5 * (lo + hi)
        if not (lo <= xn <= hi):
            xn = 0.5 * (lo + hi)
        step = abs(xn - x)
        if step <= 1e-12 * (1.0 + abs(x)) or abs(ex) * step * step <= 2e-14 * abs(dx) * (1.0 + abs(x)):
            return xn
        x = xn
        fx, dx, ex, _s = _eval(c, x, 0.0)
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
def _tables(c, noise, ws):
    """p, p', p'' and the noise of p at the grid (rows of vals), the bound on |p‴| per cell, and easy[j] > 0 where
    the first-order bound from both ends already proves cell j empty (most cells: one vectorised pass); all in
    ``ws`` (the layout above)."""
    vals, m3, easy = ws[:_O_M3], ws[_O_M3 : _O_M3 + _NCELL], ws[_O_EASY : _O_EASY + _NCELL]
    f, d, e = vals[0:_NV], vals[_NV : 2 * _NV], vals[2 * _NV : 3 * _NV]
    c0, c1, c2, c3, c4, c5, c6, c7, c8 = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8]
    # point by point with the sums in registers (independent products: the table's point, not Horner's chain)
    for j in range(_NCELL + 1):
        f[j] = (c0 + c1 * _POW[1, j] + c2 * _POW[2, j] + c3 * _POW[3, j] + c4 * _POW[4, j] + c5 * _POW[5, j]
                + c6 * _POW[6, j] + c7 * _POW[7, j] + c8 * _POW[8, j])
        d[j] = (c1 + c2 * _D1[2, j] + c3 * _D1[3, j] + c4 * _D1[4, j] + c5 * _D1[5, j] + c6 * _D1[6, j]
                + c7 * _D1[7, j] + c8 * _D1[8, j])
        e[j] = (2.0 * c2 + c3 * _D2[3, j] + c4 * _D2[4, j] + c5 * _D2[5, j] + c6 * _D2[6, j] + c7 * _D2[7, j]
                + c8 * _D2[8, j])
        vals[3 * _NV + j] = noise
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
def _chart_roots(c, noise, ws) -> int:
    """Real roots in [−1, 1] of the degree-8 polynomial c, from the tables of :func:`_tables` in ``ws``, into the
    roots of ``ws`` (the layout above); returns their number. The chart's end 1 is included, −1 too."""
    vals, m3, easy = ws[:_O_M3], ws[_O_M3 : _O_M3 + _NCELL], ws[_O_EASY : _O_EASY + _NCELL]
    stack, out = ws[_O_STACK : _O_STACK + 10 * _NSTACK], ws[_O_ROOTS : _O_ROOTS + _NROOT]
    n = 0
    last_leaf = -3.0  # the last candidate from an unresolved cell (none yet)
    for j in range(_NCELL):
        if easy[j] > 0.0:
            continue
        for r in range(4):
            stack[r] = vals[r * _NV + j]
            stack[5 + r] = vals[r * _NV + j + 1]
        stack[4], stack[9] = _GRID[j], _GRID[j + 1]
        ns = 1
        while ns > 0 and n < out.shape[0]:
            ns -= 1
            k = 10 * ns
            fa, da, ea, sa, a = stack[k], stack[k + 1], stack[k + 2], stack[k + 3], stack[k + 4]
            fb, db, eb, sb, b = stack[k + 5], stack[k + 6], stack[k + 7], stack[k + 8], stack[k + 9]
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
                    out[n] = _newton_in(c, a, b, fa, fb, da, db, ea, eb)
                    n += 1
                    continue
            elif _empty_half(fa, da, ea, sa, H, m3[j]) and _empty_half(fb, -db, eb, sb, H, m3[j]):
                continue
            flat = 2.0 * H <= _NEAR and abs(fa) <= 10.0 * sa and abs(fb) <= 10.0 * sb
            if flat or 2.0 * H <= _TINY or ns + 2 > _NSTACK:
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
            stack[k], stack[k + 1], stack[k + 2], stack[k + 3], stack[k + 4] = fm, dm, em, sm, mid
            stack[k + 10], stack[k + 11], stack[k + 12], stack[k + 13], stack[k + 14] = fa, da, ea, sa, a
            stack[k + 15], stack[k + 16], stack[k + 17], stack[k + 18], stack[k + 19] = fm, dm, em, sm, mid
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
    vals, rev, roots = ws[:_O_M3], ws[_O_REV : _O_REV + 9], ws[_O_ROOTS : _O_ROOTS + _NROOT]
    cmax = 0.0
    for k in range(9):
        cmax = max(cmax, abs(coef[k]))
    noise = _NOISE * cmax
    _tables(coef, noise, ws)
    n = 0
    for i in range(_chart_roots(coef, noise, ws)):
        n = _add_theta(thetas, n, 2.0 * math.atan(roots[i]))
    p_lo, p_hi = vals[0], vals[_NCELL]
    for k in range(9):
        rev[k] = coef[8 - k]
    _tables(rev, noise, ws)
    vals[0], vals[_NCELL] = p_lo, p_hi  # the same numbers up to rounding, which the noise allows for
    for i in range(_chart_roots(rev, noise, ws)):
        th = 2.0 * math.atan2(1.0, roots[i])
        n = _add_theta(thetas, n, th - 2.0 * math.pi if th > math.pi else th)
    return n


@_jit
def _add_theta(thetas, n, th) -> int:
    """Append θ unless it is within 1e-9 rad of one already there (the same root seen from both sides of a grid
    point or of the seam between the charts; two distinct roots that close are one pose to 1e-11 m)."""
    for r in range(n):
        d = abs(th - thetas[r])
        if min(d, 2.0 * math.pi - d) < 1e-9:  # both in (−π, π]
            return n
    thetas[n] = th
    return n + 1


_WS_ROOTS = _O_EASY + _NCELL
