"""Poses of kinematic objects between the application's updates, so that a 60-90 Hz stream never steps the force
rendered at 1900 Hz.

Between updates an object moves on with the velocity and angular velocity of its last update (the application
gives them, or they are estimated from its last two poses). When an update arrives, the object is not jumped to
it: the difference between where it was being shown and where the update puts it is kept as a correction that
decays linearly to zero over one update interval (measured, an exponential average), so the shown pose is
continuous in time and its speed is the object's own plus |correction| / interval. For an object that moves as
its updates say (constant velocity, exact stamps) the correction is zero and the shown motion is the continuous
one. Extrapolation stops after ``horizon`` seconds without an update (the pose is then held; by then the
heartbeat has already faded the force).

Quaternions (w, x, y, z); angular velocity in the world frame [rad/s]; the rotation shown after dt is
exp(ω dt / 2) ⊗ q.
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.rotations import qexp as _qexp, qmul as _qmul, quat_conjugate, quat_multiply, rotvec_from_quat
from origami_haptics.errors import InputError

__all__ = ["KinematicTrack"]


class KinematicTrack:
    """The shown pose of one kinematic object (see the module docstring).

    Parameters
    ----------
    pose : array_like (7,)
        Starting pose (x, y, z [m], qw, qx, qy, qz).
    t : float
        Its time [s] (the clock :meth:`sample` is called with).
    horizon : float
        Longest extrapolation [s] after the last update.
    interval : float
        Expected update interval [s] until one is measured (default 1/60 s).
    """

    def __init__(self, pose: object, t: float, *, horizon: float = 0.25, interval: float = 1.0 / 60.0) -> None:
        p = np.asarray(pose, dtype=float)
        if p.shape != (7,) or not np.all(np.isfinite(p)):
            raise InputError(f"a pose is 7 finite numbers (x, y, z, qw, qx, qy, qz), got {pose!r}")
        if not (math.isfinite(horizon) and horizon > 0):
            raise InputError(f"extrapolation horizon must be > 0 s, got {horizon!r}")
        if not (math.isfinite(interval) and interval > 0):
            raise InputError(f"update interval must be > 0 s, got {interval!r}")
        self.horizon = float(horizon)
        self.interval = float(interval)
        self._p = p[:3].copy()
        self._q = p[3:] / np.linalg.norm(p[3:])
        self._v = np.zeros(3)
        self._w = np.zeros(3)
        self._t = float(t)
        self._dp = np.zeros(3)  # correction: shown − extrapolated, at the update, decaying to 0 over the interval
        self._dr = np.zeros(3)  # rotation correction (rotation vector, world frame)
        self._last_update: tuple[float, np.ndarray, np.ndarray] | None = None
        self.updates = 0
        self._cache()

    def _extrapolated(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        pose, _ = self.sample(t, correction=False)
        return pose[:3], pose[3:]

    def resting(self, t: float) -> bool:
        """Whether the shown pose no longer changes at time ``t``.

        Parameters
        ----------
        t : float
            Time [s] on the track's clock.

        Returns
        -------
        bool
            True when the object has no velocity and its last correction is done, or extrapolation has stopped:
            from then until the next update :meth:`sample` gives the same pose.
        """
        return (t - self._t >= self.interval and not (self._v.any() or self._w.any())) or t - self._t >= max(
            self.horizon, self.interval)

    def sample(self, t: float, correction: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """The shown pose at time ``t``.

        Parameters
        ----------
        t : float
            Time [s] on the track's clock.
        correction : bool
            Include what is left of the last update's correction (False: the plain extrapolation).

        Returns
        -------
        pose : numpy.ndarray (7,)
            x, y, z [m], qw, qx, qy, qz.
        twist : numpy.ndarray (6,)
            The object's own velocity [m/s] and angular velocity [rad/s] (zero once extrapolation has stopped).
        """
        # plain floats: this runs every haptic tick for every kinematic object (numpy's per-call cost would dominate)
        dt = min(max(t - self._t, 0.0), self.horizon)
        px, py, pz = self._pf
        vx, vy, vz = self._vf
        wx, wy, wz = self._wf
        px, py, pz = px + vx * dt, py + vy * dt, pz + vz * dt
        q = _qmul(_qexp(wx * dt, wy * dt, wz * dt), self._qf)
        s = max(0.0, 1.0 - (t - self._t) / self.interval) if correction else 0.0  # what is left of the correction
        if s > 0.0:
            dx, dy, dz = self._dpf
            px, py, pz = px + s * dx, py + s * dy, pz + s * dz
            rx, ry, rz = self._drf
            q = _qmul(_qexp(s * rx, s * ry, s * rz), q)
        if (t - self._t) < self.horizon:
            twist = np.array([vx, vy, vz, wx, wy, wz])
        else:
            twist = np.zeros(6)
        return np.array([px, py, pz, *q]), twist

    def _cache(self) -> None:
        self._pf = tuple(map(float, self._p))
        self._qf = tuple(map(float, self._q))
        self._vf = tuple(map(float, self._v))
        self._wf = tuple(map(float, self._w))
        self._dpf = tuple(map(float, self._dp))
        self._drf = tuple(map(float, self._dr))

    def update(self, pose: object, velocity: object | None, t: float, t_app: float | None = None) -> None:
        """Take a new pose from the application.

        Parameters
        ----------
        pose : array_like (7,)
            x, y, z [m], qw, qx, qy, qz (unit quaternion).
        velocity : array_like (6,) or None
            vx, vy, vz [m/s], wx, wy, wz [rad/s]; None: estimated from this pose and the previous update's.
        t : float
            Its arrival [s] on the track's clock.
        t_app : float, optional
            The application's own stamp [s], used for the estimate when given (arrival times jitter).
        """
        p = np.asarray(pose, dtype=float)
        shown, _ = self.sample(t)
        stamp = float(t if t_app is None else t_app)
        if velocity is not None:
            tw = np.asarray(velocity, dtype=float)
            v, w = tw[:3].copy(), tw[3:].copy()
        elif self._last_update is not None and stamp > self._last_update[0]:
            t0, p0, q0 = self._last_update
            v = (p[:3] - p0) / (stamp - t0)
            w = rotvec_from_quat(quat_multiply(p[3:], quat_conjugate(q0))) / (stamp - t0)
        else:
            v, w = np.zeros(3), np.zeros(3)
        if self._last_update is not None:
            gap = t - self._arrival
            if 0.0 < gap < self.horizon:
                self.interval = 0.8 * self.interval + 0.2 * gap  # exponential average of the update interval
        self._arrival = float(t)
        self._last_update = (stamp, p[:3].copy(), p[3:].copy())
        self._p, self._q, self._v, self._w, self._t = p[:3].copy(), p[3:].copy(), v, w, float(t)
        self._dp = shown[:3] - self._p
        self._dr = rotvec_from_quat(quat_multiply(shown[3:], quat_conjugate(self._q)))
        self.updates += 1
        self._cache()
