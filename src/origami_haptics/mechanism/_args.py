"""The argument checks of the mechanism's public functions, and the batch reshaping they share.

Public functions check what a caller passes (shape, finiteness, unit slips, the leg-angle range) once, here;
private helpers and kernels then work on checked, flattened arrays and never re-check or re-solve.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from origami_haptics._util.checks import as_angles, as_poses
from origami_haptics.mechanism.compiled import compiled

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["poses", "leg_angles", "motor_angles", "flat", "LEG_RANGE_TEXT"]

LEG_RANGE_TEXT = "the mechanism's geometric range of a leg angle (where its four-bar can be assembled)"


def poses(value: object, name: str = "pose") -> np.ndarray:
    """Checked poses (see :func:`~origami_haptics._util.checks.as_poses`).

    Parameters
    ----------
    value : array_like, shape (..., 4)
        (x, y, z, θ) [m, m, m, rad].
    name : str
        Argument name for the message.

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        The poses as float64 [m, m, m, rad].
    """
    return as_poses(value, name)


def leg_angles(model: "DeviceModel", value: object, name: str = "q") -> np.ndarray:
    """Checked leg angles: within the model's geometric leg range (where the four-bar closes), so within ±2π.

    Parameters
    ----------
    model : DeviceModel
        The device (its compiled form holds the range).
    value : array_like, shape (..., 4)
        Leg angles [rad].
    name : str
        Argument name for the message.

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        The leg angles as float64 [rad].
    """
    lo, hi = compiled(model).leg_range
    return as_angles(value, name, lo, hi, what=LEG_RANGE_TEXT)


def motor_angles(value: object, name: str = "psi") -> np.ndarray:
    """Checked motor angles: within ±2π (the four-bar then says whether it closes).

    Parameters
    ----------
    value : array_like, shape (..., 4)
        Motor (gearhead output) angles [rad].
    name : str
        Argument name for the message.

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        The angles as float64 [rad].
    """
    return as_angles(value, name)


def flat(x: np.ndarray) -> np.ndarray:
    """``x`` in the layout the kernels take.

    Parameters
    ----------
    x : numpy.ndarray, shape (..., 4)
        Poses or leg angles.

    Returns
    -------
    numpy.ndarray, shape (n, 4)
        C-contiguous float64 (a view when ``x`` already is).
    """
    return np.ascontiguousarray(x.reshape(-1, 4), dtype=float)
