"""Four-bar transmission between the gearhead output (motor angle ψ) and the leg (angle q), docs/device-facts.md §2.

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

from origami_haptics.mechanism.compiled import compiled
from origami_haptics.mechanism import _kernels as K
from origami_haptics._util.checks import as_vectors
from origami_haptics.errors import TransmissionError

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["motor_angles", "leg_angles", "motor_angle_rate", "fourbar_state"]


def _raise_out_of_range(values: np.ndarray, bad: np.ndarray, what: str) -> None:
    idx = tuple(int(i) for i in np.argwhere(bad)[0])
    leg = idx[-1] + 1 if values.ndim >= 1 else 1
    raise TransmissionError(
        f"four-bar cannot be assembled at {what} = {np.degrees(values[idx]):.4g}° (leg {leg}, index {idx})"
    )


def fourbar_state(model: "DeviceModel", q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ψ [rad], dψ/dq, closes) for leg angles q, without raising: where the four-bar cannot close, ψ and the
    rate are NaN and ``closes`` is False. For batch analyses (workspace) that report instead of raising."""
    q = np.asarray(q, dtype=float)
    flat = np.ascontiguousarray(q.ravel())
    psi, rate, ok = np.empty(flat.size), np.empty(flat.size), np.empty(flat.size, dtype=bool)
    K.fb_motor_into(compiled(model).fourbar, flat, psi, rate, ok)
    return psi.reshape(q.shape), rate.reshape(q.shape), ok.reshape(q.shape)


def motor_angles(model: "DeviceModel", q: object) -> np.ndarray:
    """Motor (gearhead output) angles ψ [rad] for leg angles q [rad] (docs/device-facts.md §2).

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
    flat = np.ascontiguousarray(psi.ravel())
    q, ok = np.empty(flat.size), np.empty(flat.size, dtype=bool)
    K.fb_leg_into(compiled(model).fourbar, flat, q, ok)
    q, ok = q.reshape(psi.shape), ok.reshape(psi.shape)
    if not np.all(ok):
        _raise_out_of_range(psi, ~ok, "motor angle ψ")
    return q


def motor_angle_rate(model: "DeviceModel", q: object) -> np.ndarray:
    """dψ/dq, the transmission ratio of the four-bar (dimensionless), from implicit differentiation of the loop
    closure; about 1.7 to 2.6 over 40°..85° for the paper's device."""
    q = as_vectors(q, "q")
    _, rate, ok = fourbar_state(model, q)
    if not np.all(ok):
        _raise_out_of_range(q, ~ok, "leg angle q")
    return rate
