"""Compiled kernels (numba) of the Jacobians: the constraint system over many poses and J = dp/dq = A⁻¹ diag(B).

Private to the ``mechanism`` subpackage; :func:`origami_haptics.mechanism.jacobian.jacobian` and friends are the
checked entry points. The constraints and their derivatives are :func:`._chain_kernels.system_cs`.
"""

from __future__ import annotations

import numpy as np

from origami_haptics._util.jit import jit as _jit, jit_batch as _jit_batch
from origami_haptics.mechanism._chain_kernels import det4, solve4, system

__all__: list[str] = []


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
