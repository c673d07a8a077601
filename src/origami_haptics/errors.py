"""Every exception class of the package, in one module.

Every error the package raises on purpose derives from :class:`OrigamiHapticsError`, so a caller can catch all of
them at once. Errors about bad arguments also derive from :class:`ValueError` (the Python convention for "the value
you passed is wrong"): :class:`InputError` for a malformed or implausible argument (wrong shape, NaN, a unit slip),
the others for values that are well-formed but impossible for the device (an unreachable pose, a model that breaks a
rule). Errors of the hardware and its state derive from :class:`RuntimeError`, file errors from :class:`OSError`.

The classes are re-exported by the modules that raise them (``device.calibration``, ``device.s826`` ...), so either
import works.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

__all__ = [
    "StudyStopped",
    "OrigamiHapticsError",
    "ClusterError",
    "ModelError",
    "UnreachableError",
    "TransmissionError",
    "ForwardKinematicsError",
    "CalibrationError",
    "HomingError",
    "DeviceStateError",
    "DaqError",
    "TrackerError",
    "VendorLibraryError",
    "LogError",
    "InputError",
    "TableError",
    "WatchdogError",
    "format_pose",
    "ViewError",
    "BridgeProtocolError",
    "StudyFileError",
    "BridgeClientError",
    "PanelRequestError",
]


class OrigamiHapticsError(Exception):
    """Base class of every error raised by origami_haptics."""


class ModelError(OrigamiHapticsError, ValueError):
    """A device model (or its TOML file) breaks a validation rule.

    The message names the field, the value and the rule.
    """


def format_pose(pose: np.ndarray) -> str:
    """Format a pose in the paper's units (mm, degrees) for messages.

    Parameters
    ----------
    pose : array_like, shape (4,)
        (x, y, z, θ) [m, m, m, rad].

    Returns
    -------
    str
        For example ``"(x=0 mm, y=0 mm, z=-21 mm, θ=0°)"``.
    """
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


class CalibrationError(OrigamiHapticsError, ValueError):
    """A calibration file that is malformed or belongs to another device or model."""


class HomingError(OrigamiHapticsError, RuntimeError):
    """Homing refused: the device moved while the encoder zero was being taken."""


class DeviceStateError(OrigamiHapticsError, RuntimeError):
    """A call in the wrong state (e.g. a command before ``enable``)."""


class DaqError(OrigamiHapticsError, RuntimeError):
    """A DAQ board's API call returned an error code (the message names the code from the driver's own table).

    Each driver registers its table of codes in :attr:`code_tables` under the prefix of its functions' names
    (:mod:`device.s826` registers ``"S826_"``), so this class knows no board.

    Parameters
    ----------
    function : str
        The API function called.
    args : tuple
        Its arguments, for the message.
    code : int
        The code it returned (see the driver's table in :attr:`code_tables`).
    detail : str, optional
        A message to use instead of the one built from the code.

    Attributes
    ----------
    function : str
    code : int
    """

    #: function-name prefix → {code: (name, meaning)}, filled by the drivers
    code_tables: dict = {}

    def __init__(self, function: str, args: tuple, code: int, *, detail: str | None = None) -> None:
        self.function = function
        self.code = code
        table = next((t for prefix, t in self.code_tables.items() if function.startswith(prefix)), {})
        name, meaning = table.get(code, ("unknown error", "not in the driver's table of codes"))
        super().__init__(detail or f"{function}{tuple(args)} returned {code} ({name}: {meaning})")


class TrackerError(OrigamiHapticsError, RuntimeError):
    """A tracker failed to open or configure (an error code from its library, or a bad file)."""


class VendorLibraryError(OrigamiHapticsError, OSError):
    """The vendor's C library is missing, cannot be loaded, or lacks a function the driver needs."""


class LogError(OrigamiHapticsError, OSError):
    """The log folder cannot be created or written."""


class InputError(OrigamiHapticsError, ValueError):
    """A malformed or implausible argument: wrong shape or type, NaN or infinity, or a value no device of this kind
    can have (a unit slip such as millimetres for metres or degrees for radians).

    The message names the argument, the value and the limit, and suggests the unit slip where one is likely.
    """


class TableError(OrigamiHapticsError, ValueError):
    """A CSV file that cannot be read as the table asked for; the message names the file, the row and the column."""


class WatchdogError(OrigamiHapticsError, RuntimeError):
    """The hardware watchdog tripped (or could not be armed / disarmed safely): the outputs are in safe mode."""


class ViewError(OrigamiHapticsError, RuntimeError):
    """The live view could not start or serve (port, browser library, view process)."""


class BridgeProtocolError(OrigamiHapticsError, ValueError):
    """A bridge message that breaks the schema (docs/bridge-schema.json): malformed, truncated, of an unknown
    version or type, oversized, or with a bad value. ``code`` is the machine-readable reason sent back in the
    error reply (one of ``origami_haptics.bridge.schema.ErrorCode``)."""

    def __init__(self, code: str, message: str) -> None:
        self.code = str(code)
        super().__init__(message)


class PanelRequestError(OrigamiHapticsError):
    """A request to the live view's participant or experimenter page that is refused (bad token, bad JSON, a body
    too large, an answer to a trial not being asked). ``status`` is the HTTP status sent back with the message."""

    def __init__(self, status: int, message: str) -> None:
        self.status = int(status)
        super().__init__(message)


class BridgeClientError(OrigamiHapticsError, RuntimeError):
    """A bridge client could not connect, was refused (wrong version or token), got no answer in time, or found the
    connection closed."""


class StudyFileError(OrigamiHapticsError, ValueError):
    """A user-study file (``ohd study``, docs/study.md) that breaks its schema, asks for more force or torque than
    the device (or the participant's limit) allows, or does not match the data folder it resumes; the message names
    the file, the key, the value and the rule."""


class ClusterError(OrigamiHapticsError, RuntimeError):
    """The Dask scheduler of a design run was lost or could not be reached (what finished is stored)."""


class StudyStopped(OrigamiHapticsError, RuntimeError):
    """The session stopped before its end (stop button, a lapsed heartbeat, a limit, a fault); force is zero. The
    trials done are saved: ``ohd study run`` with the same participant resumes at the next trial."""
