"""IK and the pose-by-pose reach test for many designs in one compiled call (issue 17, design exploration).

A design sweep evaluates the same coarse grid of positions for every design of a chunk; calling the kernels once
per design costs a Python round trip, packing and a few numpy temporaries per design and per constraint. Here the
designs' packed geometries, four-bars and IK options are stacked ((n_designs, ...) arrays, :func:`pack_many`) and
one kernel runs over designs × poses. No new formula: the loops call the one IK (:func:`._ik_kernels.ik_into`,
:func:`._ik_kernels.reachable`) and the one four-bar (:func:`._fourbar_kernels.fb_motor`).

:func:`reach_many` is the pass/fail test of a workspace grid (reach, assembly mode, leg-angle limits, four-bar
closes, θ limits: the ``forces=False`` path of :func:`origami_haptics.workspace.poses.evaluate_poses` with those
constraints) fused into one pass that stops at a pose's first failure, on a grid of shared positions times per-design
θ samples. Private to ``mechanism``; the design room calls the checked functions below.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np

from origami_haptics._util.jit import jit as _jit, jit_batch as _jit_batch
from origami_haptics.errors import InputError
from origami_haptics.mechanism._fourbar_kernels import fb_motor
from origami_haptics.mechanism._ik_kernels import ik_into, reachable
from origami_haptics.mechanism.compiled import compiled

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["pack_many", "ik_many", "reach_many"]

# tolerance on the θ limits, as in workspace.poses (grid values land a rounding error either side of a round limit)
_THETA_EPS = 1e-9


@_jit_batch
def ik_many_into(gps, opts, poses, q, status) -> int:
    """IK of poses (n_designs, n, 4) of each design d with geometry gps[d] and options opts[d] into q and status
    (n_designs, n, 4); returns the number of poses not reachable over all designs."""
    bad = 0
    for d in range(gps.shape[0]):
        bad += ik_into(gps[d], poses[d], opts[d], q[d], status[d])
    return bad


@_jit_batch
def reach_many_into(gps, fbps, opts, theta_limits, positions, thetas, n_theta, ok):
    """ok[d, p, t] = pose (positions[p], thetas[d, t]) of design d passes reach, mode, leg limits, four-bar and θ
    limits (t < n_theta[d]; the rest is left False). opts[d] = IK options with limits and mode checked (opts[d, 2]
    and opts[d, 3] = 1, as :func:`pack_many` gives them)."""
    pose = np.empty(4)
    q = np.empty(4)
    status = np.empty(4, dtype=np.int8)
    cq = np.empty(4)
    sq = np.empty(4)
    f = np.empty(4)
    A = np.empty((4, 4))
    B = np.empty(4)
    for d in range(gps.shape[0]):
        gp, fbp, o = gps[d], fbps[d], opts[d]
        t_lo, t_hi = theta_limits[d, 0] - _THETA_EPS, theta_limits[d, 1] + _THETA_EPS
        for p in range(positions.shape[0]):
            pose[0], pose[1], pose[2] = positions[p, 0], positions[p, 1], positions[p, 2]
            for t in range(ok.shape[2]):
                ok[d, p, t] = False
                if t >= n_theta[d]:
                    continue
                th = thetas[d, t]
                if th < t_lo or th > t_hi:
                    continue
                pose[3] = th
                if not reachable(gp, o, pose, q, status, cq, sq, f, A, B):  # o checks limits and mode
                    continue
                fine = True
                for i in range(4):
                    _, _, closes = fb_motor(fbp, q[i])
                    if not closes:
                        fine = False
                        break
                ok[d, p, t] = fine


def pack_many(models: Sequence["DeviceModel"], *, limits: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stack the compiled forms of ``models`` for the batched kernels.

    Parameters
    ----------
    models : sequence of DeviceModel
        The designs (each compiled, i.e. checked, on first use).
    limits : bool
        IK options that check the leg-angle limits (the assembly mode is always checked).

    Returns
    -------
    geometry : numpy.ndarray, shape (n_designs, 40)
        Packed geometries (lengths [m]).
    fourbar : numpy.ndarray, shape (n_designs, 7)
        Packed four-bars (lengths [m], angles [rad], assembly sign).
    opts : numpy.ndarray, shape (n_designs, 5)
        IK options: leg-angle limits [rad], check limits, check mode (0/1), sign of det A at home.

    Raises
    ------
    ModelError
        A model does not compile (no assembly, home pose unreachable, four-bar).
    """
    cs = [compiled(m) for m in models]
    if not cs:
        raise InputError("pack_many needs at least one model, got none")
    return (np.stack([c.geometry for c in cs]), np.stack([c.fourbar for c in cs]),
            np.stack([c.ik_opts(limits, True) for c in cs]))


