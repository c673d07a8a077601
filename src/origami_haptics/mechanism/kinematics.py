"""Inverse and forward kinematics, Jacobian and singularity measures of the 4-DoF parallel mechanism.

Pose p = (x, y, z, θ) of the tactor centre D in the base frame [m, m, m, rad]; leg angles q (4,) [rad].
Kinematic chain (paper eqs. 1-5, Appendix A; docs/device-facts.md §1):

    A_i = P_i + L (cos φ_i cos q_i, sin φ_i cos q_i, −sin q_i)
    B_i = D + C_i + σy_i (h/2) (−sin θ, cos θ, 0)
    f_i(p, q) = |B_i − A_i|² − l² = 0

Every function takes any leading batch shape; the formulas themselves live once, in the compiled kernels of
:mod:`origami_haptics.mechanism._kernels`, which these functions check arguments for and call.

Examples
--------
>>> import numpy as np, origami_haptics as oh
>>> m = oh.default_model()
>>> q = oh.ik(m, [0.0, 0.0, -0.021, 0.0])
>>> np.round(np.degrees(q), 4)
array([45.6976, 45.6976, 45.6976, 45.6976])
>>> np.allclose(oh.fk(m, q), [0.0, 0.0, -0.021, 0.0], atol=1e-12)
True
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics.mechanism.compiled import compiled
from origami_haptics.mechanism._status import IKSolution, LegStatus
from origami_haptics.mechanism import _kernels as K
from origami_haptics._util.checks import as_vectors
from origami_haptics.errors import ForwardKinematicsError

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel, Geometry

__all__ = [
    "LegStatus",
    "IKSolution",
    "FKSolutions",
    "SingularityMeasures",
    "ik",
    "solve_ik",
    "fk",
    "fk_all",
    "fk_all_batch",
    "fk_track",
    "FKTracker",
    "jacobian",
    "jacobian_motor",
    "constraint_residuals",
    "constraint_values",
    "constraint_jacobians",
    "singularity_measures",
    "condition_number",
    "distance_to_singularity",
    "check_jacobians",
    "assembly_sign",
    "pose_distance",
]


# --------------------------------------------------------------------------------------------------------------
# Points of the chain


def _flat(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(x.reshape(-1, 4), dtype=float)


def pose_distance(geom: "Geometry", a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance [m] between poses, with θ turned into a length by the plate's rotation lever h/2."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d = np.concatenate([d[..., :3], (geom.rotation_length * _wrap(d[..., 3]))[..., None]], axis=-1)
    return np.linalg.norm(d, axis=-1)


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


# --------------------------------------------------------------------------------------------------------------
# Inverse kinematics


def solve_ik(model: "DeviceModel", pose: object, *, limits: bool = True, mode: bool = True) -> IKSolution:
    """Closed-form inverse kinematics for every pose and leg at once, with a status per leg.

    Per leg, with v = B_i − P_i (docs/device-facts.md §1, the paper's eq. 8 with its two typos corrected):
    I sin q + J cos q + K = 0, I = 2 L v_z, J = −2 L (v_x cos φ_i + v_y sin φ_i), K = L² − l² + |v|².
    Writing I sin q + J cos q = R cos(q − α) with R = √(I² + J²), α = atan2(I, J) gives
    q = α ± arccos(−K/R); the working branch is the '+' root, which lies in (0°, 90°) over the working region
    (the arm points outward), the other root being its mirror above 90°. No division by K − J as in the
    published tan-half-angle form, so no special case where K = J.

    Parameters
    ----------
    model : DeviceModel
    pose : array_like, shape (..., 4)
        Poses (x, y, z, θ) [m, m, m, rad].
    limits : bool
        Check the model's leg-angle limits (default). With False only geometric reach is checked.
    mode : bool
        Check that the pose is in the device's assembly mode, i.e. det A has the sign it has at the home pose
        (default). A pose beyond the parallel singularity can have valid leg angles, but the mechanism cannot get
        there from its assembly without passing the singularity.

    Returns
    -------
    IKSolution
    """
    pose = as_vectors(pose, "pose")
    q, status, _ = _ik_raw(model, pose, limits, mode)
    return IKSolution(pose=pose, q=q, status=status, limits_checked=limits)


def _ik_raw(model: "DeviceModel", pose: np.ndarray, limits: bool, mode: bool) -> tuple[np.ndarray, np.ndarray, int]:
    flat = _flat(pose)
    q = np.empty(flat.shape)
    status = np.empty(flat.shape, dtype=np.int8)
    bad = K.ik_into(compiled(model).geometry, flat, compiled(model).ik_opts(limits, mode), q, status)
    return q.reshape(pose.shape), status.reshape(pose.shape), bad


def ik(model: "DeviceModel", pose: object, *, limits: bool = True, mode: bool = True, return_mask: bool = False):
    """Leg angles [rad] that put the tactor at ``pose``.

    Parameters
    ----------
    model : DeviceModel
    pose : array_like, shape (..., 4)
        (x, y, z, θ) [m, m, m, rad].
    limits : bool
        Enforce the model's leg-angle limits (default True).
    mode : bool
        Refuse poses beyond the parallel singularity, outside the device's assembly mode (default True).
    return_mask : bool
        If True, return ``(q, reachable)`` instead of raising: ``reachable`` (...) is False where any leg fails,
        and ``q`` is NaN for legs that cannot reach (never a stale or made-up number).

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Leg angles [rad] (or the tuple described above).

    Raises
    ------
    UnreachableError
        Naming the pose, the leg and the reason, when any pose is unreachable and ``return_mask`` is False.
    ValueError
        Wrong shape or non-finite input.
    """
    pose = as_vectors(pose, "pose")
    q, status, bad = _ik_raw(model, pose, limits, mode)
    if return_mask:
        return q, np.all(status == LegStatus.OK, axis=-1)
    if bad:
        IKSolution(pose=pose, q=q, status=status, limits_checked=limits).raise_if_unreachable()
    return q


# --------------------------------------------------------------------------------------------------------------
# Constraints and Jacobians


def constraint_residuals(model: "DeviceModel", pose: object, q: object) -> np.ndarray:
    """|B_i − A_i| − l per leg [m], shape (..., 4): zero when pose and q are consistent (loop closure)."""
    f = constraint_values(model, pose, q)
    l = model.geometry.rod_length
    return np.sqrt(f + l * l) - l


def constraint_values(model: "DeviceModel", pose: object, q: object) -> np.ndarray:
    """f_i = |B_i − A_i|² − l² per leg [m²], shape (..., 4) (paper eq. 6)."""
    return _system(model, pose, q)[0]


def _system(model: "DeviceModel", pose: object, q: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    pose = as_vectors(pose, "pose")
    q = as_vectors(q, "q")
    shape = np.broadcast_shapes(pose.shape, q.shape)
    pose, q = np.broadcast_to(pose, shape), np.broadcast_to(q, shape)
    n = int(np.prod(shape[:-1]))
    f, A, B = np.empty((n, 4)), np.empty((n, 4, 4)), np.empty((n, 4))
    K.system_into(compiled(model).geometry, _flat(pose), _flat(q), f, A, B)
    return f.reshape(shape), A.reshape(shape + (4,)), B.reshape(shape)


def constraint_jacobians(model: "DeviceModel", pose: object, q: object) -> tuple[np.ndarray, np.ndarray]:
    """The parallel-robot form A ṗ = B q̇ of the velocity constraint (derivative of f_i = |B_i − A_i|² − l²).

    Returns
    -------
    A : numpy.ndarray, shape (..., 4, 4)
        ∂f/∂p: rows 2 (B_i − A_i)ᵀ [I₃, ∂B_i/∂θ] [m, m²/rad].
    B : numpy.ndarray, shape (..., 4)
        Diagonal of −∂f/∂q: 2 (B_i − A_i) · ∂A_i/∂q_i [m²/rad].
    """
    _, A, B = _system(model, pose, q)
    return A, B


def check_jacobians(model: "DeviceModel", pose: object, h: float = 1e-7) -> dict[str, float]:
    """Compare the analytic Jacobians at ``pose`` with central finite differences (a self-check, as MuJoCo has).

    Returns the largest relative errors of ∂f/∂p (A), ∂f/∂q (B) and dp/dq (J, differences of IK), each
    relative to the largest entry of the analytic matrix. Values near 1e-8 or below mean the analytic forms agree.
    """
    pose = as_vectors(pose, "pose").reshape(4)
    q = ik(model, pose, limits=False, mode=False)
    A, B = constraint_jacobians(model, pose, q)
    eye = np.eye(4)
    fA = np.column_stack(
        [(constraint_values(model, pose + h * e, q) - constraint_values(model, pose - h * e, q)) / (2 * h) for e in eye]
    )
    fB = -np.column_stack(
        [(constraint_values(model, pose, q + h * e) - constraint_values(model, pose, q - h * e)) / (2 * h) for e in eye]
    )
    J = jacobian(model, pose, q)
    # dq/dp by differences of IK, inverted: independent of A and B
    dqdp = np.column_stack(
        [(ik(model, pose + h * e, limits=False, mode=False) - ik(model, pose - h * e, limits=False, mode=False)) / (2 * h)
         for e in eye]
    )
    J_fd = np.linalg.inv(dqdp)
    return {
        "A": float(np.max(np.abs(A - fA)) / np.max(np.abs(A))),
        "B": float(np.max(np.abs(np.diag(B) - fB)) / np.max(np.abs(B))),
        "J": float(np.max(np.abs(J - J_fd)) / np.max(np.abs(J))),
    }


def _q_for(model: "DeviceModel", pose: np.ndarray, q: object | None) -> np.ndarray:
    if q is None:
        return ik(model, pose, limits=False, mode=False)
    return as_vectors(q, "q")


def jacobian(model: "DeviceModel", pose: object, q: object | None = None) -> np.ndarray:
    """dp/dq at ``pose`` [m/rad, rad/rad], shape (..., 4, 4): J = A⁻¹ B from A ṗ = B q̇ (analytic).

    Parameters
    ----------
    pose : array_like, shape (..., 4)
        (x, y, z, θ) [m, rad].
    q : array_like, optional
        The leg angles at ``pose`` if already known (saves an IK); otherwise IK on the working branch.

    Raises
    ------
    UnreachableError
        A leg cannot reach ``pose``.
    numpy.linalg.LinAlgError
        Exactly at a parallel singularity (A singular), where dp/dq does not exist.
    """
    pose = as_vectors(pose, "pose")
    q = np.broadcast_to(_q_for(model, pose, q), pose.shape)
    flat = _flat(pose)
    J = np.empty((flat.shape[0], 4, 4))
    if K.jacobian_into(compiled(model).geometry, flat, _flat(q), J, np.empty(flat.shape[0])):
        raise np.linalg.LinAlgError("dp/dq does not exist at a parallel singularity (det A = 0)")
    return J.reshape(pose.shape + (4,))


def jacobian_motor(model: "DeviceModel", pose: object, q: object | None = None) -> np.ndarray:
    """dp/dψ [m/rad], shape (..., 4, 4): dp/dq · diag(dq/dψ) through the four-bar."""
    from origami_haptics.mechanism.fourbar import motor_angle_rate

    pose = as_vectors(pose, "pose")
    q = _q_for(model, pose, q)
    return jacobian(model, pose, q) / motor_angle_rate(model, q)[..., None, :]


# --------------------------------------------------------------------------------------------------------------
# Singularities


@dataclass(frozen=True)
class SingularityMeasures:
    """Singularity measures at a batch of poses (all dimensionless, see :func:`singularity_measures`)."""

    det_A: np.ndarray
    det_B: np.ndarray
    condition: np.ndarray


def _normalised_A(model: "DeviceModel", A: np.ndarray) -> np.ndarray:
    # Rows divided by 2l (unit rod directions), the θ column by h/2: det is then dimensionless, ±1 at best.
    g = model.geometry
    return A / (2 * g.rod_length) * np.array([1.0, 1.0, 1.0, 1.0 / g.rotation_length])


def singularity_measures(model: "DeviceModel", pose: object, q: object | None = None) -> SingularityMeasures:
    """Parallel and serial singularity measures.

    Returns
    -------
    SingularityMeasures
        ``det_A``: det of A with rows divided by 2l and the θ column by the characteristic length h/2
        (zero at a parallel singularity: the plate gains a freedom). ``det_B``: product of B_ii/(2 l L)
        (zero at a serial singularity: a leg at full stretch or fold). ``condition``: 2-norm condition number of
        S·J with S = diag(1, 1, 1, h/2), i.e. the rotation row turned into the displacement of a plate corner;
        ∞ at a singularity.
    """
    pose = as_vectors(pose, "pose")
    q = _q_for(model, pose, q)
    g = model.geometry
    A, B = constraint_jacobians(model, pose, q)
    det_a = np.linalg.det(_normalised_A(model, A))
    det_b = np.prod(B / (2 * g.rod_length * g.arm_length), axis=-1)
    cond = condition_number(model, pose, q)
    return SingularityMeasures(det_A=det_a, det_B=det_b, condition=cond)


def condition_number(model: "DeviceModel", pose: object, q: object | None = None) -> np.ndarray:
    """2-norm condition number of diag(1, 1, 1, h/2)·J at each pose (∞ at a singularity), shape (...)."""
    pose = as_vectors(pose, "pose")
    q = np.broadcast_to(_q_for(model, pose, q), pose.shape)
    flat = _flat(pose)
    J = np.empty((flat.shape[0], 4, 4))
    K.jacobian_into(compiled(model).geometry, flat, _flat(q), J, np.empty(flat.shape[0]))
    out = np.empty(flat.shape[0])
    K.condition_into(J, np.array([1.0, 1.0, 1.0, model.geometry.rotation_length]), out)
    return np.where(np.isfinite(out), out, np.inf).reshape(pose.shape[:-1])


def assembly_sign(model: "DeviceModel") -> float:
    """Sign of det A at the model's home pose: the device's assembly mode (+1 or −1).

    Derived once per model by :func:`origami_haptics.mechanism.compiled.compiled` (the model itself stores nothing).
    """
    return compiled(model).assembly_sign


@dataclass(frozen=True)
class SingularityDistance:
    """Result of :func:`distance_to_singularity`.

    Attributes
    ----------
    distance : float
        Distance [m] in task space, θ weighted by h/2, to the singular pose found.
    pose : numpy.ndarray
        The singular pose (det A = 0) reached by the projection [m, rad].
    converged : bool
        True if the projection reached |det Â| < tol; otherwise ``distance`` is the first-order estimate
        |det Â| / |∇ det Â| and ``pose`` the last iterate.
    """

    distance: float
    pose: np.ndarray
    converged: bool


def distance_to_singularity(
    model: "DeviceModel", pose: object, *, tol: float = 1e-9, max_iter: int = 100, max_step: float = 1e-3
) -> SingularityDistance:
    """Distance from ``pose`` to the nearest parallel singularity (det A = 0), locally.

    Damped Newton projection onto the surface det Â(p) = 0 in the weighted coordinates (x, y, z, (h/2) θ):
    each step p ← p − det Â ∇det Â / |∇det Â|², capped at ``max_step`` [m] and halved while it would leave the
    reachable set, converges to a point of the surface near the foot of the perpendicular from ``pose``. The
    gradient is taken by central differences (det Â passes through IK, so an analytic one would need the second
    derivatives of the whole chain). Leg-angle limits are ignored: the singularity is a property of the geometry.

    Parameters
    ----------
    pose : array_like, shape (4,)
        (x, y, z, θ) [m, rad].
    tol : float
        |det Â| at which the projection stops.
    """
    p0 = as_vectors(pose, "pose").reshape(4)
    lc = model.geometry.rotation_length
    scale = np.array([1.0, 1.0, 1.0, lc])

    def det_at(y: np.ndarray) -> np.ndarray:
        p = y / scale
        sol = solve_ik(model, p, limits=False, mode=False)
        ok = np.all(sol.status == LegStatus.OK, axis=-1)
        A, _ = constraint_jacobians(model, p, np.where(np.isnan(sol.q), 0.0, sol.q))
        with np.errstate(invalid="ignore"):
            d = np.linalg.det(_normalised_A(model, A))
        return np.where(ok, d, np.nan)

    y = p0 * scale
    h = 1e-7
    offsets = np.vstack([np.eye(4), -np.eye(4)]) * h
    first = None
    d = float(det_at(y))
    for _ in range(max_iter):
        vals = det_at(y + offsets)
        grad = (vals[:4] - vals[4:]) / (2 * h)
        if not (np.isfinite(d) and np.all(np.isfinite(grad))) or not np.any(grad):
            break
        if first is None:
            first = abs(d) / np.linalg.norm(grad)
        if abs(d) < tol:
            return SingularityDistance(float(np.linalg.norm(y - p0 * scale)), y / scale, True)
        step = d * grad / (grad @ grad)
        n = np.linalg.norm(step)
        if n > max_step:
            step *= max_step / n
        for _ in range(30):
            d_new = float(det_at(y - step))
            if np.isfinite(d_new) and abs(d_new) < abs(d) + tol:
                break
            step = step / 2
        else:
            break
        y, d = y - step, d_new
    est = first if first is not None else np.inf
    return SingularityDistance(float(est), y / scale, False)


# --------------------------------------------------------------------------------------------------------------
# Forward kinematics: all solutions


@dataclass(frozen=True)
class FKSolutions:
    """Every real forward-kinematics solution for a batch of leg-angle vectors.

    Attributes
    ----------
    poses : numpy.ndarray, shape (..., 8, 4)
        Solutions sorted by z (lowest first), padded with NaN after ``count`` entries.
    count : numpy.ndarray of int, shape (...)
        Number of real solutions.
    residual : numpy.ndarray, shape (..., 8)
        Largest leg-constraint residual | |B_i − A_i| − l | [m] of each solution (NaN in the padding).
    """

    poses: np.ndarray
    count: np.ndarray
    residual: np.ndarray

    def solutions(self, index: tuple[int, ...] = ()) -> np.ndarray:
        """The (n, 4) solutions of the q at ``index``."""
        n = int(self.count[index])
        return self.poses[index][:n]


#: Residual [m] a forward-kinematics solution must meet on every leg constraint.
FK_RESIDUAL_TOL = K.FK_RESIDUAL_TOL
_MAX_SOL = K.MAX_SOL


def fk_polynomial(model: "DeviceModel", q: object) -> np.ndarray:
    """Coefficients (ascending, t⁰..t⁸) of the degree-8 polynomial in t = tan(θ/2) (paper eq. 12), lengths / L.

    See ``tools/derive_fk_coefficients.py`` for the derivation. Shape (..., 9).
    """
    qa = as_vectors(q, "q")
    flat = _flat(qa)
    out = np.empty((flat.shape[0], 9))
    G = np.empty((4, 3))
    for k in range(flat.shape[0]):
        K.fk_polynomial(compiled(model).geometry, flat[k], G, out[k])
    return out.reshape(qa.shape[:-1] + (9,))


def newton_polish(
    model: "DeviceModel", pose: object, q: object, max_iter: int = 40, tol: float = 1e-15
) -> tuple[np.ndarray, np.ndarray]:
    """Newton on the four constraints for fixed q from each starting pose; returns (poses, residual [m])."""
    pose = as_vectors(pose, "pose")
    q = np.broadcast_to(as_vectors(q, "q"), pose.shape)
    out, res = K.newton_batch(compiled(model).geometry, _flat(pose), _flat(q), int(max_iter), float(tol))
    return out.reshape(pose.shape), res.reshape(pose.shape[:-1])


def fk_all_batch(model: "DeviceModel", q: object) -> FKSolutions:
    """Every real forward-kinematics solution for each leg-angle vector of a batch.

    Method: the degree-8 polynomial in tan(θ/2) (paper eq. 12, derived without dividing by det U, see
    ``tools/derive_fk_coefficients.py``); its real roots, as companion-matrix eigenvalues in tan(θ/2) and in
    cot(θ/2) so that θ near ±180° is as accurate as θ near 0; for each root, D from the linear system U X = b
    along its two well-determined directions plus the two points of the sphere |X| = l along the third (which is
    how the mirror-image pair of the symmetric pose q1 = q2 = q3 = q4, where det U ≡ 0, is recovered); each
    candidate polished by Newton on the four leg constraints, kept if every residual is ≤ ``FK_RESIDUAL_TOL``
    (1e-9 m), and de-duplicated.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Leg angles [rad].

    Returns
    -------
    FKSolutions
    """
    qa = as_vectors(q, "q")
    out, res, _, count = K.fk_all_batch(compiled(model).geometry, _flat(qa))
    batch = qa.shape[:-1]
    return FKSolutions(
        poses=out.reshape(batch + (_MAX_SOL, 4)), count=count.reshape(batch), residual=res.reshape(batch + (_MAX_SOL,))
    )


def fk_all(model: "DeviceModel", q: object) -> np.ndarray:
    """Every real pose with leg angles ``q``: shape (n, 4), sorted by z, lowest first.

    Parameters
    ----------
    q : array_like, shape (4,)
        Leg angles [rad]. For many q at once use :func:`fk_all_batch`.

    Returns
    -------
    numpy.ndarray, shape (n, 4)
        Poses (x, y, z, θ) [m, rad]; each meets every leg constraint to 1e-9 m. n may be 0.
    """
    qa = as_vectors(q, "q")
    if qa.ndim != 1:
        raise ValueError(f"fk_all takes one leg-angle vector of shape (4,), got {qa.shape}; use fk_all_batch")
    out = np.empty((_MAX_SOL, 4))
    n = K.fk_all_one(compiled(model).geometry, qa, out, np.empty(_MAX_SOL), np.empty(_MAX_SOL))
    return out[:n].copy()


def fk(model: "DeviceModel", q: object, guess: object | None = None) -> np.ndarray:
    """The pose of the device for leg angles ``q``.

    Without ``guess``: the solution in the device's assembly mode (the same sign of det A as at the home pose,
    which puts the plate below the parallel singularity); if several share that sign, the one nearest the home
    pose. With ``guess``: the solution nearest to ``guess`` (distance with θ weighted by h/2), in any mode.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Leg angles [rad].
    guess : array_like, shape (..., 4), optional
        Pose near the wanted solution [m, rad].

    Raises
    ------
    ForwardKinematicsError
        No real solution (or none in the device's assembly mode).
    """
    qa = as_vectors(q, "q")
    if guess is None:
        ref = np.broadcast_to(np.array(model.limits.home_pose), qa.shape)
    else:
        ref = np.broadcast_to(as_vectors(guess, "guess"), qa.shape)
    flat = _flat(qa)
    out = np.empty(flat.shape)
    missing = K.fk_pick_into(compiled(model).geometry, flat, _flat(ref), compiled(model).assembly_sign, guess is None, out)
    if missing >= 0:
        idx = tuple(int(i) for i in np.unravel_index(missing, qa.shape[:-1])) if qa.ndim > 1 else ()
        mode = "" if guess is not None else " in the device's assembly mode"
        raise ForwardKinematicsError(
            f"no real pose{mode} for leg angles {np.round(np.degrees(qa[idx]), 6).tolist()}°"
            + (f" (batch index {idx})" if idx else "")
        )
    return out.reshape(qa.shape)


# --------------------------------------------------------------------------------------------------------------
# Forward kinematics: tracking


class TrackStatus(enum.IntEnum):
    """How :func:`fk_track` obtained its answer."""

    NEWTON = 0
    FALLBACK = 1  # Newton failed or would have changed assembly mode: solved by the polynomial instead


def fk_track(
    model: "DeviceModel", q: object, previous: object, *, max_iter: int = 8, tol: float = 1e-13
) -> tuple[np.ndarray, TrackStatus]:
    """Pose for leg angles ``q`` by Newton from the previous pose: the real-time forward kinematics.

    Newton on the four leg constraints with the analytic ∂f/∂p, warm-started at ``previous``. Accepted when the
    step falls below ``tol`` [m] within ``max_iter`` iterations, every residual is ≤ 1e-9 m and det A keeps the
    sign it had at ``previous`` (no jump to another assembly mode); otherwise falls back to the polynomial
    (:func:`fk` with ``guess=previous``).

    Parameters
    ----------
    q : array_like, shape (4,)
        Leg angles [rad].
    previous : array_like, shape (4,)
        Last known pose [m, rad].

    Returns
    -------
    pose : numpy.ndarray, shape (4,)
    status : TrackStatus
    """
    qa = as_vectors(q, "q").reshape(4)
    p0 = as_vectors(previous, "previous").reshape(4)
    out = np.empty(4)
    if K.track(compiled(model).geometry, qa, p0, int(max_iter), float(tol), out):
        return out, TrackStatus.NEWTON
    return fk(model, qa, guess=p0), TrackStatus.FALLBACK


class FKTracker:
    """Stateful real-time forward kinematics: remembers the last pose and counts fallbacks.

    Examples
    --------
    >>> import origami_haptics as oh
    >>> m = oh.default_model()
    >>> tr = oh.FKTracker(m, m.limits.home_pose)
    >>> pose = tr.update(oh.ik(m, [0.001, 0.0, -0.030, 0.0]))
    """

    def __init__(self, model: "DeviceModel", pose: object) -> None:
        self.model = model
        self.pose = as_vectors(pose, "pose").reshape(4).copy()
        self.fallbacks = 0
        self.updates = 0

    def update(self, q: object) -> np.ndarray:
        """Pose [m, rad] for leg angles ``q`` [rad], tracked from the previous one."""
        pose, status = fk_track(self.model, q, self.pose)
        self.updates += 1
        self.fallbacks += int(status == TrackStatus.FALLBACK)
        self.pose = pose
        return pose.copy()
