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
    """Checked poses (x, y, z, θ) [m, m, m, rad], shape (..., 4) (see :func:`~origami_haptics._util.checks.as_poses`)."""
    return as_poses(value, name)


def leg_angles(model: "DeviceModel", value: object, name: str = "q") -> np.ndarray:
    """Checked leg angles [rad], shape (..., 4): within the model's geometric leg range (and so within ±2π)."""
    lo, hi = compiled(model).leg_range
    return as_angles(value, name, lo, hi, what=LEG_RANGE_TEXT)


def motor_angles(value: object, name: str = "psi") -> np.ndarray:
    """Checked motor angles [rad], shape (..., 4): within ±2π (the four-bar then says whether it closes)."""
    return as_angles(value, name)


def flat(x: np.ndarray) -> np.ndarray:
    """``x`` as a C-contiguous float (n, 4) array, the layout the kernels take."""
    return np.ascontiguousarray(x.reshape(-1, 4), dtype=float)
