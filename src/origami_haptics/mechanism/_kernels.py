"""Compiled kernels (numba) of the kinematic chain: the one implementation of every kinematic formula.

The public functions in :mod:`origami_haptics.mechanism.kinematics` check arguments, reshape batches to (n, 4) and call
these. Each formula exists once, here; numba compiles it at first use (cached on disk), so one pose and a million
poses go through the same code at compiled speed.

Geometry is passed packed in one float array (see :func:`pack_geometry`) so that kernels take no Python objects.

Chain (paper eqs. 1-5, Appendix A; docs/device-facts.md §1):
    A_i = P_i + L (cos φ_i cos q_i, sin φ_i cos q_i, −sin q_i)
    B_i = D + C_i + σy_i (h/2) (−sin θ, cos θ, 0)
    f_i = |B_i − A_i|² − l²
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics.mechanism._fk_coefficients import fk_coefficients as _fk_coefficients_py

__all__ = ["pack_geometry"]

# Packed geometry layout.
_L, _LR, _HH, _RL = 0, 1, 2, 3  # arm length, rod length, h/2, rotation length (h/2)
_P, _AU, _C, _SY = 4, 16, 24, 36  # P (4×3), (cos φ, sin φ) (4×2), C (4×3), σy (4)
_NPACK = 40

# Leg status codes (kinematics.LegStatus). BEYOND_SINGULARITY marks every leg of a pose whose legs are all fine
# but whose det A has the wrong sign (the pose belongs to another assembly mode).
OK, OUT_OF_REACH, BELOW_LIMIT, ABOVE_LIMIT, BEYOND_SINGULARITY = 0, 1, 2, 3, 4

#: Residual [m] a forward-kinematics solution must meet on every leg constraint.
FK_RESIDUAL_TOL = 1e-9
#: Two FK solutions closer than this [m, θ weighted by h/2] are one.
FK_DEDUP_TOL = 1e-8
MAX_SOL = 8

# error_model="numpy": a division by zero gives inf/NaN (which the kernels test for) instead of raising, and
# saves the check on every division.
from origami_haptics._util.jit import jit as _jit  # noqa: E402
_fkc = _jit(_fk_coefficients_py)


def pack_geometry(geom) -> np.ndarray:  # noqa: ANN001 - a model.Geometry
    """Pack a :class:`~origami_haptics.model.params.Geometry` into the float array the kernels take."""
    gp = np.zeros(_NPACK)
    gp[_L] = geom.arm_length
    gp[_LR] = geom.rod_length
    gp[_HH] = geom.plate_bar_length / 2
    gp[_RL] = geom.rotation_length
    # Attachment signs (σx, σy) of B_i on the plate, legs 1..4 (docs/device-facts.md §1, DB_i).
    sigma = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    phi = np.array(geom.arm_directions, dtype=float)
    c = np.zeros((4, 3))  # θ-independent part of DB_i: (σx (d/2 + d1), σy h1, 0)
    c[:, 0] = sigma[:, 0] * (geom.plate_length / 2 + geom.plate_offset_x)
    c[:, 1] = sigma[:, 1] * geom.plate_offset_y
    gp[_P : _P + 12] = np.array(geom.joint_centres, dtype=float).ravel()
    gp[_AU : _AU + 8] = np.stack([np.cos(phi), np.sin(phi)], axis=-1).ravel()
    gp[_C : _C + 12] = c.ravel()
    gp[_SY : _SY + 4] = sigma[:, 1]
    return gp


@_jit
def wrap(a: float) -> float:
    """Angle wrapped to (−π, π]."""
    # Python's float % takes the sign of the divisor, so x ∈ [0, 2π)
    x = (math.pi - a) % (2.0 * math.pi)
    return math.pi - x


# ----------------------------------------------------------------------------------------------- chain


@_jit
def system_cs(gp, pose, cq, sq, f, A, B):
    """Constraints f_i = |B_i − A_i|² − l² [m²], A = ∂f/∂p (4×4) and B_ii = −∂f_i/∂q_i (so that A ṗ = B q̇),
    from the cosines and sines of the leg angles. No allocation: this is the inner loop of IK, FK and tracking.

    With r_i = B_i − A_i: ∂f_i/∂(x, y, z) = 2 r_i, ∂f_i/∂θ = 2 r_i · ∂B_i/∂θ with
    ∂B_i/∂θ = σy_i (h/2) (−cos θ, −sin θ, 0), and B_ii = 2 r_i · ∂A_i/∂q_i with
    ∂A_i/∂q_i = L (−cos φ_i sin q_i, −sin φ_i sin q_i, −cos q_i).
    """
    L, hh = gp[_L], gp[_HH]
    l2 = gp[_LR] * gp[_LR]
    st, ct = math.sin(pose[3]), math.cos(pose[3])
    for i in range(4):
        cphi, sphi, sy = gp[_AU + 2 * i], gp[_AU + 2 * i + 1], gp[_SY + i]
        rx = pose[0] + gp[_C + 3 * i] - sy * hh * st - (gp[_P + 3 * i] + L * cphi * cq[i])
        ry = pose[1] + gp[_C + 3 * i + 1] + sy * hh * ct - (gp[_P + 3 * i + 1] + L * sphi * cq[i])
        rz = pose[2] + gp[_C + 3 * i + 2] - (gp[_P + 3 * i + 2] - L * sq[i])
        f[i] = rx * rx + ry * ry + rz * rz - l2
        A[i, 0] = 2.0 * rx
        A[i, 1] = 2.0 * ry
        A[i, 2] = 2.0 * rz
        A[i, 3] = -2.0 * sy * hh * (rx * ct + ry * st)
        B[i] = -2.0 * L * ((rx * cphi + ry * sphi) * sq[i] + rz * cq[i])


@_jit
def system(gp, pose, q, f, A, B):
    """:func:`system_cs` from the leg angles themselves."""
    cq = np.empty(4)
    sq = np.empty(4)
    for i in range(4):
        cq[i], sq[i] = math.cos(q[i]), math.sin(q[i])
    system_cs(gp, pose, cq, sq, f, A, B)


@_jit
def residual(gp, pose, q) -> float:
    """Largest | |B_i − A_i| − l | [m] over the legs."""
    f = np.empty(4)
    A = np.empty((4, 4))
    B = np.empty(4)
    system(gp, pose, q, f, A, B)
    l = gp[_LR]
    worst = 0.0
    for i in range(4):
        d2 = f[i] + l * l
        if not (d2 >= 0.0):  # NaN anywhere in the pose must never pass as a small residual
            return math.inf
        e = abs(math.sqrt(d2) - l)
        if e > worst:
            worst = e
    return worst


# ----------------------------------------------------------------------------------------------- 4×4 algebra


@_jit
def det4(A) -> float:
    """Determinant of a 4×4 matrix by cofactors (exact formula, no pivoting decisions, no allocation)."""
    s0 = A[0, 0] * A[1, 1] - A[1, 0] * A[0, 1]
    s1 = A[0, 0] * A[1, 2] - A[1, 0] * A[0, 2]
    s2 = A[0, 0] * A[1, 3] - A[1, 0] * A[0, 3]
    s3 = A[0, 1] * A[1, 2] - A[1, 1] * A[0, 2]
    s4 = A[0, 1] * A[1, 3] - A[1, 1] * A[0, 3]
    s5 = A[0, 2] * A[1, 3] - A[1, 2] * A[0, 3]
    c5 = A[2, 2] * A[3, 3] - A[3, 2] * A[2, 3]
    c4 = A[2, 1] * A[3, 3] - A[3, 1] * A[2, 3]
    c3 = A[2, 1] * A[3, 2] - A[3, 1] * A[2, 2]
    c2 = A[2, 0] * A[3, 3] - A[3, 0] * A[2, 3]
    c1 = A[2, 0] * A[3, 2] - A[3, 0] * A[2, 2]
    c0 = A[2, 0] * A[3, 1] - A[3, 0] * A[2, 1]
    return s0 * c5 - s1 * c4 + s2 * c3 + s3 * c2 - s4 * c1 + s5 * c0


@_jit
def solve4(A, b, x, M) -> bool:
    """Solve A x = b for 4×4 A by Gaussian elimination with partial pivoting; M (4×5) is scratch.
    Returns False when A is singular."""
    for i in range(4):
        for j in range(4):
            M[i, j] = A[i, j]
        M[i, 4] = b[i]
    for k in range(4):
        p = k
        for i in range(k + 1, 4):
            if abs(M[i, k]) > abs(M[p, k]):
                p = i
        if M[p, k] == 0.0:
            return False
        if p != k:
            for j in range(5):
                M[k, j], M[p, j] = M[p, j], M[k, j]
        for i in range(k + 1, 4):
            m = M[i, k] / M[k, k]
            for j in range(k, 5):
                M[i, j] -= m * M[k, j]
    for i in range(3, -1, -1):
        s = M[i, 4]
        for j in range(i + 1, 4):
            s -= M[i, j] * x[j]
        x[i] = s / M[i, i]
    return True


@_jit
def same_sign(a: float, b: float) -> bool:
    return (a > 0.0 and b > 0.0) or (a < 0.0 and b < 0.0)


# ----------------------------------------------------------------------------------------------- IK


@_jit
def ik_one(gp, pose, qmin, qmax, check_limits, check_mode, mode_sign, q, status, cq, sq, f, A, B) -> bool:
    """Closed-form IK of one pose (docs/device-facts.md §1): fills q and status per leg, returns the assembly-mode flag.

    I sin q + J cos q + K = 0 with v = B_i − P_i, I = 2 L v_z, J = −2 L (v_x cos φ + v_y sin φ),
    K = L² − l² + |v|²; as R cos(q − α) = −K with R = √(I² + J²), α = atan2(I, J), the working (arm-outward)
    branch is q = α + β, β = arccos(−K/R) ∈ [0, π]. cos q and sin q follow from the angle-sum identities
    (cos α = J/R, sin α = I/R, cos β = −K/R, sin β = √(1 − K²/R²)), which the mode check reuses.
    cq, sq, f, A, B are scratch.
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
        R = math.sqrt(I * I + J * J)
        if not (R > 0.0) or abs(K) > R:
            status[i] = OUT_OF_REACH
            q[i] = np.nan
            all_reach = False
            continue
        ca, sa = J / R, I / R
        cb = -K / R
        sb = math.sqrt(max(1.0 - cb * cb, 0.0))
        cq[i] = ca * cb - sa * sb
        sq[i] = sa * cb + ca * sb
        qi = math.atan2(sq[i], cq[i])
        q[i] = qi
        status[i] = OK
        if check_limits:
            if qi < qmin:
                status[i] = BELOW_LIMIT
            elif qi > qmax:
                status[i] = ABOVE_LIMIT
    if not check_mode or not all_reach:
        return True
    system_cs(gp, pose, cq, sq, f, A, B)
    return same_sign(det4(A), mode_sign)


