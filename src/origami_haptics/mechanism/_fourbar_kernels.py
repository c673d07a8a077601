"""Compiled kernels (numba) of the four-bar transmission (docs/device-facts.md §2): leg angle ↔ motor angle.

Private to the ``mechanism`` subpackage; :mod:`origami_haptics.mechanism.fourbar` holds the checked functions.
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.jit import jit as _jit, jit_batch as _jit_batch
from origami_haptics.mechanism._chain_kernels import same_sign, wrap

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
