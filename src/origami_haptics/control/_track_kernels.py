"""The compiled form of :class:`~origami_haptics.control.fingers.KinematicTrack`: one moved object's motion between
its updates, kept in one row of floats (the ``T_*`` fields below) so that every moved object of a scene is sampled
and written into the world in one compiled call per tick, and an update is one compiled call.

Why compiled: the shown pose of a moved object is sampled and written into the world every tick (1900 Hz) for as
long as it moves, and the bridge sends an update at 60-90 Hz per object. Written in plain floats with small numpy
arrays, the sampling cost ~30 µs a tick and an update 220-310 µs (measured on the project's 2-core VM, where the
period is 526 µs); compiled, both cost a few µs (``benchmarks/run.py``, the scene rows).

The quaternion arithmetic is the package's one owner of it (:mod:`origami_haptics._util.rotations`: ``qmul``,
``qexp``, ``qlog``, ``unit_rows``), compiled here as it is written there.
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util import rotations as _rot
from origami_haptics._util.jit import jit as _jit

__all__: list[str] = []  # private kernels, imported by name

# one track's row: position [m], unit quaternion, twist [m/s, rad/s], the decaying correction (shown − new:
# position [m], rotation vector [rad]), the last update's arrival time [s] on the track's clock and the previous
# one's, the update interval's running average [s], the extrapolation horizon [s], the last update's stamp [s],
# position and quaternion (for the twist estimate; T_HAS_LAST 0 when there is none), the number of updates
T_P, T_Q, T_V, T_W, T_DP, T_DR = 0, 3, 7, 10, 13, 16
T_T, T_ARRIVAL, T_INTERVAL, T_HORIZON, T_HAS_LAST, T_STAMP, T_LAST_P, T_LAST_Q, T_UPDATES = (
    19, 20, 21, 22, 23, 24, 25, 28, 32)
N_TRACK = 33

_qmul = _jit(_rot.qmul)
_qexp = _jit(_rot.qexp)
_qlog = _jit(_rot.qlog)
_unit_rows = _jit(_rot.unit_rows)


def new_track(pose: np.ndarray, t: float, horizon: float, interval: float) -> np.ndarray:
    """A track's row at rest at ``pose`` (x, y, z [m], a unit quaternion) from time ``t`` [s] (checked by the
    caller)."""
    s = np.zeros(N_TRACK)
    s[T_P:T_P + 3] = pose[0:3]
    s[T_Q:T_Q + 4] = pose[3:7]
    s[T_T] = s[T_ARRIVAL] = t
    s[T_INTERVAL], s[T_HORIZON] = interval, horizon
    return s


@_jit
def sample(s, t, correction, pose, twist):
    """The shown pose at time ``t`` [s] into ``pose`` (7,) and the object's own twist into ``twist`` (6,): moved on
    by the twist for up to the horizon, plus what is left of the last update's correction (with ``correction``),
    which decays linearly to zero over one update interval; the twist is zero once the extrapolation is over."""
    since = t - s[T_T]
    dt = min(max(since, 0.0), s[T_HORIZON])
    for i in range(3):
        pose[i] = s[T_P + i] + s[T_V + i] * dt
    q = _qmul(_qexp(s[T_W] * dt, s[T_W + 1] * dt, s[T_W + 2] * dt),
              (s[T_Q], s[T_Q + 1], s[T_Q + 2], s[T_Q + 3]))
    left = max(0.0, 1.0 - since / s[T_INTERVAL]) if correction else 0.0
    if left > 0.0:
        for i in range(3):
            pose[i] = pose[i] + left * s[T_DP + i]
        q = _qmul(_qexp(left * s[T_DR], left * s[T_DR + 1], left * s[T_DR + 2]), q)
    for i in range(4):
        pose[3 + i] = q[i]
    moving = since < s[T_HORIZON]
    for i in range(6):
        twist[i] = s[T_V + i] if moving else 0.0


@_jit
def resting(s, t):
    """Whether the shown pose no longer changes from ``t`` [s] until the next update: no twist and the correction
    done, or the extrapolation over."""
    since = t - s[T_T]
    still = True
    for i in range(6):
        if s[T_V + i] != 0.0:
            still = False
    return (since >= s[T_INTERVAL] and still) or since >= max(s[T_HORIZON], s[T_INTERVAL])


@_jit
def offset(s, p, t, shown, twist):
    """How far the pose ``p`` (7,) is from the pose shown at ``t`` [s]: (distance [m], angle [rad]); ``shown`` and
    ``twist`` are scratch (7,) and (6,)."""
    sample(s, t, True, shown, twist)
    n = math.sqrt(p[3] * p[3] + p[4] * p[4] + p[5] * p[5] + p[6] * p[6])
    dq = _qmul((p[3] / n, p[4] / n, p[5] / n, p[6] / n), (shown[3], -shown[4], -shown[5], -shown[6]))
    d = math.sqrt((p[0] - shown[0]) ** 2 + (p[1] - shown[1]) ** 2 + (p[2] - shown[2]) ** 2)
    return d, 2.0 * math.acos(min(1.0, abs(dq[0])))


@_jit
def update(s, p, v, has_v, t, stamp, jump, shown, twist):
    """Take the pose ``p`` (7,, a unit quaternion) arriving at ``t`` [s] with the twist ``v`` (6,) when ``has_v``,
    else the twist estimated from the last update's pose and ``stamp`` (the sender's time [s]); ``jump``: shown at
    once, with no correction and no estimate from before (a first update, a teleport). ``shown`` and ``twist`` are
    scratch (7,) and (6,)."""
    sample(s, t, True, shown, twist)
    if jump:
        s[T_HAS_LAST] = 0.0
    w = np.zeros(6)
    if has_v:
        for i in range(6):
            w[i] = v[i]
    elif s[T_HAS_LAST] != 0.0 and stamp > s[T_STAMP]:
        dt = stamp - s[T_STAMP]
        for i in range(3):
            w[i] = (p[i] - s[T_LAST_P + i]) / dt
        dw, dx, dy, dz = _qmul((p[3], p[4], p[5], p[6]),
                               (s[T_LAST_Q], -s[T_LAST_Q + 1], -s[T_LAST_Q + 2], -s[T_LAST_Q + 3]))
        r = _qlog(dw, dx, dy, dz)
        for i in range(3):
            w[3 + i] = r[i] / dt
    since = t - s[T_ARRIVAL]
    if s[T_UPDATES] > 0 and not jump and 0.0 < since < s[T_HORIZON]:
        s[T_INTERVAL] = 0.8 * s[T_INTERVAL] + 0.2 * since  # exponential average of the interval
    s[T_ARRIVAL] = t
    s[T_HAS_LAST], s[T_STAMP] = 1.0, stamp
    for i in range(3):
        s[T_LAST_P + i] = s[T_P + i] = p[i]
    for i in range(4):
        s[T_LAST_Q + i] = s[T_Q + i] = p[3 + i]
    for i in range(6):
        s[T_V + i] = w[i]
    s[T_T] = t
    if jump:
        for i in range(6):
            s[T_DP + i] = 0.0
    else:
        for i in range(3):
            s[T_DP + i] = shown[i] - p[i]
        dw, dx, dy, dz = _qmul((shown[3], shown[4], shown[5], shown[6]), (p[3], -p[4], -p[5], -p[6]))
        r = _qlog(dw, dx, dy, dz)
        for i in range(3):
            s[T_DR + i] = r[i]
    s[T_UPDATES] += 1.0


@_jit
def placement(s, t, is_box, row):
    """The world's pose of the object at ``t`` [s] into ``row`` (12,): centre [m], then (a box) its rotation row
    by row, from the shown quaternion normalised as :func:`~origami_haptics._util.rotations.matrix_rows` does.
    Returns whether the track is resting (nothing moves until the next update)."""
    pose = np.empty(7)
    twist = np.empty(6)
    sample(s, t, True, pose, twist)
    for i in range(3):
        row[i] = pose[i]
    if is_box:
        n = math.sqrt(pose[3] * pose[3] + pose[4] * pose[4] + pose[5] * pose[5] + pose[6] * pose[6])
        r = _unit_rows(pose[3] / n, pose[4] / n, pose[5] / n, pose[6] / n)
        for i in range(9):
            row[3 + i] = r[i]
    return resting(s, t)


@_jit
def place_all(tracks, boxes, held, t, rows, moved):
    """Every moving track's world pose at ``t`` [s] into ``rows`` (n, 12) (:func:`placement`), ``moved[k]`` set
    for those written; a track found resting is marked ``held`` and skipped from then on until its next update.
    Returns the number of tracks written."""
    written = 0
    for k in range(tracks.shape[0]):
        moved[k] = not held[k]
        if held[k]:
            continue
        if placement(tracks[k], t, boxes[k], rows[k]):
            held[k] = True
        written += 1
    return written
