"""The unchecked helpers of the mechanism: kernels called on arrays the public functions have already checked.

Internal code passes what it already knows (the leg angles q of a pose, its Jacobian J) from one helper to the
next instead of calling public functions, which would check the arguments again and re-solve the IK
(issue 11: ``motor_currents`` used to compute 3 Jacobians, 1 IK and 6 argument checks per call).
Private to the ``mechanism`` subpackage.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from origami_haptics.mechanism import _fk_kernels as FK
from origami_haptics.mechanism import _fourbar_kernels as FB
from origami_haptics.mechanism import _ik_kernels as IK
from origami_haptics.mechanism import _jacobian_kernels as JK
from origami_haptics.mechanism import _realtime_kernels as RT
from origami_haptics.mechanism import _args
from origami_haptics.mechanism._args import flat
from origami_haptics.mechanism._status import IKSolution
from origami_haptics.errors import ForwardKinematicsError, TransmissionError
from origami_haptics.mechanism.compiled import compiled

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = [
    "ik_raw",
    "ik_q",
    "pose_q",
    "jacobian_raw",
    "jacobian_rate_raw",
    "system_raw",
    "fourbar_raw",
    "raise_fourbar_open",
    "fk_pick",
    "wrap",
]


def ik_raw(model: "DeviceModel", pose: np.ndarray, limits: bool, mode: bool) -> tuple[np.ndarray, np.ndarray, int]:
    """IK of checked poses, with a status per leg.

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : numpy.ndarray, shape (..., 4)
        Checked poses [m, m, m, rad].
    limits, mode : bool
        Check the leg-angle limits, and the assembly mode.

    Returns
    -------
    q : numpy.ndarray, shape (..., 4)
        Leg angles [rad] (NaN where out of reach).
    status : numpy.ndarray of int8, shape (..., 4)
        :class:`~origami_haptics.mechanism.ik.LegStatus` codes.
    bad : int
        Number of poses not reachable.
    """
    c = compiled(model)
    fp = flat(pose)
    q = np.empty(fp.shape)
    status = np.empty(fp.shape, dtype=np.int8)
    bad = IK.ik_into(c.geometry, fp, c.ik_opts(limits, mode), q, status)
    return q.reshape(pose.shape), status.reshape(pose.shape), bad


def ik_q(model: "DeviceModel", pose: np.ndarray) -> np.ndarray:
    """Leg angles on the working branch at checked poses, without limits or mode (as the Jacobian and the statics
    need them).

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : numpy.ndarray, shape (..., 4)
        Checked poses [m, m, m, rad].

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Leg angles [rad].

    Raises
    ------
    UnreachableError
        A leg cannot reach a pose.
    """
    q, status, bad = ik_raw(model, pose, False, False)
    if bad:
        IKSolution(pose=pose, q=q, status=status, limits_checked=False).raise_if_unreachable()
    return q


def pose_q(model: "DeviceModel", pose: object, q: object | None) -> tuple[np.ndarray, np.ndarray]:
    """Checked poses and leg angles of one shape, from a caller's arguments.

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : array_like, shape (..., 4)
        Poses [m, m, m, rad] as the caller gave them.
    q : array_like, shape (..., 4), or None
        Leg angles [rad] as given (checked against the mechanism's leg range) or None for IK on the working branch.

    Returns
    -------
    pose, q : numpy.ndarray, shape (..., 4)
        Broadcast to one shape [m, m, m, rad] and [rad].
    """
    pose = _args.poses(pose)
    if q is None:
        return pose, ik_q(model, pose)
    q = _args.leg_angles(model, q)
    if q.shape == pose.shape:  # the common case; broadcasting costs a few µs even when there is nothing to do
        return pose, q
    shape = np.broadcast_shapes(pose.shape, q.shape)
    return np.broadcast_to(pose, shape), np.broadcast_to(q, shape)


def jacobian_raw(model: "DeviceModel", pose: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, int]:
    """The Jacobian dp/dq for checked poses and leg angles of one shape.

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : numpy.ndarray, shape (..., 4)
        Checked poses [m, m, m, rad].
    q : numpy.ndarray, shape (..., 4)
        Their leg angles [rad].

    Returns
    -------
    J : numpy.ndarray, shape (..., 4, 4)
        dp/dq [m/rad, rad/rad] (NaN where A is singular).
    singular : int
        Number of poses with a singular A.
    """
    fp = flat(pose)
    J = np.empty((fp.shape[0], 4, 4))
    singular = JK.jacobian_into(compiled(model).geometry, fp, flat(q), J, np.empty(fp.shape[0]))
    return J.reshape(pose.shape + (4,)), singular


def jacobian_rate_raw(model: "DeviceModel", pose: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """The Jacobian dp/dq and the four-bar ratio dψ/dq for checked poses and leg angles, in one kernel call.

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : numpy.ndarray, shape (..., 4)
        Checked poses [m, m, m, rad].
    q : numpy.ndarray, shape (..., 4)
        Their leg angles [rad].

    Returns
    -------
    J : numpy.ndarray, shape (..., 4, 4)
        dp/dq [m/rad, rad/rad].
    rate : numpy.ndarray, shape (..., 4)
        dψ/dq [rad/rad] (NaN where the four-bar does not close).
    flags : int
        1 if some A is singular, plus 2 if some four-bar does not close.
    """
    c = compiled(model)
    fp = flat(pose)
    J = np.empty((fp.shape[0], 4, 4))
    rate = np.empty(fp.shape)
    flags = RT.jacobian_rate_into(c.geometry, c.fourbar, fp, flat(q), J, rate)
    return J.reshape(pose.shape + (4,)), rate.reshape(pose.shape), flags


def system_raw(model: "DeviceModel", pose: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Constraint values and their Jacobians for checked poses and leg angles of one shape (paper eq. 6).

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : numpy.ndarray, shape (..., 4)
        Checked poses [m, m, m, rad].
    q : numpy.ndarray, shape (..., 4)
        Leg angles [rad].

    Returns
    -------
    f : numpy.ndarray, shape (..., 4)
        |B_i − A_i|² − l² [m²].
    A : numpy.ndarray, shape (..., 4, 4)
        ∂f/∂p [m, m²/rad].
    B : numpy.ndarray, shape (..., 4)
        Diagonal of −∂f/∂q [m²/rad].
    """
    shape = pose.shape
    n = pose.size // 4
    f, A, B = np.empty((n, 4)), np.empty((n, 4, 4)), np.empty((n, 4))
    JK.system_into(compiled(model).geometry, flat(pose), flat(q), f, A, B)
    return f.reshape(shape), A.reshape(shape + (4,)), B.reshape(shape)


def fourbar_raw(model: "DeviceModel", q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The four-bar at leg angles of any shape, without raising.

    Parameters
    ----------
    model : DeviceModel
        The device.
    q : numpy.ndarray
        Leg angles [rad].

    Returns
    -------
    psi : numpy.ndarray
        Motor angles [rad] (NaN where the four-bar does not close).
    rate : numpy.ndarray
        dψ/dq [rad/rad] (NaN there too).
    closes : numpy.ndarray of bool
    """
    fq = np.ascontiguousarray(q.ravel(), dtype=float)
    psi, rate, ok = np.empty(fq.size), np.empty(fq.size), np.empty(fq.size, dtype=bool)
    FB.fb_motor_into(compiled(model).fourbar, fq, psi, rate, ok)
    return psi.reshape(q.shape), rate.reshape(q.shape), ok.reshape(q.shape)


def raise_fourbar_open(values: np.ndarray, bad: np.ndarray, what: str) -> None:
    """Raise :class:`~origami_haptics.errors.TransmissionError` for the first entry where the four-bar cannot be
    assembled, naming the angle, the leg and the index.

    Parameters
    ----------
    values : numpy.ndarray
        The angles [rad] (leg or motor).
    bad : numpy.ndarray of bool
        Where the four-bar does not close.
    what : str
        Which angle, for the message ("leg angle q").
    """
    idx = tuple(int(i) for i in np.argwhere(bad)[0])
    leg = idx[-1] + 1 if values.ndim >= 1 else 1
    raise TransmissionError(
        f"four-bar cannot be assembled at {what} = {np.degrees(values[idx]):.4g}° (leg {leg}, index {idx})"
    )


def fk_pick(model: "DeviceModel", qa: np.ndarray, ref: np.ndarray, use_mode: bool) -> np.ndarray:
    """The FK solution nearest each reference pose, for checked leg angles and reference poses of one shape.

    Parameters
    ----------
    model : DeviceModel
        The device.
    qa : numpy.ndarray, shape (..., 4)
        Checked leg angles [rad].
    ref : numpy.ndarray, shape (..., 4)
        Reference poses [m, m, m, rad].
    use_mode : bool
        Only solutions in the device's assembly mode (sign of det A as at home).

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Poses [m, m, m, rad].

    Raises
    ------
    ForwardKinematicsError
        A leg-angle vector without such a solution.
    """
    c = compiled(model)
    out = np.empty((qa.size // 4, 4))
    missing = FK.fk_pick_into(c.geometry, flat(qa), flat(ref), c.assembly_sign, use_mode, out)
    if missing >= 0:
        idx = tuple(int(i) for i in np.unravel_index(missing, qa.shape[:-1])) if qa.ndim > 1 else ()
        mode = " in the device's assembly mode" if use_mode else ""
        raise ForwardKinematicsError(
            f"no real pose{mode} for leg angles {np.round(np.degrees(qa[idx]), 6).tolist()}°"
            + (f" (batch index {idx})" if idx else "")
        )
    return out.reshape(qa.shape)


def wrap(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to (−π, π].

    Parameters
    ----------
    a : numpy.ndarray
        Angles [rad].

    Returns
    -------
    numpy.ndarray
        The same angles in (−π, π] [rad].
    """
    return np.pi - np.mod(np.pi - a, 2 * np.pi)
