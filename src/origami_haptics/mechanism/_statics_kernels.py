"""Compiled kernel (numba) of the statics: the force-capability bound from dp/dq and the leg torque limits.

Private to the ``mechanism`` subpackage; :func:`origami_haptics.mechanism.statics.force_capability` is the checked
entry point.
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.jit import jit_batch as _jit_batch

__all__: list[str] = []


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
