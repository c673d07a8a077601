"""Argument checks shared by the public functions: shapes, finiteness and physical plausibility, with messages that
name the argument, the value and the limit.

Every check raises :class:`~origami_haptics.errors.InputError`, which is a :class:`ValueError` too, so callers that
catch ``ValueError`` keep working.

The plausibility bounds catch unit slips, not workspace limits: no fingertip device of this kind has a tactor
position 0.2 m from its base or an angle beyond one turn, so such a value is millimetres (or degrees) passed where
metres (or radians) are expected, and the message says so. Whether a plausible pose is reachable is the
kinematics' business (:class:`~origami_haptics.errors.UnreachableError`).
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics.errors import InputError

__all__ = ["MAX_POSITION", "MAX_ANGLE", "as_vectors", "as_poses", "as_angles", "read_toml"]

#: Largest position coordinate [m] any device of this kind can have (the paper's device moves within ±10 mm).
MAX_POSITION = 0.2
#: Largest angle [rad] accepted anywhere: one full turn.
MAX_ANGLE = 2.0 * math.pi

# Column bounds of a pose (x, y, z, θ) [m, m, m, rad]; a NaN fails every comparison, so one test covers finiteness.
_POSE_BOUND = np.array([MAX_POSITION, MAX_POSITION, MAX_POSITION, MAX_ANGLE])
_SMALL = 64  # up to this many values a Python loop beats numpy's per-call overhead (the real-time calls)


def as_vectors(value: object, name: str, width: int = 4) -> np.ndarray:
    """``value`` as a float array of shape ``(..., width)`` with finite entries.

    Parameters
    ----------
    value : array_like
        Input of shape ``(..., width)``.
    name : str
        Argument name used in the error message.
    width : int
        Required size of the last axis.

    Returns
    -------
    numpy.ndarray, shape (..., width)
        ``value`` itself when it already is a float64 array, else a converted copy.

    Raises
    ------
    InputError
        Not numbers, wrong last axis, or a NaN / infinite entry (named with its index).
    """
    arr = _as_array(value, name, width)
    finite = all(map(math.isfinite, arr.ravel().tolist())) if arr.size <= _SMALL else bool(np.isfinite(arr).all())
    if not finite:
        _raise_not_finite(arr, name)
    return arr


def as_poses(value: object, name: str = "pose") -> np.ndarray:
    """``value`` as poses (x, y, z, θ) [m, m, m, rad] of shape ``(..., 4)``, refusing values no device can have.

    Parameters
    ----------
    value : array_like, shape (..., 4)
        Poses [m, m, m, rad].
    name : str
        Argument name used in the error message.

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        The poses as float64.

    Raises
    ------
    InputError
        Wrong shape, a non-finite entry, a position coordinate beyond ±:data:`MAX_POSITION` (0.2 m: millimetres
        passed as metres?) or θ beyond ±2π (degrees passed as radians?).
    """
    arr = _as_array(value, name, 4)
    if arr.size == 4:  # one pose, the real-time case: four comparisons (a NaN fails them too)
        x, y, z, t = arr.ravel().tolist()
        P, A = MAX_POSITION, MAX_ANGLE
        ok = -P <= x <= P and -P <= y <= P and -P <= z <= P and -A <= t <= A
    elif arr.size <= _SMALL:
        v = arr.ravel().tolist()
        ok = all(-MAX_POSITION <= x <= MAX_POSITION for x in (v[0::4] + v[1::4] + v[2::4])) and all(
            -MAX_ANGLE <= t <= MAX_ANGLE for t in v[3::4]
        )
    else:
        ok = bool((np.abs(arr) <= _POSE_BOUND).all())
    if not ok:
        _raise_pose(arr, name)
    return arr


def as_angles(
    value: object,
    name: str,
    lo: float = -MAX_ANGLE,
    hi: float = MAX_ANGLE,
    *,
    what: str = "angle",
    width: int = 4,
) -> np.ndarray:
    """``value`` as angles [rad] of shape ``(..., width)`` within [``lo``, ``hi``] (default one turn either way).

    Parameters
    ----------
    value : array_like, shape (..., width)
        Angles [rad].
    name : str
        Argument name used in the error message.
    lo, hi : float
        Smallest and largest angle accepted [rad]; ``lo`` ≥ −2π and ``hi`` ≤ 2π (a narrower range such as the
        mechanism's geometric range of a leg angle is checked here too, in the same single pass).
    what : str
        What the range is, for the message (e.g. "the range in which the four-bar can be assembled").
    width : int
        Required size of the last axis.

    Returns
    -------
    numpy.ndarray, shape (..., width)
        The angles as float64.

    Raises
    ------
    InputError
        Wrong shape, a non-finite entry, or an angle outside [``lo``, ``hi``]; beyond ±2π the message suggests
        degrees passed as radians.
    """
    arr = _as_array(value, name, width)
    if arr.size == 4:  # one leg-angle vector, the real-time case
        a, b, c, d = arr.ravel().tolist()
        ok = lo <= a <= hi and lo <= b <= hi and lo <= c <= hi and lo <= d <= hi
    elif arr.size <= _SMALL:
        v = arr.ravel().tolist()
        ok = all(lo <= a <= hi for a in v)
    else:
        ok = bool(((arr >= lo) & (arr <= hi)).all())
    if not ok:
        _raise_angle(arr, name, lo, hi, what)
    return arr


def read_toml(path: object, what: str) -> dict:
    """The TOML file at ``path`` as a dict.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    what : str
        Which kind of file, for the message ("calibration", "frames", ...).

    Returns
    -------
    dict
        The parsed document.

    Raises
    ------
    InputError
        The file cannot be read, is not UTF-8 or is not valid TOML; the message names the file.
    """
    import tomllib
    from pathlib import Path

    p = Path(path)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"cannot read {what} file {p}: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{p} is not a valid TOML file: {exc}") from None


# ---------------------------------------------------------------------------------------------------------------
# The slow paths: only run once a check has failed, to build the message.


def _as_array(value: object, name: str, width: int) -> np.ndarray:
    if type(value) is np.ndarray and value.dtype == np.float64:
        arr = value  # the common case, without a copy
    else:
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{name} must be an array of numbers with last axis {width}: {exc}") from None
    if arr.ndim == 0 or arr.shape[-1] != width:
        raise InputError(f"{name} must have shape (..., {width}), got shape {arr.shape}")
    return arr


def _where(arr: np.ndarray, bad: np.ndarray) -> tuple[int, ...]:
    return tuple(int(i) for i in np.argwhere(bad)[0])


def _raise_not_finite(arr: np.ndarray, name: str) -> None:
    idx = _where(arr, ~np.isfinite(arr))
    raise InputError(f"{name} must be finite, got {arr[idx]} at index {idx}")


def _raise_pose(arr: np.ndarray, name: str) -> None:
    if not np.isfinite(arr).all():
        _raise_not_finite(arr, name)
    idx = _where(arr, ~(np.abs(arr) <= _POSE_BOUND))
    v = float(arr[idx])
    col = idx[-1]
    if col < 3:
        axis = "xyz"[col]
        raise InputError(
            f"{name}: {axis} = {v:.6g} m at index {idx} is beyond ±{MAX_POSITION:g} m, which no fingertip device "
            f"can reach; positions are in metres (did you pass millimetres? {v:.6g} mm = {v * 1e-3:.6g} m)"
        )
    raise InputError(
        f"{name}: θ = {v:.6g} rad at index {idx} is beyond ±2π; angles are in radians (did you pass degrees? "
        f"{v:.6g}° = {math.radians(v):.6g} rad)"
    )


def _raise_angle(arr: np.ndarray, name: str, lo: float, hi: float, what: str) -> None:
    if not np.isfinite(arr).all():
        _raise_not_finite(arr, name)
    idx = _where(arr, ~((arr >= lo) & (arr <= hi)))
    v = float(arr[idx])
    where = f"{name}[{', '.join(map(str, idx))}]"
    if abs(v) > MAX_ANGLE:
        raise InputError(
            f"{where} = {v:.6g} rad is beyond ±2π; angles are in radians (did you pass degrees? "
            f"{v:.6g}° = {math.radians(v):.6g} rad)"
        )
    raise InputError(
        f"{where} = {v:.6g} rad ({math.degrees(v):.4g}°) is outside {what}, "
        f"[{lo:.6g}, {hi:.6g}] rad ([{math.degrees(lo):.4g}°, {math.degrees(hi):.4g}°])"
    )
