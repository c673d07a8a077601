"""Compiled kernels (numba) of the four-bar transmission (docs/device-facts.md §2) and the fused real-time paths.

Private to the ``mechanism`` subpackage; :mod:`origami_haptics.mechanism.fourbar` holds the checked functions.
The real-time kernels (:func:`motor_targets_one`, :func:`counts_to_pose`) are the per-tick work of the device fused
into one call (the Python-level path costs ~170 µs per tick, these a few µs): no new formula, only the kernels of
the chain and of the four-bar in the order the device needs them.
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.jit import jit as _jit, jit_batch as _jit_batch
from origami_haptics.mechanism._kin_kernels import OK, ik_one, jacobian_one, same_sign, track, wrap

__all__ = ["pack_fourbar"]


def pack_fourbar(fb) -> np.ndarray:  # noqa: ANN001 - a model.FourBar
    """Pack a four-bar for the kernels.

    Parameters
    ----------
    fb : FourBar
        The model's :class:`~origami_haptics.model.params.FourBar`.

    Returns
    -------
    numpy.ndarray, shape (7,)
        af, bf, cf, df [m], motor_offset, leg_offset [rad], assembly sign (±1).
    """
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


@_jit_batch
def fb_motor_into(fbp, q, psi, rate, ok):
    """:func:`fb_motor` for every entry of q (flat) into psi, rate, ok."""
    for k in range(q.size):
        psi[k], rate[k], ok[k] = fb_motor(fbp, q[k])


@_jit_batch
def fb_leg_into(fbp, psi, q, ok):
    """:func:`fb_leg` for every entry of ψ (flat) into q, ok."""
    for k in range(psi.size):
        q[k], ok[k] = fb_leg(fbp, psi[k])


# ----------------------------------------------------------------------------------------------- real-time hot path


@_jit
def _reachable(gp, opts, pose, q, status, cq, sq, f, A, B) -> bool:
    if not ik_one(gp, pose, opts[0], opts[1], opts[2] != 0.0, opts[3] != 0.0, opts[4], q, status, cq, sq, f, A, B):
        return False
    for i in range(4):
        if status[i] != OK:
            return False
    return True


@_jit
def _scratch():
    """Work arrays of one projection: leg angles, IK status, cos/sin of q, residual, Newton matrix and step, pose."""
    return (np.empty(4), np.empty(4, dtype=np.int64), np.empty(4), np.empty(4), np.empty(4), np.empty((4, 4)),
            np.empty(4), np.empty(4))


@_jit
def _project_into(gp, opts, lo, hi, neutral, pose, p, q, status, cq, sq, f, A, B) -> int:
    """The allowed pose for ``pose`` into ``p`` (and its leg angles into ``q``): clip to the task box [lo, hi], and
    where still unreachable bisect (40 halvings) on the segment from the neutral pose, which the reachable set is
    star-shaped about. Returns 1 if the pose was moved, else 0. The one projection of the package."""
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
    return projected


@_jit_batch
def project_many(gp, opts, lo, hi, neutral, poses, out) -> int:
    """:func:`_project_into` for each row of ``poses`` (n, 4) into ``out`` (n, 4); returns how many were moved."""
    q, status, cq, sq, f, A, B, p = _scratch()
    moved = 0
    for k in range(poses.shape[0]):
        moved += _project_into(gp, opts, lo, hi, neutral, poses[k], p, q, status, cq, sq, f, A, B)
        for i in range(4):
            out[k, i] = p[i]
    return moved


@_jit
def motor_targets_one(gp, fbp, opts, lo, hi, neutral, pose, psi) -> int:
    """Pose target → motor-angle targets ψ (into ``psi``) on the allowed set (:func:`_project_into`), then the
    four-bar. Returns 0 (as commanded), 1 (projected) or −1 (a four-bar cannot close)."""
    q, status, cq, sq, f, A, B, p = _scratch()
    projected = _project_into(gp, opts, lo, hi, neutral, pose, p, q, status, cq, sq, f, A, B)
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


@_jit_batch
def jacobian_rate_into(gp, fbp, poses, qs, J, rate) -> int:
    """J = dp/dq (:func:`jacobian_one`) into J (n, 4, 4) and dψ/dq (:func:`fb_motor`) into rate (n, 4) for each pose
    and its leg angles: what the statics need, in one call. Returns 1 if some A is singular, plus 2 if some
    four-bar does not close there."""
    flags = 0
    for k in range(poses.shape[0]):
        if jacobian_one(gp, poses[k], qs[k], J[k]) == 0.0:
            flags |= 1
        for i in range(4):
            _, r, ok = fb_motor(fbp, qs[k, i])
            rate[k, i] = r
            if not ok:
                flags |= 2
    return flags
