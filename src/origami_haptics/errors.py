"""Exceptions of the package.

Every error the package raises on purpose derives from :class:`OrigamiHapticsError`, so a caller can catch all of
them at once. Errors about bad arguments also derive from :class:`ValueError`, the Python convention for "the value
you passed is wrong".
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

__all__ = [
    "OrigamiHapticsError",
    "ModelError",
    "UnreachableError",
    "TransmissionError",
    "ForwardKinematicsError",
    "format_pose",
]


class OrigamiHapticsError(Exception):
    """Base class of every error raised by origami_haptics."""


class ModelError(OrigamiHapticsError, ValueError):
    """A device model (or its TOML file) breaks a validation rule.

    The message names the field, the value and the rule.
    """


def format_pose(pose: np.ndarray) -> str:
    """Format a pose (x, y, z, θ) [m, rad] in the paper's units (mm, degrees) for messages."""
    import numpy as np  # here, not at import: the command line loads this module without numpy

    x, y, z, th = (float(v) for v in np.asarray(pose, dtype=float).reshape(4))
    return f"(x={x * 1e3:.4g} mm, y={y * 1e3:.4g} mm, z={z * 1e3:.4g} mm, θ={math.degrees(th):.4g}°)"


class UnreachableError(OrigamiHapticsError, ValueError):
    """A pose that the device cannot reach.

    Attributes
    ----------
    pose : numpy.ndarray
        The offending pose (x, y, z, θ) [m, rad].
    leg : int or None
        The first leg (1-based, as in the paper) that cannot reach it; None when no single leg is at fault (the
        pose lies beyond the parallel singularity).
    reason : str
        Why: the leg's discriminant is negative (geometrically out of reach) or its angle is outside the limits.
    index : tuple of int
        Index of the pose in the caller's batch (empty for a single pose).
    """

    def __init__(self, pose: np.ndarray, leg: int | None, reason: str, index: tuple[int, ...] = ()) -> None:
        import numpy as np

        self.pose = np.asarray(pose, dtype=float).copy()
        self.leg = None if leg is None else int(leg)
        self.reason = reason
        self.index = tuple(int(i) for i in index)
        where = f" (batch index {self.index})" if self.index else ""
        who = "the mechanism" if self.leg is None else f"leg {self.leg}"
        super().__init__(f"pose {format_pose(self.pose)}{where} is unreachable: {who} {reason}")


class TransmissionError(OrigamiHapticsError, ValueError):
    """A leg or motor angle outside the range in which the four-bar transmission can be assembled."""


class ForwardKinematicsError(OrigamiHapticsError, ValueError):
    """Leg angles for which no pose in the requested assembly mode exists."""


class DeviceStateError(OrigamiHapticsError, RuntimeError):
    """A call in the wrong state of the device's lifecycle (e.g. a command before ``enable``)."""


class HomingError(OrigamiHapticsError, RuntimeError):
    """Homing refused: the device moved while the encoder zero was being taken."""


class WatchdogError(OrigamiHapticsError, RuntimeError):
    """The hardware watchdog tripped (or could not be armed / disarmed safely): the outputs are in safe mode."""


class BridgeProtocolError(OrigamiHapticsError, ValueError):
    """A bridge message that breaks the schema (docs/bridge-schema.json): malformed, truncated, of an unknown
    version or type, oversized, or with a bad value. ``code`` is the machine-readable reason sent back in the
    error reply (one of ``origami_haptics.bridge.schema.ErrorCode``)."""

    def __init__(self, code: str, message: str) -> None:
        self.code = str(code)
        super().__init__(message)
