"""The command line's units (mm, degrees) in its errors: a pose typed at the command line is checked in the units
the user typed, before it is converted to SI for the library, so the message speaks mm and degrees (the library's
own checks, for API users, speak m and rad). Values that look like metres get a hint. Only the standard library is
imported at import time (``ohd --help`` stays fast)."""

from __future__ import annotations

import contextlib
import math
from typing import TYPE_CHECKING, Iterator, Sequence

from origami_haptics.errors import OrigamiHapticsError

if TYPE_CHECKING:
    import numpy as np

__all__ = ["pose_problem", "angles_problem", "metres_hint", "metre_hint"]

_MM = 1e3

#: A tactor position on the command line below this [mm] in every axis looks like metres: the fingertip sits
#: tens of millimetres below the base plate, so no pose of such a device has |x|, |y| and |z| all under 1 mm.
_METRES_LIKE_MM = 1.0


def pose_problem(values: Sequence[float]) -> str:
    """Why a pose typed at the command line (x, y, z [mm], θ [degrees]) cannot be one, in those units; "" if it
    passes the library's plausibility bounds (the bounds are the library's, converted: one owner).

    Parameters
    ----------
    values : sequence of 4 float
        x, y, z [mm], θ [degrees], as typed.

    Returns
    -------
    str
        The problem, naming the value and the limit in mm or degrees, or "".
    """
    from origami_haptics._util.checks import MAX_ANGLE, MAX_POSITION

    lim_mm, lim_deg = MAX_POSITION * _MM, math.degrees(MAX_ANGLE)
    for axis, v in zip("xyz", values[:3]):
        if not math.isfinite(v):
            return f"{axis} = {v} mm is not a finite number"
        if abs(v) > lim_mm:
            return (f"{axis} = {v:g} mm is beyond ±{lim_mm:g} mm, which no fingertip device can reach (positions are in "
                    "millimetres here)")
    th = values[3]
    if not math.isfinite(th):
        return f"θ = {th} degrees is not a finite number"
    if abs(th) > lim_deg:
        return f"θ = {th:g}° is beyond ±{lim_deg:g}° (angles are in degrees here)"
    return ""


def angles_problem(values: Sequence[float], names: str = "q") -> str:
    """Why angles typed in degrees cannot be angles (beyond ±360°, the library's bound converted), in degrees; "".

    Parameters
    ----------
    values : sequence of float
        The angles [degrees], as typed.
    names : str
        Their name, numbered from 1 in the message (``q1``, ``q2``, ...).

    Returns
    -------
    str
        The problem, or "".
    """
    from origami_haptics._util.checks import MAX_ANGLE

    lim = math.degrees(MAX_ANGLE)
    for k, v in enumerate(values):
        if not abs(v) <= lim:
            return f"{names}{k + 1} = {v:g}° is beyond ±{lim:g}° (angles are in degrees here)"
    return ""


def metres_hint(values: Sequence[float] | None) -> str:
    """A hint when a typed pose's position looks like metres (every |x|, |y|, |z| under 1 mm, not all zero); "".

    Parameters
    ----------
    values : sequence of float or None
        x, y, z [mm] (and θ [degrees], unused), as typed.

    Returns
    -------
    str
        "did you pass metres? …" with the pose in millimetres, or "".
    """
    if not values:
        return ""
    xyz = [float(v) for v in values[:3]]
    if not (0.0 < max(abs(v) for v in xyz) < _METRES_LIKE_MM):
        return ""
    as_mm = " ".join(f"{v * _MM:g}" for v in xyz)
    return f"did you pass metres? the command line takes millimetres: {as_mm} (mm)"


@contextlib.contextmanager
def metre_hint(values: Sequence[float] | None) -> Iterator[None]:
    """Around a library call on a typed pose: an error it raises gets :func:`metres_hint` appended, when the pose
    looks like metres (as an :class:`OrigamiHapticsError`; otherwise the error passes unchanged).

    Parameters
    ----------
    values : sequence of float or None
        The pose as typed (x, y, z [mm], θ [degrees]), or None (no hint).
    """
    try:
        yield
    except (OrigamiHapticsError, ValueError) as exc:
        hint = metres_hint(values)
        if not hint:
            raise
        raise OrigamiHapticsError(f"{exc}; {hint}") from None


def _pose_si(x: float, y: float, z: float, th: float) -> "np.ndarray":
    """A pose typed at the command line (mm, mm, mm, degrees) in SI (m, rad), checked in the typed units."""
    import numpy as np

    why = pose_problem((x, y, z, th))
    if why:
        raise OrigamiHapticsError(f"pose: {why}")
    return np.array([x / _MM, y / _MM, z / _MM, math.radians(th)])


def _pose_paper(p: "np.ndarray") -> list[float]:
    """A pose in SI (m, rad) in the command line's units (mm, degrees)."""
    import numpy as np

    return [float(p[0] * _MM), float(p[1] * _MM), float(p[2] * _MM), float(np.degrees(p[3]))]
