"""Rotations, one owner: unit quaternions (w, x, y, z), rotation matrices and rotation vectors.

The package writes quaternions scalar-first (w, x, y, z), as trackers, viser and the bridge's schema do; scipy's
:class:`~scipy.spatial.transform.Rotation` writes them scalar-last. Conversions that are not on a real-time path go
through scipy (:func:`matrix_to_quat`, array inputs of :func:`quat_to_matrix`). Three small conversions run once or
more per 1900 Hz tick (the fingertip's rotation, a kinematic object's extrapolated pose), where one scipy call costs
40–190 µs of the 526 µs period (measured on the project's VM: ``Rotation.from_quat(q).as_matrix()`` 40 µs,
``Rotation.from_matrix(R).as_quat()`` 186 µs): those are written out here in plain floats, and the tests check them
against scipy over random rotations. The compiled rigid-body kernel keeps its own in-kernel copy of
:func:`quat_to_matrix` (compiled code cannot call Python); a test holds it equal to this one.
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics.errors import InputError

__all__ = ["quat_to_matrix", "matrix_rows", "matrix_to_quat", "quat_multiply", "quat_conjugate", "quat_from_rotvec",
           "rotvec_from_quat", "qmul", "qexp", "qlog", "unit_rows"]


def _unit(q: np.ndarray, what: str = "quaternion") -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (4,):
        raise InputError(f"{what} must have 4 components (w, x, y, z) on its last axis, got shape {q.shape}")
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if not np.all(np.isfinite(n)) or np.any(n < 1e-9):
        raise InputError(f"{what} must be finite and non-zero (norm ≥ 1e-9), got norm {np.min(n):g}")
    return q / n


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of quaternions (w, x, y, z), normalised first.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternions w, x, y, z (dimensionless, any non-zero norm).

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        Rotation matrices (dimensionless).

    Raises
    ------
    InputError
        If the last axis is not 4 long, or a quaternion is zero or not finite.
    """
    q = np.asarray(q, dtype=float)
    if q.shape == (4,):  # the per-tick case: plain floats beat numpy's per-call overhead tenfold
        r = matrix_rows(*q.tolist())
        return np.array([r[0:3], r[3:6], r[6:9]])
    from scipy.spatial.transform import Rotation

    u = _unit(q)
    flat = u.reshape(-1, 4)[:, [1, 2, 3, 0]]
    return Rotation.from_quat(flat).as_matrix().reshape(*u.shape[:-1], 3, 3)


def matrix_rows(w: float, x: float, y: float, z: float) -> list:
    """The rotation matrix of the quaternion (w, x, y, z), normalised first, as nine plain floats row by row (the
    real-time form, the one formula :func:`quat_to_matrix` uses for one quaternion).

    Parameters
    ----------
    w, x, y, z : float
        The quaternion (dimensionless, any non-zero norm).

    Returns
    -------
    list of float
        R00, R01, R02, R10, ..., R22 (dimensionless).

    Raises
    ------
    InputError
        If the quaternion is zero (norm < 1e-9) or not finite.
    """
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n >= 1e-9 or not math.isfinite(n):
        raise InputError(f"quaternion must be finite and non-zero (norm ≥ 1e-9), got {[w, x, y, z]}")
    return list(unit_rows(w / n, x / n, y / n, z / n))