@_jit
def ik_into(gp, poses, opts, q, status) -> int:
    """IK of every pose into q (n, 4) and status (n, 4); returns the number of poses not reachable.

    opts = (lowest leg angle, highest leg angle, check limits (0/1), check mode (0/1), sign of det A at home).
    """
    n = poses.shape[0]
    cq = np.empty(4)
    sq = np.empty(4)
    f = np.empty(4)
    A = np.empty((4, 4))
    B = np.empty(4)
    check_limits, check_mode = opts[2] != 0.0, opts[3] != 0.0
    bad = 0
    for k in range(n):
        ok_mode = ik_one(gp, poses[k], opts[0], opts[1], check_limits, check_mode, opts[4], q[k], status[k], cq, sq, f, A, B)
        fine = ok_mode
        for i in range(4):
            if status[k, i] != OK:
                fine = False
        if not ok_mode:
            for i in range(4):
                status[k, i] = BEYOND_SINGULARITY
        if not fine:
            bad += 1
    return bad


# ----------------------------------------------------------------------------------------------- Jacobians


@_jit
def system_into(gp, poses, qs, f, A, B):
    """f (n, 4), A (n, 4, 4), B (n, 4) for each pose and its leg angles."""
    for k in range(poses.shape[0]):
        system(gp, poses[k], qs[k], f[k], A[k], B[k])


