"""Four-bar transmission between the gearhead output (motor angle ψ) and the leg (angle q), DEVICE_FACTS §2.

With t = q − motor_offset + leg_offset and ψ' = ψ − motor_offset the loop closure is

    f(t, ψ') = A1(t) + A2(t) cos ψ' + A3(t) sin ψ' = 0,
    A1 = af² − bf² + cf² + df² − 2 af df cos t,   A2 = 2 cf df − 2 af cf cos t,   A3 = −2 af cf sin t.

For a given leg angle there are two motor angles (the two assemblies of the four-bar). The model's
``fourbar.assembly`` is the sign of ∂f/∂ψ' of the assembled mechanism; that sign cannot change without passing
through a four-bar singularity (∂f/∂ψ' = 0), so keeping it is "choosing the branch by continuity".
Torque: τ_q = τ_ψ · dψ/dq (virtual work through a lossless linkage).

All angles in rad, vectorised over any leading shape; the last axis is usually the four legs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ._checks import as_vectors
from .errors import TransmissionError

if TYPE_CHECKING:
    from .model import DeviceModel

__all__ = ["motor_angles", "leg_angles", "motor_angle_rate", "fourbar_state"]


def _terms(model: "DeviceModel", t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    fb = model.fourbar
    af, bf, cf, df = fb.leg_link, fb.coupler, fb.motor_link, fb.ground
    ct, st = np.cos(t), np.sin(t)
    a1 = af**2 - bf**2 + cf**2 + df**2 - 2 * af * df * ct
    a2 = 2 * cf * df - 2 * af * cf * ct
    a3 = -2 * af * cf * st
    return a1, a2, a3


def _raise_out_of_range(q_or_psi: np.ndarray, bad: np.ndarray, what: str) -> None:
    idx = tuple(int(i) for i in np.argwhere(bad)[0])
    leg = idx[-1] + 1 if q_or_psi.ndim >= 1 else 1
    raise TransmissionError(
        f"four-bar cannot be assembled at {what} = {np.degrees(q_or_psi[idx]):.4g}° (leg {leg}, index {idx})"
    )


def _motor_from_t(model: "DeviceModel", t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """ψ' and the discriminant-ok mask for t, on the model's assembly branch."""
    a1, a2, a3 = _terms(model, t)
    r = np.hypot(a2, a3)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = -a1 / r
    ok = np.abs(c) <= 1.0
    # f = a1 + r cos(ψ' − α) with α = atan2(a3, a2); ∂f/∂ψ' = −r sin(ψ' − α). The root α − s·acos(c) has
    # sin(ψ' − α) = −s sin(acos c), so ∂f/∂ψ' has the sign s: s is the assembly sign.
    s = model.fourbar.assembly
    psi_p = np.arctan2(a3, a2) - s * np.arccos(np.clip(c, -1.0, 1.0))
    return psi_p, ok


def motor_angles(model: "DeviceModel", q: object) -> np.ndarray:
    """Motor (gearhead output) angles ψ [rad] for leg angles q [rad] (DEVICE_FACTS §2).

    Parameters
    ----------
    model : DeviceModel
    q : array_like, shape (..., 4)
        Leg angles [rad].

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        ψ [rad], wrapped to (−π, π].

    Raises
    ------
    TransmissionError
        A leg angle at which the four-bar cannot close.

    Examples
    --------
    >>> import numpy as np, origami_haptics as oh
    >>> round(float(np.degrees(oh.motor_angles(oh.default_model(), np.radians([74.43] * 4))[0])), 1)
    83.2
    """
    q = as_vectors(q, "q")
    psi, _, ok = fourbar_state(model, q)
    if not np.all(ok):
        _raise_out_of_range(q, ~ok, "leg angle q")
    return psi


def leg_angles(model: "DeviceModel", psi: object) -> np.ndarray:
    """Leg angles q [rad] for motor angles ψ [rad]: the inverse of :func:`motor_angles` on the same assembly.

    Parameters
    ----------
    psi : array_like, shape (..., 4)
        Motor (gearhead output) angles [rad].

    Raises
    ------
    TransmissionError
        A motor angle at which the four-bar cannot close in the model's assembly mode.
    """
    psi = as_vectors(psi, "psi")
    fb = model.fourbar
    af, bf, cf, df = fb.leg_link, fb.coupler, fb.motor_link, fb.ground
    pp = psi - fb.motor_offset
    cp, sp = np.cos(pp), np.sin(pp)
    # The same loop closure, read as an equation in t: k + j cos t + i sin t = 0.
    k = af**2 - bf**2 + cf**2 + df**2 + 2 * cf * df * cp
    j = -2 * af * df - 2 * af * cf * cp
    i = -2 * af * cf * sp
    r = np.hypot(i, j)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = -k / r
    ok = np.abs(c) <= 1.0
    alpha = np.arctan2(i, j)
    beta = np.arccos(np.clip(c, -1.0, 1.0))
    # Of the two leg positions for this crank angle, keep the one in the model's assembly: the sign of ∂f/∂ψ'
    # there must be the assembly sign.
    cands = np.stack([alpha + beta, alpha - beta], axis=0)
    a1, a2, a3 = _terms(model, cands)
    dfdpsi = -a2 * sp + a3 * cp
    good = np.sign(dfdpsi) == fb.assembly
    # When both candidates share the sign, the one that maps back to ψ is chosen (numerically the closer).
    back = np.abs(_wrap(_motor_from_t(model, cands)[0] - pp))
    pick_second = (~good[0] & good[1]) | ((good[0] == good[1]) & (back[1] < back[0]))
    t = np.where(pick_second, cands[1], cands[0])
    ok &= good[0] | good[1]
    if not np.all(ok):
        _raise_out_of_range(psi, ~ok, "motor angle ψ")
    return _wrap(t + fb.motor_offset - fb.leg_offset)


def fourbar_state(model: "DeviceModel", q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ψ [rad], dψ/dq, closes) for leg angles q, without raising: where the four-bar cannot close, ψ and the
    rate are NaN and ``closes`` is False. For batch analyses (workspace) that report instead of raising."""
    fb = model.fourbar
    af, cf, df = fb.leg_link, fb.motor_link, fb.ground
    t = q - fb.motor_offset + fb.leg_offset
    psi_p, ok = _motor_from_t(model, t)
    st, ct = np.sin(t), np.cos(t)
    cp, sp = np.cos(psi_p), np.sin(psi_p)
    _, a2, a3 = _terms(model, t)
    dfdt = 2 * af * df * st + 2 * af * cf * st * cp - 2 * af * cf * ct * sp
    dfdpsi = -a2 * sp + a3 * cp
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = -dfdt / dfdpsi
    ok = ok & np.isfinite(rate)
    return np.where(ok, _wrap(psi_p + fb.motor_offset), np.nan), np.where(ok, rate, np.nan), ok


def motor_angle_rate(model: "DeviceModel", q: object) -> np.ndarray:
    """dψ/dq, the transmission ratio of the four-bar (dimensionless), from implicit differentiation of f.

    dψ/dq = −(∂f/∂t)/(∂f/∂ψ'); about 1.8 to 2.4 over the working range of the paper's device.
    """
    q = as_vectors(q, "q")
    _, rate, ok = fourbar_state(model, q)
    if not np.all(ok):
        _raise_out_of_range(q, ~ok, "leg angle q")
    return rate


def _wrap(a: np.ndarray) -> np.ndarray:
    """Wrap angles to (−π, π]."""
    return np.pi - np.mod(np.pi - a, 2 * np.pi)
