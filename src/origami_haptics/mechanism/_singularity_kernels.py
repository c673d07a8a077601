"""Compiled kernels (numba) of the conditioning: the 2-norm condition number of the scaled Jacobian.

Private to the ``mechanism`` subpackage; :func:`origami_haptics.mechanism.singularity.condition_number` is the checked
entry point.
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.jit import jit as _jit, jit_batch as _jit_batch

__all__: list[str] = []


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
