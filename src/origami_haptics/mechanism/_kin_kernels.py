"""Compiled kernels (numba) of the kinematic chain: constraints, 4×4 algebra, IK, Jacobians, Newton tracking,
conditioning and the force-capability bound. The one implementation of each of these formulas.

The checked functions of :mod:`origami_haptics.mechanism` (``ik``, ``fk``, ``jacobian`` ...) check arguments, reshape
batches to (n, 4) and call these; numba compiles them at first use (cached on disk), so one pose and a million
poses go through the same code at compiled speed. Private to the ``mechanism`` subpackage.

Geometry is passed packed in one float array (see :func:`pack_geometry`) so that kernels take no Python objects.

Chain (paper eqs. 1-5, Appendix A; docs/device-facts.md §1):
    A_i = P_i + L (cos φ_i cos q_i, sin φ_i cos q_i, −sin q_i)
    B_i = D + C_i + σy_i (h/2) (−sin(θ/r), cos(θ/r), 0)   (θ of the tactor; θ/r of the plate, r = 1 on the paper's device)
    f_i = |B_i − A_i|² − l²
"""

from __future__ import annotations

import math

import numpy as np

# error_model="numpy" (in the one decorator): a division by zero gives inf/NaN, which the kernels test for.
from origami_haptics._util.jit import jit as _jit, jit_batch as _jit_batch

__all__ = ["pack_geometry"]

# Packed geometry layout.
_L, _LR, _HH, _RL = 0, 1, 2, 3  # arm length, rod length, h/2, rotation length (h/2)
_P, _AU, _C, _SY = 4, 16, 24, 36  # P (4×3), (cos φ, sin φ) (4×2), C (4×3), σy (4)
_IR = 40  # 1/r: pose θ is the tactor's, the plate turns θ/r (Geometry.rotation_amplification)
_NPACK = 41

# Leg status codes (kinematics.LegStatus). BEYOND_SINGULARITY marks every leg of a pose whose legs are all fine
# but whose det A has the wrong sign (the pose belongs to another assembly mode).
OK, OUT_OF_REACH, BELOW_LIMIT, ABOVE_LIMIT, BEYOND_SINGULARITY = 0, 1, 2, 3, 4

#: Residual [m] a forward-kinematics solution must meet on every leg constraint.
FK_RESIDUAL_TOL = 1e-9


def pack_geometry(geom) -> np.ndarray:  # noqa: ANN001 - a model.Geometry
    """Pack a geometry into the float array the kernels take.

    Parameters
    ----------
    geom : Geometry
        The model's :class:`~origami_haptics.model.params.Geometry` (lengths [m], directions [rad]).

    Returns
    -------
    numpy.ndarray, shape (41,)
        L, l, h/2, h/2 [m], then P (4×3) [m], (cos φ, sin φ) (4×2), C (4×3) [m], σy (4), 1/r (the rotation
        amplification's inverse: kernels take the tactor's θ and turn the plate by θ/r).
    """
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
    gp[_IR] = 1.0 / geom.rotation_amplification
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
    ir = gp[_IR]
    st, ct = math.sin(pose[3] * ir), math.cos(pose[3] * ir)
    for i in range(4):
        cphi, sphi, sy = gp[_AU + 2 * i], gp[_AU + 2 * i + 1], gp[_SY + i]
        rx = pose[0] + gp[_C + 3 * i] - sy * hh * st - (gp[_P + 3 * i] + L * cphi * cq[i])
        ry = pose[1] + gp[_C + 3 * i + 1] + sy * hh * ct - (gp[_P + 3 * i + 1] + L * sphi * cq[i])
        rz = pose[2] + gp[_C + 3 * i + 2] - (gp[_P + 3 * i + 2] - L * sq[i])
        f[i] = rx * rx + ry * ry + rz * rz - l2
        A[i, 0] = 2.0 * rx
        A[i, 1] = 2.0 * ry
        A[i, 2] = 2.0 * rz
        A[i, 3] = -2.0 * sy * hh * (rx * ct + ry * st) * ir  # ∂/∂θ_tactor = (1/r) ∂/∂θ_plate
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
    st, ct = math.sin(pose[3] * gp[_IR]), math.cos(pose[3] * gp[_IR])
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


@_jit_batch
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


@_jit_batch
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


@_jit_batch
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


@_jit_batch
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


@_jit_batch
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


@_jit_batch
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