@_jit
def jacobian_one(gp, pose, q, J) -> float:
    """J = dp/dq = A⁻¹ diag(B) for one pose into J (4×4); returns det A (0 at a parallel singularity, J NaN)."""
    f = np.empty(4)
    A = np.empty((4, 4))
    B = np.empty(4)
    e = np.zeros(4)
    x = np.empty(4)
    M = np.empty((4, 5))
    system(gp, pose, q, f, A, B)
    d = det4(A)
    for j in range(4):
        e[:] = 0.0
        e[j] = B[j]
        ok = solve4(A, e, x, M)
        for i in range(4):
            J[i, j] = x[i] if ok else np.nan
    return d


@_jit
def jacobian_into(gp, poses, qs, J, dets) -> int:
    """:func:`jacobian_one` for each pose into J (n, 4, 4) and dets (n); returns how many A are singular."""
    singular = 0
    for k in range(poses.shape[0]):
        dets[k] = jacobian_one(gp, poses[k], qs[k], J[k])
        if dets[k] == 0.0:
            singular += 1
    return singular


# ----------------------------------------------------------------------------------------------- Newton FK


@_jit
def newton(gp, pose, q, max_iter, tol) -> bool:
    """Newton on the four constraints for fixed q, in place on ``pose``; True if the step fell below ``tol``."""
    f = np.empty(4)
    A = np.empty((4, 4))
    B = np.empty(4)
    step = np.empty(4)
    M = np.empty((4, 5))
    cq = np.empty(4)
    sq = np.empty(4)
    for i in range(4):
        cq[i], sq[i] = math.cos(q[i]), math.sin(q[i])
    rl = gp[_RL]
    for _ in range(max_iter):
        system_cs(gp, pose, cq, sq, f, A, B)
        if not solve4(A, f, step, M):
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
    d0 = det4(A)
    if not newton(gp, out, q, max_iter, tol):
        return False
    system(gp, out, q, f, A, B)
    if not same_sign(d0, det4(A)):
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
            pair[sgn_i, 3] = th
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
            system(gp, cand, q, f, A, B)
            out_det[pos] = det4(A)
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


