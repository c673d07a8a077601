"""Compiled kernels (numba) of the forward kinematics by the degree-8 polynomial: every real solution of one q.

Private to the ``mechanism`` subpackage; :func:`origami_haptics.mechanism.fk.fk_all` and friends are the checked
entry points. The polynomial (paper eq. 12) comes from ``tools/derive_fk_coefficients.py``, its real roots from
:func:`._fk_roots.real_thetas`. Each root gives D by back-substitution and every candidate pose is polished by
Newton on the four leg constraints (:func:`._chain_kernels.system_cs`). All scratch lives in one buffer per call
(or per batch), and the trigonometry of q is done once per q. :func:`newton_batch` is the polish of given poses
(``fk.newton_polish``).
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.jit import jit as _jit, jit_batch as _jit_batch
from origami_haptics.mechanism._chain_kernels import (
    _AU, _C, _HH, _IR, _L, _LR, _P, _RL, _SY, FK_RESIDUAL_TOL, det4, newton, residual, same_sign, solve4, system_cs,
    worst_error, wrap,
)
from origami_haptics.mechanism._fk_coefficients import fk_coefficients as _fk_coefficients_py
from origami_haptics.mechanism._fk_roots import _NROOT, _WS_ROOTS, real_thetas

__all__: list[str] = []

#: Two FK solutions closer than this [m, θ weighted by h/2] are one.
FK_DEDUP_TOL = 1e-8
MAX_SOL = 8

_fkc = _jit(_fk_coefficients_py)


@_jit
def fk_polynomial_cs(gp, cq, sq, G, coef):
    """The degree-8 polynomial in t = tan(θ/2) (paper eq. 12) from the cosines and sines of the leg angles: fills
    G_i = (A_i − C_i)/L (4×3, flat: row i at 3i) and coef (9, ascending). Lengths are divided by L so that the coefficients are of
    order one. The coefficients of wΔ and w²N come from the sympy-generated code (tools/derive_fk_coefficients.py),
    the products P = |w²N|² − l² (wΔ)² w² are exact polynomial arithmetic (no allocation)."""
    L = gp[_L]
    iL = 1.0 / L
    for i in range(4):
        G[3 * i] = (gp[_P + 3 * i] + L * gp[_AU + 2 * i] * cq[i] - gp[_C + 3 * i]) * iL
        G[3 * i + 1] = (gp[_P + 3 * i + 1] + L * gp[_AU + 2 * i + 1] * cq[i] - gp[_C + 3 * i + 1]) * iL
        G[3 * i + 2] = (gp[_P + 3 * i + 2] - L * sq[i] - gp[_C + 3 * i + 2]) * iL
    c = _fkc(
        G[3] - G[0], G[4] - G[1], G[5] - G[2],
        G[6] - G[0], G[7] - G[1], G[8] - G[2],
        G[9] - G[0], G[10] - G[1], G[11] - G[2],
        2.0 * gp[_HH] * iL,
    )
    # The products in local sums (not accumulated in memory, whose read-modify-write chains cost more than the
    # arithmetic): |w²N|² = Σ_k (Σ a_i t^i)², and (wΔ)² (1 + t²)² with (1 + t²)² = 1 + 2t² + t⁴.
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = s8 = 0.0
    for k in range(3):
        a0, a1, a2, a3, a4 = c[3 + 5 * k], c[4 + 5 * k], c[5 + 5 * k], c[6 + 5 * k], c[7 + 5 * k]
        s0 += a0 * a0
        s1 += 2.0 * a0 * a1
        s2 += 2.0 * a0 * a2 + a1 * a1
        s3 += 2.0 * (a0 * a3 + a1 * a2)
        s4 += 2.0 * (a0 * a4 + a1 * a3) + a2 * a2
        s5 += 2.0 * (a1 * a4 + a2 * a3)
        s6 += 2.0 * a2 * a4 + a3 * a3
        s7 += 2.0 * a3 * a4
        s8 += a4 * a4
    lt2 = (gp[_LR] * iL) ** 2
    d0, d1, d2 = c[0], c[1], c[2]
    e0, e1, e2, e3, e4 = d0 * d0, 2.0 * d0 * d1, 2.0 * d0 * d2 + d1 * d1, 2.0 * d1 * d2, d2 * d2
    coef[0] = s0 - lt2 * e0
    coef[1] = s1 - lt2 * e1
    coef[2] = s2 - lt2 * (e2 + 2.0 * e0)
    coef[3] = s3 - lt2 * (e3 + 2.0 * e1)
    coef[4] = s4 - lt2 * (e4 + 2.0 * e2 + e0)
    coef[5] = s5 - lt2 * (2.0 * e3 + e1)
    coef[6] = s6 - lt2 * (2.0 * e4 + e2)
    coef[7] = s7 - lt2 * e3
    coef[8] = s8 - lt2 * e4


@_jit
def fk_polynomial(gp, q, G, coef):
    """:func:`fk_polynomial_cs` from the leg angles themselves; G is scratch of 12 floats, of any contiguous shape."""
    cq = np.empty(4)
    sq = np.empty(4)
    for i in range(4):
        cq[i], sq[i] = math.cos(q[i]), math.sin(q[i])
    fk_polynomial_cs(gp, cq, sq, G.reshape(12), coef)


@_jit
def _pose_dist(rl, a, b) -> float:
    dth = a[3] - b[3]
    if abs(dth) > math.pi:  # (the modulo in wrap costs more than the rest of this function)
        dth = wrap(dth)
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2 + (rl * dth) ** 2)


_WS = _WS_ROOTS + 2 * _NROOT + 12 + 9 + 9 + 4 + 4 + 4 + 16 + 4 + 4 + 20 + 9 + 3 + 3 + 3 + 8 + 2 * MAX_SOL
_O_RES, _O_DET = _WS - 2 * MAX_SOL, _WS - MAX_SOL  # where fk_all_ws leaves the solutions' residuals and det A


@_jit
def _matrices(ws):
    """The 2-D scratch of :func:`fk_all_ws` (A 4×4, M 4×5) as views of ``ws``, made once per call or per batch: a
    reshape is a call into numba's runtime (~15 ns), too slow to repeat for every q."""
    o = _WS_ROOTS + 2 * _NROOT + 12 + 9 + 9 + 16
    A = ws[o : o + 16].reshape((4, 4))
    o += 16 + 8
    M = ws[o : o + 20].reshape((4, 5))
    return A, M


