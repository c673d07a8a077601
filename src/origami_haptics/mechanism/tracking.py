"""Real-time forward kinematics: Newton from the previous pose, with the polynomial as the fallback."""

from __future__ import annotations

import enum
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics.mechanism import _args
from origami_haptics.mechanism import _tracking_kernels as TK
from origami_haptics.mechanism._core import fk_pick
from origami_haptics.mechanism.compiled import compiled

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["TrackStatus", "fk_track", "FKTracker"]


class TrackStatus(enum.IntEnum):
    """How :func:`fk_track` obtained its answer: ``NEWTON`` (tracked) or ``FALLBACK`` (Newton failed or would have
    changed assembly mode: solved by the polynomial instead)."""

    NEWTON = 0
    FALLBACK = 1


def _track(model: "DeviceModel", q: np.ndarray, p0: np.ndarray, max_iter: int, tol: float) -> tuple[np.ndarray, TrackStatus]:
    out = np.empty(4)
    if TK.track(compiled(model).geometry, q, p0, int(max_iter), float(tol), out):
        return out, TrackStatus.NEWTON
    return fk_pick(model, q, p0, False), TrackStatus.FALLBACK


def fk_track(
    model: "DeviceModel", q: object, previous: object, *, max_iter: int = 8, tol: float = 1e-13
) -> tuple[np.ndarray, TrackStatus]:
    """Pose for leg angles ``q`` by Newton from the previous pose: the real-time forward kinematics.

    Newton on the four leg constraints with the analytic ∂f/∂p, warm-started at ``previous``. Accepted when the
    step falls below ``tol`` within ``max_iter`` iterations, every residual is ≤ 1e-9 m and det A keeps the
    sign it had at ``previous`` (no jump to another assembly mode); otherwise falls back to the polynomial
    (:func:`~origami_haptics.mechanism.fk.fk` with ``guess=previous``).

    Parameters
    ----------
    model : DeviceModel
        The device.
    q : array_like, shape (4,)
        Leg angles [rad].
    previous : array_like, shape (4,)
        Last known pose (x, y, z, θ) [m, m, m, rad].
    max_iter : int
        Largest number of Newton steps.
    tol : float
        Step [m, θ weighted by h/2] at which Newton has converged.

    Returns
    -------
    pose : numpy.ndarray, shape (4,)
        (x, y, z, θ) [m, m, m, rad].
    status : TrackStatus
        NEWTON or FALLBACK.

    Raises
    ------
    InputError
        Bad shape, non-finite, a leg angle outside the mechanism's range or an implausible ``previous``.
    ForwardKinematicsError
        The fallback found no real pose.
    """
    qa = _args.leg_angles(model, q).reshape(4)
    p0 = _args.poses(previous, "previous").reshape(4)
    return _track(model, qa, p0, max_iter, tol)


class FKTracker:
    """Stateful real-time forward kinematics: remembers the last pose and counts fallbacks.

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : array_like, shape (4,)
        Starting pose (x, y, z, θ) [m, m, m, rad]; ``FKTracker(m, [0, 0, -21, 0])`` (millimetres) is refused.

    Attributes
    ----------
    pose : numpy.ndarray, shape (4,)
        The last pose [m, m, m, rad].
    fallbacks : int
        How many updates needed the polynomial.
    updates : int
        How many updates there were.

    Examples
    --------
    >>> import origami_haptics as oh
    >>> m = oh.default_model()
    >>> tr = oh.FKTracker(m, m.limits.home_pose)
    >>> pose = tr.update(oh.ik(m, [0.001, 0.0, -0.030, 0.0]))
    """

    def __init__(self, model: "DeviceModel", pose: object) -> None:
        self.model = model
        self.pose = _args.poses(pose).reshape(4).copy()
        self.fallbacks = 0
        self.updates = 0

    def update(self, q: object) -> np.ndarray:
        """The pose for new leg angles, tracked from the previous one.

        Parameters
        ----------
        q : array_like, shape (4,)
            Leg angles [rad].

        Returns
        -------
        numpy.ndarray, shape (4,)
            Pose (x, y, z, θ) [m, m, m, rad] (a copy).

        Raises
        ------
        InputError
            Bad shape, non-finite or a leg angle outside the mechanism's range.
        """
        qa = _args.leg_angles(self.model, q).reshape(4)
        pose, status = _track(self.model, qa, self.pose, 8, 1e-13)
        self.updates += 1
        self.fallbacks += int(status == TrackStatus.FALLBACK)
        self.pose = pose
        return pose.copy()