# ----------------------------------------------------------------------------------------------- conditioning, statics


@_jit
def _sym_eig_extremes(N) -> tuple[float, float]:
    """Smallest and largest eigenvalue of a symmetric 4×4 matrix (cyclic Jacobi rotations, in place)."""
    for _ in range(30):
        off = 0.0
        for p in range(4):
            for r in range(p + 1, 4):
                off += N[p, r] * N[p, r]
        if off < 1e-30 * (N[0, 0] ** 2 + N[1, 1] ** 2 + N[2, 2] ** 2 + N[3, 3] ** 2) or off == 0.0:
            break
        for p in range(4):
            for r in range(p + 1, 4):
                if N[p, r] == 0.0:
                    continue
                tau = (N[r, r] - N[p, p]) / (2.0 * N[p, r])
                t = (1.0 if tau >= 0.0 else -1.0) / (abs(tau) + math.sqrt(1.0 + tau * tau))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = t * c
                for k in range(4):
                    nkp, nkr = N[k, p], N[k, r]
                    N[k, p], N[k, r] = c * nkp - s * nkr, s * nkp + c * nkr
                for k in range(4):
                    npk, nrk = N[p, k], N[r, k]
                    N[p, k], N[r, k] = c * npk - s * nrk, s * npk + c * nrk
    lo, hi = N[0, 0], N[0, 0]
    for k in range(1, 4):
        lo, hi = min(lo, N[k, k]), max(hi, N[k, k])
    return lo, hi


@_jit
def condition_into(J, scale, out):
    """2-norm condition number of diag(scale)·J for each J (n, 4, 4) into out (n): √(λmax/λmin) of (SJ)ᵀ(SJ)."""
    N = np.empty((4, 4))
    for k in range(J.shape[0]):
        for i in range(4):
            for j in range(4):
                s = 0.0
                for m in range(4):
                    s += scale[m] * J[k, m, i] * scale[m] * J[k, m, j]
                N[i, j] = s
        lo, hi = _sym_eig_extremes(N)
        out[k] = math.sqrt(hi / lo) if lo > 0.0 and math.isfinite(hi) else np.inf


