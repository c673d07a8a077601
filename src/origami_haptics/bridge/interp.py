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

__all__ = ["KinematicTrack", "quat_multiply", "quat_from_rotvec", "rotvec_from_quat"]


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b of two quaternions (w, x, y, z): rotation b, then a."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def quat_from_rotvec(r: np.ndarray) -> np.ndarray:
    """The unit quaternion of a rotation vector [rad] (axis × angle)."""
    a = math.sqrt(float(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]))
    if a < 1e-12:
        return np.array([1.0, 0.5 * r[0], 0.5 * r[1], 0.5 * r[2]]) / math.sqrt(1.0 + 0.25 * a * a)
    s = math.sin(0.5 * a) / a
    return np.array([math.cos(0.5 * a), s * r[0], s * r[1], s * r[2]])


def rotvec_from_quat(q: np.ndarray) -> np.ndarray:
    """The rotation vector [rad] of a unit quaternion (the shorter way round)."""
    w = float(q[0])
    v = np.asarray(q[1:4], dtype=float)
    if w < 0:
        w, v = -w, -v
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        return 2.0 * v
    return 2.0 * math.atan2(s, w) / s * v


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
            raise ValueError(f"a pose is 7 finite numbers (x, y, z, qw, qx, qy, qz), got {pose!r}")
        if not (math.isfinite(horizon) and horizon > 0):
            raise ValueError(f"extrapolation horizon must be > 0 s, got {horizon!r}")
        if not (math.isfinite(interval) and interval > 0):
            raise ValueError(f"update interval must be > 0 s, got {interval!r}")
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

    def _extrapolated(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        dt = min(max(t - self._t, 0.0), self.horizon)
        return self._p + self._v * dt, quat_multiply(quat_from_rotvec(self._w * dt), self._q)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The shown pose at time t [s]: (pose (7,), twist (6,) the object's own velocity and angular velocity)."""
        p, q = self._extrapolated(t)
        s = max(0.0, 1.0 - (t - self._t) / self.interval)  # what is left of the correction
        if s > 0.0:
            p = p + s * self._dp
            q = quat_multiply(quat_from_rotvec(s * self._dr), q)
        moving = (t - self._t) < self.horizon
        twist = np.concatenate([self._v, self._w]) if moving else np.zeros(6)
        return np.concatenate([p, q]), twist

    def update(self, pose: object, velocity: object | None, t: float, t_app: float | None = None) -> None:
        """A new pose (7,) from the application at time t [s] (its arrival on the shown clock), with its twist (6,)
        or None to estimate it from the previous update; ``t_app`` is the application's own stamp [s], used for
        the estimate when given (arrival times jitter)."""
        p = np.asarray(pose, dtype=float)
        shown, _ = self.sample(t)
        stamp = float(t if t_app is None else t_app)
        if velocity is not None:
            tw = np.asarray(velocity, dtype=float)
            v, w = tw[:3].copy(), tw[3:].copy()
        elif self._last_update is not None and stamp > self._last_update[0]:
            t0, p0, q0 = self._last_update
            v = (p[:3] - p0) / (stamp - t0)
            w = rotvec_from_quat(quat_multiply(p[3:], q0 * np.array([1.0, -1.0, -1.0, -1.0]))) / (stamp - t0)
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
        self._dr = rotvec_from_quat(quat_multiply(shown[3:], self._q * np.array([1.0, -1.0, -1.0, -1.0])))
        self.updates += 1
