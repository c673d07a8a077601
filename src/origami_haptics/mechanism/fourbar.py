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

from origami_haptics._util.checks import MAX_ANGLE, as_angles
from origami_haptics.mechanism import _args
from origami_haptics.mechanism import _fourbar_kernels as FB
from origami_haptics.mechanism._core import fourbar_raw, raise_fourbar_open
from origami_haptics.mechanism.compiled import compiled

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["motor_angles", "leg_angles", "motor_angle_rate", "fourbar_state"]


def fourbar_state(model: "DeviceModel", q: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ψ, dψ/dq and whether the four-bar closes, for leg angles q, without raising where it does not close.

    For batch analyses (workspace) that report instead of raising.

    Parameters
    ----------
    model : DeviceModel
        The device.
    q : array_like, any shape
        Leg angles [rad], within ±2π (NaN allowed: reported as not closing).

    Returns
    -------
    psi : numpy.ndarray
        Motor angles [rad] (NaN where the four-bar cannot close).
    rate : numpy.ndarray
        dψ/dq (dimensionless; NaN there too).
    closes : numpy.ndarray of bool
        False where the four-bar cannot be assembled.
    """
    q = np.asarray(q, dtype=float)
    # NaN passes (a leg that IK could not place: reported as not closing); beyond a turn is a unit slip.
    if np.any(np.abs(q) > MAX_ANGLE):
        as_angles(q[np.abs(q) > MAX_ANGLE].reshape(-1, 1), "q", width=1)  # raises, naming value and unit slip
    return fourbar_raw(model, q)


def motor_angles(model: "DeviceModel", q: object) -> np.ndarray:
    """Motor (gearhead output) angles ψ for leg angles q (docs/device-facts.md §2).

    Parameters
    ----------
    model : DeviceModel
        The device.
    q : array_like, shape (..., 4)
        Leg angles [rad].

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        ψ [rad], wrapped to (−π, π].

    Raises
    ------
    InputError
        Bad shape, non-finite, or beyond ±2π (degrees passed as radians?).
    TransmissionError
        A leg angle at which the four-bar cannot close.

    Examples
    --------
    >>> import numpy as np, origami_haptics as oh
    >>> round(float(np.degrees(oh.motor_angles(oh.default_model(), np.radians([74.43] * 4))[0])), 1)
    83.2
    """
    q = as_angles(q, "q")
    psi, _, ok = fourbar_raw(model, q)
    if not ok.all():
        raise_fourbar_open(q, ~ok, "leg angle q")
    return psi


def leg_angles(model: "DeviceModel", psi: object) -> np.ndarray:
    """Leg angles q for motor angles ψ: the inverse of :func:`motor_angles` on the same assembly.

    Parameters
    ----------
    model : DeviceModel
        The device.
    psi : array_like, shape (..., 4)
        Motor (gearhead output) angles [rad].

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Leg angles q [rad], within the mechanism's geometric leg range.

    Raises
    ------
    InputError
        Bad shape, non-finite, or beyond ±2π (degrees passed as radians?).
    TransmissionError
        A motor angle at which the four-bar cannot close in the model's assembly mode.
    """
    psi = _args.motor_angles(psi)
    flat = np.ascontiguousarray(psi.ravel())
    q, ok = np.empty(flat.size), np.empty(flat.size, dtype=bool)
    FB.fb_leg_into(compiled(model).fourbar, flat, q, ok)
    q, ok = q.reshape(psi.shape), ok.reshape(psi.shape)
    if not ok.all():
        raise_fourbar_open(psi, ~ok, "motor angle ψ")
    return q


def motor_angle_rate(model: "DeviceModel", q: object) -> np.ndarray:
    """dψ/dq, the transmission ratio of the four-bar, by implicit differentiation of the loop closure.

    About 1.7 to 2.6 over 40°..85° for the paper's device, rising to 4.8 at the 27° limit (docs/device-facts.md §2,
    ``fb.ratio``).

    Parameters
    ----------
    model : DeviceModel
        The device.
    q : array_like, shape (..., 4)
        Leg angles [rad].

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        dψ/dq [rad/rad].

    Raises
    ------
    InputError
        Bad shape, non-finite, or beyond ±2π.
    TransmissionError
        A leg angle at which the four-bar cannot close.
    """
    q = as_angles(q, "q")
    _, rate, ok = fourbar_raw(model, q)
    if not ok.all():
        raise_fourbar_open(q, ~ok, "leg angle q")
    return rate
