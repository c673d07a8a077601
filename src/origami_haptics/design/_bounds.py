"""Cheap per-pose bounds and estimates for two objectives that are a worst value over a design's box, so that the
exact value is computed only at the few poses that can be the worst (issue 24, item 8).

``worst_condition`` is the largest condition number over the box and ``min_speed`` comes from the largest row norm
of dψ/dp over the box. Their exact values are what :func:`origami_haptics.mechanism._kernels.condition_into` (cyclic
Jacobi) and ``numpy.linalg.inv`` give, bit for bit; computing those at every pose of the box was about a third of a
design. Here one compiled pass gives at every pose an upper bound of κ (at most twice it, within about 2 % on the
designs' boxes) and an estimate of the row norm to the rounding of a 4×4 inversion. The caller computes the exact κ only where the bound reaches the exact κ of
the pose with the largest bound, and the exact norm only near the largest estimate: the worst exact value over those
is the worst over the box. No formula of the device is here: the kernel takes dp/dq and dψ/dq, computed by the
mechanism's kernels, and does generic 4×4 linear algebra on them.
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.jit import jit as _jit, jit_batch as _jit_batch

__all__ = ["estimate_condition_and_rate_norm"]


@_jit
def _sigma_max_bound(A) -> float:
    """An upper bound of the largest singular value σ₁ of a 4×4 matrix A, at most √2 σ₁ and in practice within a
    few % of it: ‖A Aᵀ‖_F^(1/2) = (Σ σᵢ⁴)^(1/4)."""
    f = 0.0
    for i in range(4):
        for j in range(i, 4):
            g = A[i, 0] * A[j, 0] + A[i, 1] * A[j, 1] + A[i, 2] * A[j, 2] + A[i, 3] * A[j, 3]
            f += g * g if i == j else 2.0 * g * g
    return math.sqrt(math.sqrt(f))


@_jit_batch
def estimate_condition_and_rate_norm(J, scale, rate, cond, norm):  # pragma: no cover - compiled
    """For each dp/dq J[k] (n, 4, 4): cond[k] ≥ the 2-norm condition number κ = σ₁(SJ) σ₁((SJ)⁻¹) of diag(scale)·J[k]
    = SJ, at most 2 κ (:func:`_sigma_max_bound` of each), and norm[k] ≈ the largest over rows i of ‖(dψ/dp)[i, :3]‖ =
    |rate[k, i]| ‖(J[k]⁻¹)[i, :3]‖ (dψ/dp = diag(dψ/dq) J⁻¹), to the rounding of a 4×4 inversion (about κ · 1e-16
    relative). inf where J[k] is singular or not finite."""
    M = np.empty((4, 8))
    S = np.empty((4, 4))
    for k in range(J.shape[0]):
        singular = False
        for i in range(4):
            for j in range(4):
                S[i, j] = scale[i] * J[k, i, j]
                M[i, j] = J[k, i, j]
                M[i, 4 + j] = 1.0 if i == j else 0.0
                if not math.isfinite(J[k, i, j]):
                    singular = True
        for c in range(4):  # Gauss-Jordan with partial pivoting: M = [J | I] → [I | J⁻¹]
            if singular:
                break
            p = c
            for r in range(c + 1, 4):
                if abs(M[r, c]) > abs(M[p, c]):
                    p = r
            if M[p, c] == 0.0:
                singular = True
                break
            if p != c:
                for j in range(c, 8):
                    M[c, j], M[p, j] = M[p, j], M[c, j]
            inv_piv = 1.0 / M[c, c]
            for j in range(c, 8):
                M[c, j] *= inv_piv
            for r in range(4):
                if r != c:
                    f = M[r, c]
                    for j in range(c, 8):
                        M[r, j] -= f * M[c, j]
        if singular:
            cond[k] = np.inf
            norm[k] = np.inf
            continue
        best = 0.0
        for i in range(4):
            best = max(best, abs(rate[k, i]) * math.sqrt(M[i, 4] ** 2 + M[i, 5] ** 2 + M[i, 6] ** 2))
        norm[k] = best
        hi = _sigma_max_bound(S)
        for i in range(4):  # (SJ)⁻¹ = J⁻¹ diag(1/scale), into S
            for j in range(4):
                S[i, j] = M[i, 4 + j] / scale[j]
        v = hi * _sigma_max_bound(S)
        cond[k] = v if math.isfinite(v) else np.inf