def unit_rows(w: float, x: float, y: float, z: float) -> tuple:
    """The rotation matrix of a unit quaternion, nine floats row by row, unchecked (the formula of
    :func:`matrix_rows`; the compiled object tracks call it too, so it is plain arithmetic numba can compile).

    Parameters
    ----------
    w, x, y, z : float
        A unit quaternion (dimensionless).

    Returns
    -------
    tuple of float
        R00, R01, R02, R10, ..., R22 (dimensionless).
    """
    return (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y))


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z) of rotation matrices, w ≥ 0.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices (dimensionless; scipy projects a slightly non-orthonormal one onto the nearest rotation).

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Quaternions w, x, y, z (dimensionless), with w ≥ 0.

    Raises
    ------
    InputError
        If the last two axes are not 3 × 3 or an entry is not finite.
    """
    from scipy.spatial.transform import Rotation

    R = np.asarray(R, dtype=float)
    if R.shape[-2:] != (3, 3) or not np.all(np.isfinite(R)):
        raise InputError(f"rotation matrices must be finite (..., 3, 3), got shape {R.shape}")
    q = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat()[:, [3, 0, 1, 2]]
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)  # one of ±q: the one with w ≥ 0
    return q.reshape(*R.shape[:-2], 4)


def qmul(a: tuple, b: tuple) -> tuple:
    """Hamilton product a ⊗ b of two quaternions given as 4-tuples of floats (the real-time form).

    Parameters
    ----------
    a, b : tuple of float
        Quaternions (w, x, y, z).

    Returns
    -------
    tuple of float
        a ⊗ b: rotation b, then a.
    """
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def qexp(rx: float, ry: float, rz: float) -> tuple:
    """Unit quaternion of the rotation vector (rx, ry, rz) as a 4-tuple of floats (the real-time form).

    Parameters
    ----------
    rx, ry, rz : float
        Rotation vector, axis × angle [rad].

    Returns
    -------
    tuple of float
        (w, x, y, z) = (cos(a/2), sin(a/2) r/a); below 1e-12 rad the first-order form, renormalised.
    """
    a = math.sqrt(rx * rx + ry * ry + rz * rz)
    if a < 1e-12:
        n = math.sqrt(1.0 + 0.25 * a * a)
        return (1.0 / n, 0.5 * rx / n, 0.5 * ry / n, 0.5 * rz / n)
    k = math.sin(0.5 * a) / a
    return (math.cos(0.5 * a), k * rx, k * ry, k * rz)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b of two quaternions (w, x, y, z): rotation b, then a.

    Parameters
    ----------
    a, b : array_like, shape (4,)
        Quaternions w, x, y, z (dimensionless).

    Returns
    -------
    numpy.ndarray, shape (4,)
        a ⊗ b (dimensionless).
    """
    return np.array(qmul(tuple(map(float, a)), tuple(map(float, b))))


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate (w, −x, −y, −z): the inverse rotation of a unit quaternion.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternions w, x, y, z (dimensionless).

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        The conjugates (dimensionless).
    """
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_from_rotvec(r: np.ndarray) -> np.ndarray:
    """The unit quaternion of a rotation vector.

    Parameters
    ----------
    r : array_like, shape (3,)
        Axis × angle [rad].

    Returns
    -------
    numpy.ndarray, shape (4,)
        (w, x, y, z), dimensionless.
    """
    return np.array(qexp(float(r[0]), float(r[1]), float(r[2])))


def rotvec_from_quat(q: np.ndarray) -> np.ndarray:
    """The rotation vector of a unit quaternion, the shorter way round.

    Parameters
    ----------
    q : array_like, shape (4,)
        (w, x, y, z), dimensionless.

    Returns
    -------
    numpy.ndarray, shape (3,)
        Axis × angle [rad], angle in [0, π].
    """
    return np.array(qlog(float(q[0]), float(q[1]), float(q[2]), float(q[3])))


def qlog(w: float, x: float, y: float, z: float) -> tuple:
    """The rotation vector of the unit quaternion (w, x, y, z), the shorter way round, as a 3-tuple of floats (the
    real-time form of :func:`rotvec_from_quat`; plain arithmetic, so the compiled object tracks call it too).

    Parameters
    ----------
    w, x, y, z : float
        A unit quaternion (dimensionless).

    Returns
    -------
    tuple of float
        Axis × angle [rad], angle in [0, π]; below a vector part of 1e-12 the first-order form 2 (x, y, z).
    """
    if w < 0:  # q and −q are one rotation; w ≥ 0 is the one with angle ≤ π
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return (2.0 * x, 2.0 * y, 2.0 * z)
    k = 2.0 * math.atan2(s, w) / s
    return (k * x, k * y, k * z)
