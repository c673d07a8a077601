"""Per-pose constraint tests and force capability (:func:`evaluate_poses`), and random pose samples.

Split from :mod:`origami_haptics.workspace.analysis` (which re-exports every name).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from origami_haptics._util.checks import as_vectors
from origami_haptics.mechanism import _ik_kernels as K
from origami_haptics.mechanism import _jacobian_kernels as JK
from origami_haptics.mechanism import _singularity_kernels as SK
from origami_haptics.mechanism import _statics_kernels as STK
from origami_haptics.mechanism.compiled import compiled
from origami_haptics.mechanism.fourbar import fourbar_state
from origami_haptics.mechanism.statics import LIMIT_NAMES, leg_torque_limits_from_rate
from origami_haptics.workspace.grid import _BIT, _BYTES_PER_POSE, FORCE_COLUMNS, Constraints, GridSpec, _available_memory
from origami_haptics.errors import InputError

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["PoseEvaluation", "evaluate_poses", "random_poses"]


@dataclass(frozen=True)
class PoseEvaluation:
    """Per-pose results of :func:`evaluate_poses`.

    Attributes
    ----------
    poses : numpy.ndarray, shape (n, 4)
        The poses (x, y, z [m], θ [rad]).
    failed : numpy.ndarray of uint8, shape (n,)
        Bit i set when constraint ``CONSTRAINT_NAMES[i]`` fails (every constraint is tested, enabled or not, as
        far as the pose allows: a pose a leg cannot reach has no angles to test limits on).
    enabled_mask : int
        Bits of the enabled constraints.
    forces : numpy.ndarray of float32, shape (n, 9)
        ``FORCE_COLUMNS`` [N, N·m] under the constraint's actuator limit; NaN where the pose is unreachable.
    condition : numpy.ndarray of float32, shape (n,)
        Condition number of diag(1, 1, 1, rotation_scale·h/2)·J (dimensionless); inf where not computed.
    """

    poses: np.ndarray
    failed: np.ndarray
    enabled_mask: int
    forces: np.ndarray
    condition: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        """True where every enabled constraint holds."""
        return (self.failed & self.enabled_mask) == 0


def _limit_index(name: str) -> int:
    return (LIMIT_NAMES + ("combined",)).index(name)


def evaluate_poses(
    model: "DeviceModel",
    poses: object,
    constraints: Constraints = Constraints(),
    *,
    chunk: int = 65536,
    progress: Callable[[int], None] | None = None,
    forces: bool = True,
    rotation_scale: float = 1.0,
    friction: bool = False,
) -> PoseEvaluation:
    """Test every pose against every constraint and compute its force capability.

    Parameters
    ----------
    model : DeviceModel
        The device.
    poses : array_like, shape (n, 4)
        Poses (x, y, z [m], θ [rad]).
    constraints : Constraints
        The constraints and their settings.
    forces : bool
        Compute the Jacobian, condition number and force capability. With False they are computed only where an
        enabled constraint needs them (``max_condition``, ``min_force``, ``min_torque``); elsewhere ``forces`` stays
        NaN and ``condition`` inf. The pass/fail result is the same either way (the fast path of the box search).
    rotation_scale : float
        Factor on the θ row of the Jacobian in the condition number: the condition number is that of
        diag(1, 1, 1, rotation_scale·h/2)·J. 1 for the travelling plate; r for a tactor driven through a rotation
        amplification of ratio r (θ_tactor = r θ_plate).
    friction : bool
        Friction-aware forces: the current limits lose the dry friction η N τ_c the plant applies
        (:func:`origami_haptics.mechanism.statics.force_capability` with ``friction=True``). Default False.
    chunk : int
        Poses per batch (bounds the temporary memory).
    progress : callable, optional
        Called with the number of poses finished after each batch.

    Returns
    -------
    PoseEvaluation
        Per-pose flags, forces [N, N·m] and condition numbers.
    """
    poses = np.ascontiguousarray(as_vectors(poses, "poses").reshape(-1, 4))
    n = poses.shape[0]
    failed = np.zeros(n, dtype=np.uint8)
    force_out = np.full((n, len(FORCE_COLUMNS)), np.nan, dtype=np.float32)
    cond = np.full(n, np.inf, dtype=np.float32)
    gp = compiled(model).geometry
    opts = compiled(model).ik_opts(False, True)
    lim_k = _limit_index(constraints.force_limit)
    if not (np.isfinite(rotation_scale) and rotation_scale > 0):
        raise InputError(f"rotation_scale must be a finite number > 0, got {rotation_scale}")
    scale = np.array([1.0, 1.0, 1.0, rotation_scale * model.geometry.rotation_length])
    need_j = forces or constraints.max_condition is not None or constraints.min_force is not None or (
        constraints.min_torque is not None)
    for start in range(0, n, chunk):
        p = poses[start : start + chunk]
        m = p.shape[0]
        q = np.empty((m, 4))
        st = np.empty((m, 4), dtype=np.int8)
        K.ik_into(gp, p, opts, q, st)
        fl = np.zeros(m, dtype=np.uint8)
        reach = ~np.any(st == K.OUT_OF_REACH, axis=1)
        fl[~reach] |= _BIT["reach"]
        fl[np.any(st == K.BEYOND_SINGULARITY, axis=1)] |= _BIT["mode"]
        qz = np.where(reach[:, None], q, 0.0)
        lo, hi = constraints.leg_angle_range or (model.limits.leg_angle_min, model.limits.leg_angle_max)
        fl[reach & np.any((qz < lo) | (qz > hi), axis=1)] |= _BIT["leg_limits"]
        # the four-bar only where the legs reach (most poses of a coarse grid do not): same result, less work
        psi, rate = np.full((m, 4), np.nan), np.full((m, 4), np.nan)
        closes = np.zeros((m, 4), dtype=bool)
        if reach.any():
            psi[reach], rate[reach], closes[reach] = fourbar_state(model, qz[reach])
        fb_bad = ~np.all(closes, axis=1)
        if constraints.motor_angle_window is not None:
            w0, w1 = constraints.motor_angle_window
            with np.errstate(invalid="ignore"):
                fb_bad |= np.any((psi < w0) | (psi > w1), axis=1)
        fl[reach & fb_bad] |= _BIT["fourbar"]
        if constraints.theta_limits is not None:
            t0, t1 = constraints.theta_limits
            eps = 1e-9  # grid values computed by linspace land a rounding error either side of a round limit
            th = p[:, 3] / model.geometry.rotation_amplification  # the limits are the plate's; pose θ the tactor's
            fl[(th < t0 - eps) | (th > t1 + eps)] |= _BIT["theta"]
        # Jacobian, conditioning and forces where the legs reach and the four-bar closes (rate defined).
        good = reach & ~fb_bad if constraints.fourbar else reach & np.all(closes, axis=1)
        idx = np.flatnonzero(good)
        if idx.size and need_j:
            J = np.empty((idx.size, 4, 4))
            JK.jacobian_into(gp, np.ascontiguousarray(p[idx]), np.ascontiguousarray(qz[idx]), J, np.empty(idx.size))
            c = np.empty(idx.size)
            SK.condition_into(J, scale, c)
            cond[start + idx] = c
            tau = np.ascontiguousarray(leg_torque_limits_from_rate(model, rate[idx], friction=friction)[lim_k])
            dirs, tq, iso = np.empty((idx.size, 6)), np.empty((idx.size, 2)), np.empty(idx.size)
            STK.capability_into(J, tau, dirs, tq, iso)
            force_out[start + idx] = np.column_stack([dirs, tq, iso])
            if constraints.max_condition is not None:
                fl[idx[~(c <= constraints.max_condition)]] |= _BIT["condition"]
            else:
                fl[idx[~np.isfinite(c)]] |= _BIT["condition"]
            weak = np.zeros(idx.size, dtype=bool)
            if constraints.min_force is not None:
                weak |= ~(iso >= constraints.min_force)
            if constraints.min_torque is not None:
                weak |= ~(np.min(tq, axis=1) >= constraints.min_torque)
            fl[idx[weak]] |= _BIT["force"]
        fl[~good] |= _BIT["condition"] * (constraints.max_condition is not None)
        fl[~good] |= _BIT["force"] * (constraints.min_force is not None or constraints.min_torque is not None)
        failed[start : start + m] = fl
        if progress is not None:
            progress(m)
    mask = 0
    for name in constraints.enabled():
        mask |= _BIT[name]
    return PoseEvaluation(poses=poses, failed=failed, enabled_mask=mask, forces=force_out, condition=cond)


def random_poses(grid: GridSpec, n: int, seed: int | None = 0) -> np.ndarray:
    """``n`` poses drawn uniformly inside the bounds of ``grid`` (its counts are ignored), shape (n, 4) [m, rad].

    For Monte-Carlo estimates with :func:`evaluate_poses` (the fraction of a box that passes, extents); the box
    and cube searches need the regular grid of :func:`analyse_workspace`.

    Parameters
    ----------
    grid : GridSpec
        Its bounds (x, y, z [m], θ [rad]) are used.
    n : int
        Number of poses (≥ 1).
    seed : int or None
        Seed of numpy's ``default_rng`` (None: fresh entropy).

    Returns
    -------
    numpy.ndarray, shape (n, 4)
        Poses (x, y, z [m], θ [rad]).
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"number of random poses must be a positive integer, got {n!r}")
    if n * _BYTES_PER_POSE > _available_memory() // 2:
        raise InputError(f"{n:,} random poses need about {n * _BYTES_PER_POSE / 2**30:.1f} GiB, more than half the free memory")
    rng = np.random.default_rng(seed)
    lo = np.array([grid.x[0], grid.y[0], grid.z[0], grid.theta[0]])
    hi = np.array([grid.x[1], grid.y[1], grid.z[1], grid.theta[1]])
    return lo + rng.random((n, 4)) * (hi - lo)

