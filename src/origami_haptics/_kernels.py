"""Compiled kernels (numba) of the kinematic chain: the one implementation of every kinematic formula.

The public functions in :mod:`origami_haptics.kinematics` check arguments, reshape batches to (n, 4) and call
these. Each formula exists once, here; numba compiles it at first use (cached on disk), so one pose and a million
poses go through the same code at compiled speed.

Geometry is passed packed in one float array (see :func:`pack_geometry`) so that kernels take no Python objects.

Chain (paper eqs. 1-5, Appendix A; DEVICE_FACTS §1):
    A_i = P_i + L (cos φ_i cos q_i, sin φ_i cos q_i, −sin q_i)
    B_i = D + C_i + σy_i (h/2) (−sin θ, cos θ, 0)
    f_i = |B_i − A_i|² − l²
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ._fk_coefficients import fk_coefficients as _fk_coefficients_py

__all__ = ["pack_geometry"]

# Packed geometry layout.
_L, _LR, _HH, _RL = 0, 1, 2, 3  # arm length, rod length, h/2, rotation length (h/2)
_P, _AU, _C, _SY = 4, 16, 24, 36  # P (4×3), (cos φ, sin φ) (4×2), C (4×3), σy (4)
_NPACK = 40

# Leg status codes (kinematics.LegStatus)
OK, OUT_OF_REACH, BELOW_LIMIT, ABOVE_LIMIT = 0, 1, 2, 3

#: Residual [m] a forward-kinematics solution must meet on every leg constraint.
FK_RESIDUAL_TOL = 1e-9
#: Two FK solutions closer than this [m, θ weighted by h/2] are one.
FK_DEDUP_TOL = 1e-8
MAX_SOL = 8
_IMAG_TOL = 1e-4

_jit = nb.njit(cache=True, nogil=True)
_fkc = nb.njit(cache=True, nogil=True)(_fk_coefficients_py)


def pack_geometry(geom) -> np.ndarray:  # noqa: ANN001 - a model.Geometry
    """Pack a :class:`~origami_haptics.model.Geometry` into the float array the kernels take."""
    gp = np.zeros(_NPACK)
    gp[_L] = geom.arm_length
    gp[_LR] = geom.rod_length
    gp[_HH] = geom.plate_bar_length / 2
    gp[_RL] = geom.rotation_length
    gp[_P : _P + 12] = geom.P.ravel()
    gp[_AU : _AU + 8] = geom.arm_unit.ravel()
    gp[_C : _C + 12] = geom.C.ravel()
    gp[_SY : _SY + 4] = geom.sigma[:, 1]
    return gp


@_jit
def wrap(a: float) -> float:
    """Angle wrapped to (−π, π]."""
    # Python's float % takes the sign of the divisor, so x ∈ [0, 2π)
    x = (math.pi - a) % (2.0 * math.pi)
    return math.pi - x


# ----------------------------------------------------------------------------------------------- chain


@_jit
def chain(gp, pose, q, r, dbdth, dadq):
    """Fill r = B_i − A_i, ∂B_i/∂θ and ∂A_i/∂q_i (each 4×3) for one pose and its leg angles."""
    L, hh = gp[_L], gp[_HH]
    st, ct = math.sin(pose[3]), math.cos(pose[3])
    for i in range(4):
        cq, sq = math.cos(q[i]), math.sin(q[i])
        cphi, sphi, sy = gp[_AU + 2 * i], gp[_AU + 2 * i + 1], gp[_SY + i]
        r[i, 0] = pose[0] + gp[_C + 3 * i] - sy * hh * st - (gp[_P + 3 * i] + L * cphi * cq)
        r[i, 1] = pose[1] + gp[_C + 3 * i + 1] + sy * hh * ct - (gp[_P + 3 * i + 1] + L * sphi * cq)
        r[i, 2] = pose[2] + gp[_C + 3 * i + 2] - (gp[_P + 3 * i + 2] - L * sq)
        dbdth[i, 0] = -sy * hh * ct
        dbdth[i, 1] = -sy * hh * st
        dbdth[i, 2] = 0.0
        dadq[i, 0] = -L * cphi * sq
        dadq[i, 1] = -L * sphi * sq
        dadq[i, 2] = -L * cq


@_jit
def system(gp, pose, q, f, A, B):
    """Constraints f_i = |B_i − A_i|² − l² [m²], A = ∂f/∂p (4×4) and B_ii = −∂f_i/∂q_i, so that A ṗ = B q̇."""
    r = np.empty((4, 3))
    dbdth = np.empty((4, 3))
    dadq = np.empty((4, 3))
    chain(gp, pose, q, r, dbdth, dadq)
    l2 = gp[_LR] * gp[_LR]
    for i in range(4):
        f[i] = r[i, 0] ** 2 + r[i, 1] ** 2 + r[i, 2] ** 2 - l2
        A[i, 0] = 2.0 * r[i, 0]
        A[i, 1] = 2.0 * r[i, 1]
        A[i, 2] = 2.0 * r[i, 2]
        A[i, 3] = 2.0 * (r[i, 0] * dbdth[i, 0] + r[i, 1] * dbdth[i, 1])
        B[i] = 2.0 * (r[i, 0] * dadq[i, 0] + r[i, 1] * dadq[i, 1] + r[i, 2] * dadq[i, 2])


@_jit
def residual(gp, pose, q) -> float:
    """Largest | |B_i − A_i| − l | [m] over the legs."""
    r = np.empty((4, 3))
    d1 = np.empty((4, 3))
    d2 = np.empty((4, 3))
    chain(gp, pose, q, r, d1, d2)
    worst = 0.0
    for i in range(4):
        e = abs(math.sqrt(r[i, 0] ** 2 + r[i, 1] ** 2 + r[i, 2] ** 2) - gp[_LR])
        if e > worst:
            worst = e
    return worst


# ----------------------------------------------------------------------------------------------- 4×4 algebra


@_jit
def lu_solve(A, b, x) -> float:
    """Solve A x = b (n×n, Gaussian elimination with partial pivoting); returns det A (0 when singular)."""
    n = A.shape[0]
    M = A.copy()
    y = b.copy()
    det = 1.0
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(M[i, k]) > abs(M[p, k]):
                p = i
        if M[p, k] == 0.0:
            return 0.0
        if p != k:
            det = -det
            for j in range(n):
                M[k, j], M[p, j] = M[p, j], M[k, j]
            y[k], y[p] = y[p], y[k]
        det *= M[k, k]
        for i in range(k + 1, n):
            m = M[i, k] / M[k, k]
            for j in range(k, n):
                M[i, j] -= m * M[k, j]
            y[i] -= m * y[k]
    for i in range(n - 1, -1, -1):
        s = y[i]
        for j in range(i + 1, n):
            s -= M[i, j] * x[j]
        x[i] = s / M[i, i]
    return det


@_jit
def det(A) -> float:
    x = np.empty(A.shape[0])
    return lu_solve(A, np.zeros(A.shape[0]), x)


# ----------------------------------------------------------------------------------------------- IK


@_jit
def ik_one(gp, pose, qmin, qmax, check_limits, check_mode, mode_sign, q, status) -> bool:
    """Closed-form IK of one pose (DEVICE_FACTS §1): fills q and status per leg, returns the assembly-mode flag.

    I sin q + J cos q + K = 0 with v = B_i − P_i, I = 2 L v_z, J = −2 L (v_x cos φ + v_y sin φ),
    K = L² − l² + |v|²; as R cos(q − α) = −K with R = √(I² + J²), α = atan2(I, J), the working (arm-outward)
    branch is q = α + arccos(−K/R).
    """
    L, l, hh = gp[_L], gp[_LR], gp[_HH]
    st, ct = math.sin(pose[3]), math.cos(pose[3])
    all_reach = True
    for i in range(4):
        sy = gp[_SY + i]
        vx = pose[0] + gp[_C + 3 * i] - sy * hh * st - gp[_P + 3 * i]
        vy = pose[1] + gp[_C + 3 * i + 1] + sy * hh * ct - gp[_P + 3 * i + 1]
        vz = pose[2] + gp[_C + 3 * i + 2] - gp[_P + 3 * i + 2]
        I = 2.0 * L * vz
        J = -2.0 * L * (vx * gp[_AU + 2 * i] + vy * gp[_AU + 2 * i + 1])
        K = L * L - l * l + vx * vx + vy * vy + vz * vz
        R = math.hypot(I, J)
        if not (R > 0.0) or abs(K) > R:
            status[i] = OUT_OF_REACH
            q[i] = np.nan
            all_reach = False
            continue
        qi = wrap(math.atan2(I, J) + math.acos(-K / R))
        q[i] = qi
        status[i] = OK
        if check_limits:
            if qi < qmin:
                status[i] = BELOW_LIMIT
            elif qi > qmax:
                status[i] = ABOVE_LIMIT
    if not check_mode or not all_reach:
        return True
    f = np.empty(4)
    A = np.empty((4, 4))
    B = np.empty(4)
    system(gp, pose, q, f, A, B)
    d = det(A)
    return (d > 0.0 and mode_sign > 0.0) or (d < 0.0 and mode_sign < 0.0)


@_jit
def ik_batch(gp, poses, qmin, qmax, check_limits, check_mode, mode_sign):
    n = poses.shape[0]
    q = np.empty((n, 4))
    status = np.empty((n, 4), dtype=np.int8)
    mode_ok = np.empty(n, dtype=np.bool_)
    for k in range(n):
        mode_ok[k] = ik_one(gp, poses[k], qmin, qmax, check_limits, check_mode, mode_sign, q[k], status[k])
    return q, status, mode_ok


# ----------------------------------------------------------------------------------------------- Jacobians


@_jit
def system_batch(gp, poses, qs):
    """f (n, 4), A (n, 4, 4), B (n, 4) for each pose and its leg angles."""
    n = poses.shape[0]
    f = np.empty((n, 4))
    A = np.empty((n, 4, 4))
    B = np.empty((n, 4))
    for k in range(n):
        system(gp, poses[k], qs[k], f[k], A[k], B[k])
    return f, A, B


@_jit
def jacobian_batch(gp, poses, qs):
    """J = A⁻¹ diag(B) (n, 4, 4) and det A (n); J is NaN where A is singular."""
    n = poses.shape[0]
    J = np.empty((n, 4, 4))
    dets = np.empty(n)
    f = np.empty(4)
    A = np.empty((4, 4))
    B = np.empty(4)
    e = np.zeros(4)
    x = np.empty(4)
    for k in range(n):
        system(gp, poses[k], qs[k], f, A, B)
        for j in range(4):
            e[:] = 0.0
            e[j] = B[j]
            d = lu_solve(A, e, x)
            for i in range(4):
                J[k, i, j] = x[i] if d != 0.0 else np.nan
        dets[k] = det(A)
    return J, dets


# ----------------------------------------------------------------------------------------------- Newton FK


@_jit
def newton(gp, pose, q, max_iter, tol) -> bool:
    """Newton on the four constraints for fixed q, in place on ``pose``; True if the step fell below ``tol``."""
    f = np.empty(4)
    A = np.empty((4, 4))
    B = np.empty(4)
    step = np.empty(4)
    rl = gp[_RL]
    for _ in range(max_iter):
        system(gp, pose, q, f, A, B)
        if lu_solve(A, f, step) == 0.0:
            return False
        for j in range(4):
            if not math.isfinite(step[j]):
                return False
            pose[j] -= step[j]
        if max(abs(step[0]), abs(step[1]), abs(step[2])) + rl * abs(step[3]) < tol:
            return True
    return False


@_jit
def newton_batch(gp, poses, qs, max_iter, tol):
    n = poses.shape[0]
    out = poses.copy()
    res = np.empty(n)
    for k in range(n):
        newton(gp, out[k], qs[k], max_iter, tol)
        res[k] = residual(gp, out[k], qs[k])
    return out, res


@_jit
def track(gp, q, previous, max_iter, tol, out) -> bool:
    """Newton from ``previous`` into ``out``; True if it converged, met every constraint to FK_RESIDUAL_TOL and
    kept the sign of det A (no jump to another assembly mode)."""
    f = np.empty(4)
    A = np.empty((4, 4))
    B = np.empty(4)
    out[:] = previous
    system(gp, out, q, f, A, B)
    d0 = det(A)
    if not newton(gp, out, q, max_iter, tol):
        return False
    system(gp, out, q, f, A, B)
    d1 = det(A)
    if not ((d0 > 0.0 and d1 > 0.0) or (d0 < 0.0 and d1 < 0.0)):
        return False
    out[3] = wrap(out[3])
    return residual(gp, out, q) <= FK_RESIDUAL_TOL


# ----------------------------------------------------------------------------------------------- FK polynomial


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


@_jit
def _companion_roots(c, reverse, lead_floor):
    """Eigenvalues of the companion matrix of the degree-8 polynomial c (ascending) or of its reversal."""
    comp = np.zeros((8, 8), dtype=np.complex128)
    for i in range(1, 8):
        comp[i, i - 1] = 1.0
    lead = c[0] if reverse else c[8]
    # A leading coefficient of exactly zero (a root at infinity) would make the matrix infinite; the floor moves
    # that root far away, where the other companion (in which it is near zero) picks it up.
    if abs(lead) < lead_floor:
        lead = lead_floor if lead >= 0.0 else -lead_floor
    for i in range(8):
        ck = c[8 - i] if reverse else c[i]
        comp[i, 7] = -ck / lead
    return np.linalg.eigvals(comp)


@_jit
def _pose_dist(rl, a, b) -> float:
    dth = wrap(a[3] - b[3])
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2 + (rl * dth) ** 2)


@_jit
def fk_all_one(gp, q, out, out_res, out_det) -> int:
    """Every real FK solution of one q into out (8, 4), sorted by z; returns their number.

    Real roots of the polynomial in tan(θ/2) (|t| ≤ 1.1) and in cot(θ/2) (the rest: θ near ±180° is as well
    conditioned as θ near 0); per root, D from U X = b along U's two well-determined directions plus the two
    points of the sphere |X| = l along the third (this recovers both mirror poses where det U ≡ 0, the symmetric
    pose); Newton polish; keep if every residual ≤ FK_RESIDUAL_TOL; de-duplicate.
    """
    L, hh, rl = gp[_L], gp[_HH], gp[_RL]
    G = np.empty((4, 3))
    coef = np.empty(9)
    fk_polynomial(gp, q, G, coef)
    cmax = 0.0
    for k in range(9):
        cmax = max(cmax, abs(coef[k]))
    if cmax == 0.0:
        return 0
    c = coef / cmax
    lt2 = (gp[_LR] / L) ** 2
    count = 0
    cand = np.empty(4)
    f = np.empty(4)
    A = np.empty((4, 4))
    B = np.empty(4)
    U = np.empty((3, 3))
    b = np.empty(3)
    Q1 = np.empty(3)
    for pass_ in range(2):
        ev = _companion_roots(c, pass_ == 1, 1e-14)
        for r in range(8):
            x, y = ev[r].real, ev[r].imag
            if abs(y) > _IMAG_TOL * (1.0 + abs(x)) or abs(x) > 1.1:
                continue
            th = 2.0 * math.atan(x) if pass_ == 0 else wrap(2.0 * math.atan2(1.0, x))
            st, ct = math.sin(th), math.cos(th)
            # Q_i = G_i − σy_i (h/2) e(θ), e = (−sin θ, cos θ, 0), lengths / L; X = D − Q_1
            for i in range(4):
                sy = gp[_SY + i] * hh / L
                qx = G[i, 0] + sy * st
                qy = G[i, 1] - sy * ct
                qz = G[i, 2]
                if i == 0:
                    Q1[0], Q1[1], Q1[2] = qx, qy, qz
                else:
                    U[i - 1, 0], U[i - 1, 1], U[i - 1, 2] = qx - Q1[0], qy - Q1[1], qz - Q1[2]
            for i in range(3):
                b[i] = 0.5 * (U[i, 0] ** 2 + U[i, 1] ** 2 + U[i, 2] ** 2)
            W, S, Vt = np.linalg.svd(U)
            Xp = np.zeros(3)
            for k in range(2):
                wb = W[0, k] * b[0] + W[1, k] * b[1] + W[2, k] * b[2]
                for j in range(3):
                    Xp[j] += wb / S[k] * Vt[k, j]
            lam = math.sqrt(max(lt2 - (Xp[0] ** 2 + Xp[1] ** 2 + Xp[2] ** 2), 0.0))
            for sgn in (1.0, -1.0):
                for j in range(3):
                    cand[j] = (Q1[j] + Xp[j] + sgn * lam * Vt[2, j]) * L
                cand[3] = th
                newton(gp, cand, q, 40, 1e-15)
                res = residual(gp, cand, q)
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
                # insertion by z, lowest first
                pos = count
                while pos > 0 and out[pos - 1, 2] > cand[2]:
                    out[pos] = out[pos - 1]
                    out_res[pos] = out_res[pos - 1]
                    out_det[pos] = out_det[pos - 1]
                    pos -= 1
                out[pos] = cand
                out_res[pos] = res
                system(gp, cand, q, f, A, B)
                out_det[pos] = det(A)
                count += 1
    return count


@_jit
def fk_all_batch(gp, qs):
    n = qs.shape[0]
    out = np.full((n, MAX_SOL, 4), np.nan)
    res = np.full((n, MAX_SOL), np.nan)
    dets = np.full((n, MAX_SOL), np.nan)
    count = np.zeros(n, dtype=np.int64)
    for k in range(n):
        count[k] = fk_all_one(gp, qs[k], out[k], res[k], dets[k])
    return out, res, dets, count


@_jit
def fk_pick_batch(gp, qs, refs, mode_sign, use_mode):
    """For each q: the FK solution nearest refs[k]; with use_mode only those whose det A has mode_sign."""
    n = qs.shape[0]
    out = np.full((n, 4), np.nan)
    found = np.zeros(n, dtype=np.bool_)
    sols = np.empty((MAX_SOL, 4))
    res = np.empty(MAX_SOL)
    dets = np.empty(MAX_SOL)
    rl = gp[_RL]
    for k in range(n):
        cnt = fk_all_one(gp, qs[k], sols, res, dets)
        best = np.inf
        for s in range(cnt):
            if use_mode and not ((dets[s] > 0.0 and mode_sign > 0.0) or (dets[s] < 0.0 and mode_sign < 0.0)):
                continue
            dist = _pose_dist(rl, sols[s], refs[k])
            if dist < best:
                best = dist
                out[k] = sols[s]
                found[k] = True
    return out, found