def ik_many(models: Sequence["DeviceModel"], poses: object, *, limits: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Inverse kinematics of each design at its own poses, in one compiled call.

    Parameters
    ----------
    models : sequence of DeviceModel
        The designs (n_designs of them).
    poses : array_like, shape (n_designs, n, 4)
        Poses (x, y, z [m], θ [rad]) of each design.
    limits : bool
        Check the leg-angle limits (as ``oh.ik(..., limits=True)``); the assembly mode is always checked.

    Returns
    -------
    q : numpy.ndarray, shape (n_designs, n, 4)
        Leg angles [rad]; NaN where a leg cannot reach.
    status : numpy.ndarray of int8, shape (n_designs, n, 4)
        :class:`~origami_haptics.mechanism.ik.LegStatus` codes per leg (as :func:`~origami_haptics.mechanism.ik.solve_ik`).
    """
    gps, _, opts = pack_many(models, limits=limits)
    p = np.ascontiguousarray(np.asarray(poses, dtype=float))
    if p.ndim != 3 or p.shape[0] != gps.shape[0] or p.shape[2] != 4:
        raise InputError(f"poses must have shape ({gps.shape[0]}, n, 4) for {gps.shape[0]} models, got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError("poses must be finite")
    q = np.empty(p.shape)
    status = np.empty(p.shape, dtype=np.int8)
    ik_many_into(gps, opts, p, q, status)
    return q, status


def reach_many(models: Sequence["DeviceModel"], positions: object, thetas: Sequence[object],
               theta_limits: Sequence[tuple[float, float]], leg_limits: Sequence[tuple[float, float]] | None = None,
               ) -> np.ndarray:
    """Whether each pose of a grid of positions × per-design θ samples passes reach, assembly mode, leg-angle
    limits, four-bar closure and the θ limits, for many designs in one compiled call.

    Parameters
    ----------
    models : sequence of DeviceModel
        The designs (n_designs).
    positions : array_like, shape (n, 3)
        Tactor positions shared by every design [m].
    thetas : sequence of array_like
        θ samples of each design [rad] (their counts may differ).
    theta_limits : sequence of (float, float)
        (low, high) θ limits of each design [rad].
    leg_limits : sequence of (float, float), optional
        (low, high) leg-angle limits of each design [rad] (default: each model's limits).

    Returns
    -------
    numpy.ndarray of bool, shape (n_designs, n, max θ count)
        True where the pose passes; False past a design's own θ count.
    """
    gps, fbps, opts = pack_many(models, limits=True)
    if leg_limits is not None:
        opts = opts.copy()  # the compiled options are shared: never write into them
        opts[:, :2] = np.asarray(leg_limits, dtype=float).reshape(-1, 2)
    n_d = gps.shape[0]
    pos = np.ascontiguousarray(np.asarray(positions, dtype=float))
    if pos.ndim != 2 or pos.shape[1] != 3 or not np.all(np.isfinite(pos)):
        raise InputError(f"positions must be a finite (n, 3) array [m], got shape {pos.shape}")
    if len(thetas) != n_d or len(theta_limits) != n_d:
        raise InputError(f"give θ samples and θ limits for each of the {n_d} models, got {len(thetas)} and {len(theta_limits)}")
    ths = [np.asarray(t, dtype=float).ravel() for t in thetas]
    n_th = np.array([t.size for t in ths], dtype=np.int64)
    T = np.zeros((n_d, max(int(n_th.max()), 1)))
    for d, t in enumerate(ths):
        if not np.all(np.isfinite(t)):
            raise InputError(f"θ samples of model {d} must be finite")
        T[d, : t.size] = t
    lim = np.ascontiguousarray(np.asarray(theta_limits, dtype=float).reshape(n_d, 2))
    ok = np.empty((n_d, pos.shape[0], T.shape[1]), dtype=np.bool_)
    reach_many_into(gps, fbps, opts, lim, pos, T, n_th, ok)
    return ok
