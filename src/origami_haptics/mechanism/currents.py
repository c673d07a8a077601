"""Motor currents for a wrench, flagged against the amplifier's current limit.

:func:`~origami_haptics.mechanism.statics.motor_currents` returns a plain array (the real-time paths need no more);
:func:`current_demand` is its checked variant for callers that must not miss a current the amplifier cannot give:
``motor_currents(m, pose, [0, 0, 100, 0])`` asks for several ampere where the amplifier delivers 0.1 A, and the
result says so (``saturated``) instead of returning numbers the device will never produce.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics.mechanism.statics import PowerFlow, motor_currents

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["CurrentDemand", "current_demand"]


@dataclass(frozen=True)
class CurrentDemand:
    """The motor currents a wrench needs, and whether the amplifier can supply them.

    Attributes
    ----------
    currents : numpy.ndarray, shape (..., 4)
        Motor currents [A] that would hold the wrench (not clipped).
    limit : float
        The amplifier's current limit [A] (``model.amplifier.current_limit``).
    saturated : numpy.ndarray of bool, shape (..., 4)
        True for each leg whose |current| exceeds ``limit``: the amplifier clips it and the wrench is not produced.
    """

    currents: np.ndarray
    limit: float
    saturated: np.ndarray

    @property
    def any_saturated(self) -> bool:
        """True if any leg of any pose exceeds the limit."""
        return bool(np.any(self.saturated))

    @property
    def utilisation(self) -> np.ndarray:
        """max over legs of |current| / limit, shape (...): above 1 where the wrench cannot be produced."""
        return np.max(np.abs(self.currents), axis=-1) / self.limit

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form.

        Returns
        -------
        dict
            ``currents_A`` (lists), ``limit_A``, ``saturated`` (lists of bool) and ``any_saturated``.
        """
        return {
            "currents_A": np.asarray(self.currents).tolist(),
            "limit_A": float(self.limit),
            "saturated": np.asarray(self.saturated).tolist(),
            "any_saturated": self.any_saturated,
        }


def current_demand(
    model: "DeviceModel",
    pose: object,
    wrench: object,
    *,
    power_flow: PowerFlow = "motoring",
    q: object | None = None,
) -> CurrentDemand:
    """Motor currents that hold ``wrench`` at ``pose``, with the legs beyond the amplifier limit flagged.

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : array_like, shape (..., 4)
        (x, y, z, θ) [m, m, m, rad].
    wrench : array_like, shape (..., 4)
        (Fx, Fy, Fz, Mz) on the finger [N, N, N, N·m].
    power_flow : {"motoring", "backdriving"}
        Gearhead efficiency convention (see :mod:`origami_haptics.mechanism.statics`).
    q : array_like, shape (..., 4), optional
        Leg angles at ``pose`` [rad] if known.

    Returns
    -------
    CurrentDemand
        The currents [A] (as :func:`~origami_haptics.mechanism.statics.motor_currents` gives them), the limit [A]
        and a per-leg ``saturated`` flag.

    Examples
    --------
    >>> import origami_haptics as oh
    >>> m = oh.default_model()
    >>> oh.current_demand(m, m.limits.neutral_pose, [0.0, 0.0, 100.0, 0.0]).any_saturated
    True
    """
    i = motor_currents(model, pose, wrench, power_flow=power_flow, q=q)
    limit = float(model.amplifier.current_limit)
    return CurrentDemand(currents=i, limit=limit, saturated=np.abs(i) > limit)
