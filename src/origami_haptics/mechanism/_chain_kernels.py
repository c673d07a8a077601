"""The base of the mechanism's compiled kernels (numba): the packed geometry, the kinematic chain, the 4×4 algebra
and Newton on the four leg constraints, which every topic's kernels import. The one implementation of each.

The kernels of each topic (IK, FK, Jacobians, four-bar, the fused real-time paths, ...) have their own module beside
the public module that calls them; the map is in :mod:`origami_haptics.mechanism`.

The checked functions of :mod:`origami_haptics.mechanism` check arguments, reshape batches to (n, 4) and call the
kernels; numba compiles them at first use (cached on disk), so one pose and a million poses go through the same code
at compiled speed. Private to the ``mechanism`` subpackage (``tests/test_layout.py`` lists the few callers outside).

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
from origami_haptics._util.jit import jit as _jit

__all__ = ["pack_geometry"]

# Packed geometry layout.
_L, _LR, _HH, _RL = 0, 1, 2, 3  # arm length, rod length, h/2, rotation length (h/2)
_P, _AU, _C, _SY = 4, 16, 24, 36  # P (4×3), (cos φ, sin φ) (4×2), C (4×3), σy (4)
_IR = 40  # 1/r: pose θ is the tactor's, the plate turns θ/r (Geometry.rotation_amplification)
_NPACK = 41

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
def worst_error(f, l) -> float:
    """Largest | |B_i − A_i| − l | [m] over the legs from the constraint values f_i = |B_i − A_i|² − l² (the one
    residual measure: :func:`residual` and the FK polish, which has f already, call it)."""
    worst = 0.0
    for i in range(4):
        d2 = f[i] + l * l
        if not (d2 >= 0.0):  # NaN anywhere in the pose must never pass as a small residual
            return math.inf
        worst = max(worst, abs(math.sqrt(d2) - l))
    return worst


@_jit
def residual(gp, pose, q) -> float:
    """Largest | |B_i − A_i| − l | [m] over the legs (:func:`worst_error` at the pose and leg angles)."""
    f = np.empty(4)
    A = np.empty((4, 4))
    B = np.empty(4)
    system(gp, pose, q, f, A, B)
    return worst_error(f, gp[_LR])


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


# ----------------------------------------------------------------------------------------------- Newton on the chain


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
