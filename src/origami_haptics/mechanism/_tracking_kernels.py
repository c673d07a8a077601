"""Compiled kernel (numba) of real-time forward kinematics: Newton from the previous pose, kept in its assembly mode.

Private to the ``mechanism`` subpackage; :func:`origami_haptics.mechanism.tracking.fk_track` and
:class:`~origami_haptics.mechanism.tracking.FKTracker` are the checked entry points, and the fused encoder path of
:mod:`._realtime_kernels` calls :func:`track` too.
"""

from __future__ import annotations

import numpy as np

from origami_haptics._util.jit import jit as _jit
from origami_haptics.mechanism._chain_kernels import FK_RESIDUAL_TOL, det4, newton, residual, same_sign, system, wrap

__all__: list[str] = []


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