@_jit
def capability_into(J, tau, directional, torque, isotropic):
    """Force capability from dp/dq and per-leg torque limits (statics.force_capability).

    Leg torques are τ = Jᵀ w; along a unit force direction u (Mz = 0) the largest force is min_k τ_k/|J[:3,k]·u|,
    about z min_k τ_k/|J[3,k]|, and in every direction min_k τ_k/|J[:3,k]| (the largest ball in the polytope).
    directional (n, 6) gets ±x, ±y, ±z; torque (n, 2) +Mz, −Mz; isotropic (n).
    """
    for k in range(J.shape[0]):
        iso = np.inf
        tz = np.inf
        for leg in range(4):
            t = tau[k, leg]
            nrm = math.sqrt(J[k, 0, leg] ** 2 + J[k, 1, leg] ** 2 + J[k, 2, leg] ** 2)
            if nrm > 0.0:
                iso = min(iso, t / nrm)
            if J[k, 3, leg] != 0.0:
                tz = min(tz, t / abs(J[k, 3, leg]))
        isotropic[k] = iso
        torque[k, 0] = tz
        torque[k, 1] = tz
        for ax in range(3):
            f = np.inf
            for leg in range(4):
                a = abs(J[k, ax, leg])
                if a > 0.0:
                    f = min(f, tau[k, leg] / a)
            directional[k, 2 * ax] = f
            directional[k, 2 * ax + 1] = f


# ----------------------------------------------------------------------------------------------- four-bar (docs/device-facts.md §2)


def pack_fourbar(fb) -> np.ndarray:  # noqa: ANN001 - a model.FourBar
    """Pack a :class:`~origami_haptics.model.params.FourBar` for the kernels."""
    return np.array([fb.leg_link, fb.coupler, fb.motor_link, fb.ground, fb.motor_offset, fb.leg_offset, float(fb.assembly)])


@_jit
def fb_motor(fbp, q):
    """(ψ, dψ/dq, closes) for one leg angle q on the model's assembly branch.

    Loop closure f(t, ψ') = A1 + A2 cos ψ' + A3 sin ψ' = 0 with t = q − motor_offset + leg_offset,
    ψ' = ψ − motor_offset, A1 = af² − bf² + cf² + df² − 2 af df cos t, A2 = 2 cf df − 2 af cf cos t,
    A3 = −2 af cf sin t. As A1 + R cos(ψ' − α) = 0 (R = √(A2² + A3²), α = atan2(A3, A2)), ψ' = α − s·arccos(−A1/R)
    gives ∂f/∂ψ' the sign s: s is the assembly sign, kept by continuity. dψ/dq = −(∂f/∂t)/(∂f/∂ψ').
    """
    af, bf, cf, df, mo, lo, s = fbp[0], fbp[1], fbp[2], fbp[3], fbp[4], fbp[5], fbp[6]
    t = q - mo + lo
    ct, st = math.cos(t), math.sin(t)
    a1 = af * af - bf * bf + cf * cf + df * df - 2.0 * af * df * ct
    a2 = 2.0 * cf * df - 2.0 * af * cf * ct
    a3 = -2.0 * af * cf * st
    r = math.sqrt(a2 * a2 + a3 * a3)
    if not (r > 0.0) or abs(a1) > r:
        return np.nan, np.nan, False
    pp = math.atan2(a3, a2) - s * math.acos(-a1 / r)
    cp, sp = math.cos(pp), math.sin(pp)
    dfdt = 2.0 * af * df * st + 2.0 * af * cf * (st * cp - ct * sp)
    dfdpsi = -a2 * sp + a3 * cp
    rate = -dfdt / dfdpsi
    if not math.isfinite(rate):
        return np.nan, np.nan, False
    return wrap(pp + mo), rate, True


@_jit
def fb_leg(fbp, psi):
    """(q, closes) for one motor angle ψ: the inverse of :func:`fb_motor` on the same assembly.

    The loop closure read as an equation in t: k + j cos t + i sin t = 0. Of its two roots the one whose
    ∂f/∂ψ' has the assembly sign is kept; if both do, the one that maps back to ψ.
    """
    af, bf, cf, df, mo, lo, s = fbp[0], fbp[1], fbp[2], fbp[3], fbp[4], fbp[5], fbp[6]
    pp = psi - mo
    cp, sp = math.cos(pp), math.sin(pp)
    k = af * af - bf * bf + cf * cf + df * df + 2.0 * cf * df * cp
    j = -2.0 * af * df - 2.0 * af * cf * cp
    i = -2.0 * af * cf * sp
    r = math.sqrt(i * i + j * j)
    if not (r > 0.0) or abs(k) > r:
        return np.nan, False
    alpha = math.atan2(i, j)
    beta = math.acos(-k / r)
    best_q, best_err, found = np.nan, np.inf, False
    for sign in (1.0, -1.0):
        t = alpha + sign * beta
        ct, st = math.cos(t), math.sin(t)
        a2 = 2.0 * cf * df - 2.0 * af * cf * ct
        a3 = -2.0 * af * cf * st
        dfdpsi = -a2 * sp + a3 * cp
        if not same_sign(dfdpsi, s):
            continue
        q = wrap(t + mo - lo)
        back, _, ok = fb_motor(fbp, q)
        err = abs(wrap(back - psi)) if ok else np.inf
        if err < best_err:
            best_q, best_err, found = q, err, True
    return best_q, found


