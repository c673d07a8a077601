"""Compiled kernels (numba) of the fused real-time paths: the per-tick work of the device in one call each.

Private to the ``mechanism`` subpackage; :class:`origami_haptics.mechanism.realtime.MotorTargets` and
:class:`~origami_haptics.mechanism.realtime.EncoderPose` are the checked entry points. :func:`motor_targets_one`
(pose target → motor angles on the allowed set) and :func:`counts_to_pose` (encoder counts → pose) cost a few µs
where the Python-level path costs ~170 µs per tick; :func:`jacobian_rate_into` gives the statics J and dψ/dq in one
call. No new formula: only the kernels of the chain (:mod:`._chain_kernels`), IK (:mod:`._ik_kernels`), Jacobian
(:mod:`._jacobian_kernels`), tracking (:mod:`._tracking_kernels`) and four-bar (:mod:`._fourbar_kernels`) in the
order the device needs them.
"""

from __future__ import annotations

import numpy as np

from origami_haptics._util.jit import jit as _jit, jit_batch as _jit_batch
from origami_haptics.mechanism._fourbar_kernels import fb_leg, fb_motor
from origami_haptics.mechanism._ik_kernels import reachable
from origami_haptics.mechanism._jacobian_kernels import jacobian_one
from origami_haptics.mechanism._tracking_kernels import track

__all__: list[str] = []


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
    if not reachable(gp, opts, p, q, status, cq, sq, f, A, B):
        projected = 1
        seg = p - neutral
        a, b = 0.0, 1.0
        for _ in range(40):
            mid = 0.5 * (a + b)
            for i in range(4):
                p[i] = neutral[i] + mid * seg[i]
            if reachable(gp, opts, p, q, status, cq, sq, f, A, B):
                a = mid
            else:
                b = mid
        for i in range(4):
            p[i] = neutral[i] + a * seg[i]
        reachable(gp, opts, p, q, status, cq, sq, f, A, B)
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
