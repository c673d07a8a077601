"""Compiled kernels (numba) of the closed-form inverse kinematics, the leg status codes and the reach test.

Private to the ``mechanism`` subpackage; :func:`origami_haptics.mechanism.ik.solve_ik` and friends are the checked
entry points. The chain and the packed geometry are those of :mod:`._chain_kernels`.
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.jit import jit as _jit, jit_batch as _jit_batch
from origami_haptics.mechanism._chain_kernels import _AU, _C, _HH, _IR, _L, _LR, _P, _SY, det4, same_sign, system_cs

__all__: list[str] = []


# Leg status codes (kinematics.LegStatus). BEYOND_SINGULARITY marks every leg of a pose whose legs are all fine
# but whose det A has the wrong sign (the pose belongs to another assembly mode).
OK, OUT_OF_REACH, BELOW_LIMIT, ABOVE_LIMIT, BEYOND_SINGULARITY = 0, 1, 2, 3, 4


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


@_jit
def reachable(gp, opts, pose, q, status, cq, sq, f, A, B) -> bool:
    """True if every leg reaches ``pose`` within its limits in the assembly mode (the IK options ``opts`` of
    :func:`ik_into`); q, status and the rest are filled as by :func:`ik_one`."""
    if not ik_one(gp, pose, opts[0], opts[1], opts[2] != 0.0, opts[3] != 0.0, opts[4], q, status, cq, sq, f, A, B):
        return False
    for i in range(4):
        if status[i] != OK:
            return False
    return True