@_jit
def fb_motor_into(fbp, q, psi, rate, ok):
    """:func:`fb_motor` for every entry of q (flat) into psi, rate, ok."""
    for k in range(q.size):
        psi[k], rate[k], ok[k] = fb_motor(fbp, q[k])


@_jit
def fb_leg_into(fbp, psi, q, ok):
    """:func:`fb_leg` for every entry of ψ (flat) into q, ok."""
    for k in range(psi.size):
        q[k], ok[k] = fb_leg(fbp, psi[k])


# ----------------------------------------------------------------------------------------------- real-time hot path
# The per-tick work of the device, fused so one call does it (the Python-level path costs ~170 µs per tick, this
# a few µs): nothing here is a new formula, only the kernels above in the order the device needs them.


@_jit
def _reachable(gp, opts, pose, q, status, cq, sq, f, A, B) -> bool:
    if not ik_one(gp, pose, opts[0], opts[1], opts[2] != 0.0, opts[3] != 0.0, opts[4], q, status, cq, sq, f, A, B):
        return False
    for i in range(4):
        if status[i] != OK:
            return False
    return True


@_jit
def motor_targets_one(gp, fbp, opts, lo, hi, neutral, pose, psi) -> int:
    """Pose target → motor-angle targets ψ (into ``psi``) on the allowed set: clip to the task box [lo, hi], and
    where still unreachable bisect (40 halvings) on the segment from the neutral pose, which the reachable set is
    star-shaped about. Returns 0 (as commanded), 1 (projected) or −1 (a four-bar cannot close)."""
    q = np.empty(4)
    status = np.empty(4, dtype=np.int64)
    cq = np.empty(4)
    sq = np.empty(4)
    f = np.empty(4)
    A = np.empty((4, 4))
    B = np.empty(4)
    p = np.empty(4)
    projected = 0
    for i in range(4):
        p[i] = min(max(pose[i], lo[i]), hi[i])
        if p[i] != pose[i]:
            projected = 1
    if not _reachable(gp, opts, p, q, status, cq, sq, f, A, B):
        projected = 1
        seg = p - neutral
        a, b = 0.0, 1.0
        for _ in range(40):
            mid = 0.5 * (a + b)
            for i in range(4):
                p[i] = neutral[i] + mid * seg[i]
            if _reachable(gp, opts, p, q, status, cq, sq, f, A, B):
                a = mid
            else:
                b = mid
        for i in range(4):
            p[i] = neutral[i] + a * seg[i]
        _reachable(gp, opts, p, q, status, cq, sq, f, A, B)
    for i in range(4):
        v, _, ok = fb_motor(fbp, q[i])
        if not ok:
            return -1
        psi[i] = v
    return projected


@_jit
def counts_to_pose(gp, fbp, zero_angle, zero_counts, rad_per_count, counts, previous, psi, q, out) -> int:
    """Encoder counts → motor angles ψ → leg angles q (four-bar inverse) → pose by Newton from ``previous``.
    Returns 1 (tracked), 0 (Newton did not converge: the caller falls back to the polynomial FK) or −1 (a
    four-bar cannot be assembled at that motor angle)."""
    for i in range(4):
        psi[i] = zero_angle[i] + (counts[i] - zero_counts[i]) * rad_per_count
        v, ok = fb_leg(fbp, psi[i])
        if not ok:
            return -1
        q[i] = v
    return 1 if track(gp, q, previous, 8, 1e-13, out) else 0