@_jit
def fk_all_ws(gp, q, out, ws, A, M) -> int:
    """Every real FK solution of one q into out (8, 4), sorted by z; returns their number. ``ws``: _WS floats, which
    also receives each solution's residual [m] and det A (at _O_RES, _O_DET); A, M: its 2-D views (:func:`_matrices`).
    (Each array argument of a compiled call costs a reference count up and down, so the scratch is one array.)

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
    G = ws[o : o + 12]  # 4×3, row-major
    o += 12
    coef = ws[o : o + 9]
    o += 9
    U = ws[o : o + 9]  # 3×3, row-major (a reshape per q would cost more than the products with it)
    o += 9
    cq, sq, cand, f = ws[o : o + 4], ws[o + 4 : o + 8], ws[o + 8 : o + 12], ws[o + 12 : o + 16]
    o += 16
    o += 16  # A
    B, step = ws[o : o + 4], ws[o + 4 : o + 8]
    o += 8 + 20  # M
    b, Q1, nrm = ws[o : o + 3], ws[o + 3 : o + 6], ws[o + 6 : o + 9]
    out_res, out_det = ws[_O_RES : _O_RES + MAX_SOL], ws[_O_DET : _O_DET + MAX_SOL]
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
            qx, qy, qz = G[3 * i] + sy * st, G[3 * i + 1] - sy * ct, G[3 * i + 2]
            if i == 0:
                Q1[0], Q1[1], Q1[2] = qx, qy, qz
            else:
                U[3 * i - 3], U[3 * i - 2], U[3 * i - 1] = qx - Q1[0], qy - Q1[1], qz - Q1[2]
        for i in range(3):
            b[i] = 0.5 * (U[3 * i] ** 2 + U[3 * i + 1] ** 2 + U[3 * i + 2] ** 2)
        best, bi, bj = -1.0, 0, 1
        for i in range(3):
            for j in range(i + 1, 3):
                ri, rj = 3 * i, 3 * j
                cx = U[ri + 1] * U[rj + 2] - U[ri + 2] * U[rj + 1]
                cy = U[ri + 2] * U[rj] - U[ri] * U[rj + 2]
                cz = U[ri] * U[rj + 1] - U[ri + 1] * U[rj]
                n2 = cx * cx + cy * cy + cz * cz
                if n2 > best:
                    best, bi, bj = n2, i, j
                    nrm[0], nrm[1], nrm[2] = cx, cy, cz
        if not best > 0.0:
            continue
        nn = math.sqrt(best)
        ri, rj = 3 * bi, 3 * bj
        gii = U[ri] ** 2 + U[ri + 1] ** 2 + U[ri + 2] ** 2
        gjj = U[rj] ** 2 + U[rj + 1] ** 2 + U[rj + 2] ** 2
        gij = U[ri] * U[rj] + U[ri + 1] * U[rj + 1] + U[ri + 2] * U[rj + 2]
        gdet = gii * gjj - gij * gij  # = |u_i × u_j|² > 0
        al = (gjj * b[bi] - gij * b[bj]) / gdet
        be = (gii * b[bj] - gij * b[bi]) / gdet
        xp0 = al * U[ri] + be * U[rj]
        xp1 = al * U[ri + 1] + be * U[rj + 1]
        xp2 = al * U[ri + 2] + be * U[rj + 2]
        lam = math.sqrt(max(lt2 - (xp0 * xp0 + xp1 * xp1 + xp2 * xp2), 0.0)) / nn
        # Of the two signs, the solution satisfies all four constraints at once; the other misses the third row
        # of U unless U is (nearly) singular. Polish only the candidates within a factor of the better one, so
        # that Newton does not wander from a start that is no solution at all.
        # Rows bi, bj of U X = b hold by construction and |X| = l by the choice of λ (unless clamped), so the
        # leg left over, row k3, measures each sign's miss: u·X − b = (l² − |X − u|²)/2 ≈ −l ΔL (normalised).
        k3 = 3 - bi - bj
        rk = 3 * k3
        base = U[rk] * xp0 + U[rk + 1] * xp1 + U[rk + 2] * xp2 - b[k3]
        along = lam * (U[rk] * nrm[0] + U[rk + 1] * nrm[1] + U[rk + 2] * nrm[2])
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
            cand[3] = th / gp[_IR]  # the polynomial's root is the plate's θ; poses carry the tactor's (r θ)
            # The polish: Newton on the four leg constraints in place on cand until a step is below 1e-12 m (θ
            # weighted by h/2; at most 15 steps): convergence is quadratic, so the error left after such a step is
            # ~1e-20 m and one more step would change nothing. The residual and det A are those of one last
            # evaluation (the one before the step if that step was below 1e-16 m: the same pose to rounding).
            # Written out here, not a function: its nine array arguments would cost more than its arithmetic.
            polished = False
            for _ in range(15):
                system_cs(gp, cand, cq, sq, f, A, B)
                if not solve4(A, f, step, M):
                    break
                ok = True
                for j in range(4):
                    ok = ok and math.isfinite(step[j])
                if not ok:
                    break
                for j in range(4):
                    cand[j] -= step[j]
                size = max(abs(step[0]), abs(step[1]), abs(step[2])) + rl * abs(step[3])
                if size < 1e-12:
                    polished = size < 1e-16  # a step at rounding level: cand is where f and A were just evaluated
                    break
            if not polished:
                system_cs(gp, cand, cq, sq, f, A, B)
            res, det = worst_error(f, gp[_LR]), det4(A)
            if not res <= FK_RESIDUAL_TOL:
                continue
            pl = cand[3] * gp[_IR]  # the plate's angle (the pose carries the tactor's, r times it)
            if abs(pl) > math.pi:  # θ came from atan in (−π, π]; a polish step may cross ±π
                cand[3] = wrap(pl) / gp[_IR]
            dup = False
            for s in range(count):
                if _pose_dist(rl, cand, out[s]) <= FK_DEDUP_TOL:
                    dup = True
                    break
            if dup or count >= MAX_SOL:
                continue
            pos = count  # insertion by z, lowest first
            # (element by element: a row assignment between rows of one array goes through a temporary copy)
            while pos > 0 and out[pos - 1, 2] > cand[2]:
                for j in range(4):
                    out[pos, j] = out[pos - 1, j]
                out_res[pos] = out_res[pos - 1]
                out_det[pos] = out_det[pos - 1]
                pos -= 1
            for j in range(4):
                out[pos, j] = cand[j]
            out_res[pos] = res
            out_det[pos] = det
            count += 1
    return count


@_jit
def fk_all_one(gp, q, out, out_res, out_det) -> int:
    """:func:`fk_all_ws` with its own scratch; the residuals and det A into out_res, out_det."""
    ws = np.empty(_WS)
    A, M = _matrices(ws)
    n = fk_all_ws(gp, q, out, ws, A, M)
    for s in range(n):
        out_res[s], out_det[s] = ws[_O_RES + s], ws[_O_DET + s]
    return n


@_jit
def fk_all_checked(gp, lo, hi, q, out) -> int:
    """The fast path of ``fk.fk_all``: −1 if a leg angle is outside [lo, hi] or not finite (the caller then
    raises the checked error), else :func:`fk_all_ws` into out (8, 4)."""
    for i in range(4):
        if not (lo <= q[i] <= hi):
            return -1
    ws = np.empty(_WS)
    A, M = _matrices(ws)
    return fk_all_ws(gp, q, out, ws, A, M)


@_jit_batch
def fk_all_batch(gp, qs):
    n = qs.shape[0]
    out = np.full((n, MAX_SOL, 4), np.nan)
    res = np.full((n, MAX_SOL), np.nan)
    dets = np.full((n, MAX_SOL), np.nan)
    count = np.zeros(n, dtype=np.int64)
    ws = np.empty(_WS)
    A, M = _matrices(ws)
    for k in range(n):
        c = fk_all_ws(gp, qs[k], out[k], ws, A, M)
        for s in range(c):
            res[k, s], dets[k, s] = ws[_O_RES + s], ws[_O_DET + s]
        count[k] = c
    return out, res, dets, count


@_jit_batch
def fk_pick_into(gp, qs, refs, mode_sign, use_mode, out) -> int:
    """For each q, into out (n, 4): the FK solution nearest refs[k]; with use_mode only those whose det A has
    mode_sign. Returns the index of the first q without such a solution, or −1."""
    first_missing = -1
    sols = np.empty((MAX_SOL, 4))
    ws = np.empty(_WS)
    A, M = _matrices(ws)
    rl = gp[_RL]
    for k in range(qs.shape[0]):
        cnt = fk_all_ws(gp, qs[k], sols, ws, A, M)
        best = np.inf
        for s in range(cnt):
            if use_mode and not same_sign(ws[_O_DET + s], mode_sign):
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


@_jit_batch
def newton_batch(gp, poses, qs, max_iter, tol):
    """:func:`._chain_kernels.newton` from each pose (n, 4) with its leg angles; returns the polished poses and
    their residuals [m] (:func:`._chain_kernels.residual`)."""
    n = poses.shape[0]
    out = poses.copy()
    res = np.empty(n)
    for k in range(n):
        newton(gp, out[k], qs[k], max_iter, tol)
        res[k] = residual(gp, out[k], qs[k])
    return out, res
