"""Cheap per-pose estimates for the objectives that are a worst value over a design's box, so that the exact value is
computed only at the few poses that can be the worst (issue 24, item 8).

The objectives over the box are least forces, the largest condition number and the least speed (from the largest
row norm of dψ/dp). Their exact values are what the mechanism's kernels (dp/dq by four solves, capability, cyclic
Jacobi) and ``numpy.linalg.inv`` give, bit for bit, and computing them at every pose of the box was about 40 % of a
design. :func:`estimate_from_system` gives at every pose, from the loop-closure system (A, B) that is cheap to
build, dp/dq (for the forces' estimates, through the same capability kernel), an upper bound of κ (at most twice it,
within about 2 to 40 % on the designs' boxes) and the row norm, each to the rounding of a 4×4 elimination. The caller
(:func:`origami_haptics.design.evaluate._box_objectives_fused`) computes the exact values only where the estimate
lies within a relative slack far above that rounding of the least estimate (forces, norm), or where the bound reaches
the exact κ of the pose with the largest bound: the worst exact value over those is the worst over the box. No
formula of the device is here: the kernel takes A, B and dψ/dq, computed by the mechanism's kernels, and does generic
4×4 linear algebra on them.
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.jit import jit as _jit, jit_batch as _jit_batch

__all__ = ["estimate_from_system"]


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
def estimate_from_system(A, B, scale, rate, J, cond, norm):  # pragma: no cover - compiled
    """From the linearised loop-closure system A ṗ = diag(B) q̇ of each pose (n, 4, 4) and (n, 4), with dp/dq =
    A⁻¹ diag(B) and dq/dp = diag(1/B) A:

    * J[k] ≈ dp/dq (one Gauss-Jordan elimination with partial pivoting of [A | diag(B)]; the mechanism's kernel
      solves four systems, bit for bit what the objectives report, at four times the cost);
    * cond[k] ≥ the 2-norm condition number κ = σ₁(SJ) σ₁((SJ)⁻¹) of SJ = diag(scale)·dp/dq, at most 2 κ
      (:func:`_sigma_max_bound` of SJ and of (SJ)⁻¹ = diag(1/B) A diag(1/scale));
    * norm[k] = the largest over rows i of ‖(dψ/dp)[i, :3]‖ = |rate[k, i] / B[k, i]| ‖A[k, i, :3]‖ (dψ/dp =
      diag(dψ/dq) dq/dp).

    All three to the rounding of a 4×4 elimination (about κ · 1e-16 relative); cond and norm inf where A or B is
    singular or not finite (J is then not written).

    Parameters
    ----------
    A : numpy.ndarray, shape (n, 4, 4)
        ∂f/∂p of the leg-length constraints f_i = |B_i − A_i|² − l² [m²] (``mechanism`` system kernel) [m in the x, y,
        z columns; m²/rad in the θ column].
    B : numpy.ndarray, shape (n, 4)
        −∂f_i/∂q_i, so that A ṗ = diag(B) q̇ [m²/rad].
    scale : numpy.ndarray, shape (4,)
        Row scale of the condition number (1, 1, 1, r h/2) [-, -, -, m].
    rate : numpy.ndarray, shape (n, 4)
        dψ/dq of each leg's four-bar (dimensionless).
    J : numpy.ndarray, shape (n, 4, 4)
        Out: the estimate of dp/dq [m/rad; rad/rad in the θ row].
    cond : numpy.ndarray, shape (n,)
        Out: the upper bound of κ (dimensionless).
    norm : numpy.ndarray, shape (n,)
        Out: the largest row norm of dψ/dp over x, y, z [rad/m].

    Returns
    -------
    None
        The results are written into ``J``, ``cond`` and ``norm``.
    """
    M = np.empty((4, 8))
    S = np.empty((4, 4))
    for k in range(A.shape[0]):
        singular = False
        for i in range(4):
            b = B[k, i]
            if b == 0.0 or not math.isfinite(b):
                singular = True
            for j in range(4):
                a = A[k, i, j]
                if not math.isfinite(a):
                    singular = True
                M[i, j] = a
                M[i, 4 + j] = b if i == j else 0.0
                S[i, j] = a / (b * scale[j])  # (SJ)⁻¹
        for c in range(4):  # Gauss-Jordan: [A | diag(B)] → [I | A⁻¹ diag(B)]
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
            best = max(best, abs(rate[k, i] / B[k, i]) * math.sqrt(A[k, i, 0] ** 2 + A[k, i, 1] ** 2 + A[k, i, 2] ** 2))
        norm[k] = best
        lo = _sigma_max_bound(S)
        for i in range(4):
            for j in range(4):
                J[k, i, j] = M[i, 4 + j]
                S[i, j] = scale[i] * M[i, 4 + j]
        v = lo * _sigma_max_bound(S)
        cond[k] = v if math.isfinite(v) else np.inf
