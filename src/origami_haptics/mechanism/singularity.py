"""Singularities of the mechanism: parallel (det A = 0, the plate gains a freedom) and serial (det B = 0, a leg at
full stretch or fold), conditioning, the assembly mode and the distance to the nearest parallel singularity."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics.mechanism import _args
from origami_haptics.mechanism import _singularity_kernels as SK
from origami_haptics.mechanism._core import ik_raw, jacobian_raw, pose_q, system_raw
from origami_haptics.mechanism._status import LegStatus
from origami_haptics.mechanism.compiled import compiled

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = [
    "SingularityMeasures",
    "SingularityDistance",
    "singularity_measures",
    "condition_number",
    "distance_to_singularity",
    "assembly_sign",
]


@dataclass(frozen=True)
class SingularityMeasures:
    """Singularity measures at a batch of poses (all dimensionless, see :func:`singularity_measures`).

    Attributes
    ----------
    det_A : numpy.ndarray, shape (...)
        Normalised det A (zero at a parallel singularity).
    det_B : numpy.ndarray, shape (...)
        Normalised det B (zero at a serial singularity).
    condition : numpy.ndarray, shape (...)
        2-norm condition number of diag(1, 1, 1, h/2)·J (∞ at a singularity).
    """

    det_A: np.ndarray
    det_B: np.ndarray
    condition: np.ndarray

    def to_dict(self) -> dict[str, object]:
        """The measures as JSON-ready lists (all dimensionless).

        Returns
        -------
        dict
            ``det_A``, ``det_B``, ``condition`` as (nested) lists; an infinite condition number becomes None.
        """
        cond = np.where(np.isfinite(self.condition), self.condition, np.nan)
        return {
            "det_A": np.asarray(self.det_A).tolist(),
            "det_B": np.asarray(self.det_B).tolist(),
            "condition": [None if np.isnan(c) else c for c in np.ravel(cond).tolist()]
            if np.ndim(cond) else (None if np.isnan(cond) else float(cond)),
        }


def _normalised_A(model: "DeviceModel", A: np.ndarray) -> np.ndarray:
    # Rows divided by 2l (unit rod directions), the θ column by h/2: det is then dimensionless and of order one
    # (|det| ≤ 4 by Hadamard: each row is a unit vector plus a θ entry of magnitude ≤ 1).
    g = model.geometry
    return A / (2 * g.rod_length) * np.array([1.0, 1.0, 1.0, 1.0 / g.rotation_length])


def _condition(model: "DeviceModel", pose: np.ndarray, q: np.ndarray) -> np.ndarray:
    J, _ = jacobian_raw(model, pose, q)
    Jf = np.ascontiguousarray(J.reshape(-1, 4, 4))
    out = np.empty(Jf.shape[0])
    SK.condition_into(Jf, np.array([1.0, 1.0, 1.0, model.geometry.rotation_length]), out)
    return np.where(np.isfinite(out), out, np.inf).reshape(pose.shape[:-1])


def singularity_measures(model: "DeviceModel", pose: object, q: object | None = None) -> SingularityMeasures:
    """Parallel and serial singularity measures.

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : array_like, shape (..., 4)
        (x, y, z, θ) [m, m, m, rad].
    q : array_like, shape (..., 4), optional
        Leg angles at ``pose`` [rad] if known; otherwise IK on the working branch.

    Returns
    -------
    SingularityMeasures
        ``det_A``: det of A with rows divided by 2l and the θ column by the characteristic length h/2
        (zero at a parallel singularity: the plate gains a freedom). ``det_B``: product of B_ii/(2 l L)
        (zero at a serial singularity: a leg at full stretch or fold). ``condition``: 2-norm condition number of
        S·J with S = diag(1, 1, 1, h/2), i.e. the rotation row turned into the displacement of a plate corner;
        ∞ at a singularity.
    """
    pose, q = pose_q(model, pose, q)
    g = model.geometry
    _, A, B = system_raw(model, pose, q)
    det_a = np.linalg.det(_normalised_A(model, A))
    det_b = np.prod(B / (2 * g.rod_length * g.arm_length), axis=-1)
    return SingularityMeasures(det_A=det_a, det_B=det_b, condition=_condition(model, pose, q))


def condition_number(model: "DeviceModel", pose: object, q: object | None = None) -> np.ndarray:
    """2-norm condition number of diag(1, 1, 1, h/2)·J at each pose.

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : array_like, shape (..., 4)
        (x, y, z, θ) [m, m, m, rad].
    q : array_like, shape (..., 4), optional
        Leg angles at ``pose`` [rad] if known.

    Returns
    -------
    numpy.ndarray, shape (...)
        Condition number (dimensionless, ≥ 1; ∞ at a singularity).
    """
    return _condition(model, *pose_q(model, pose, q))


def assembly_sign(model: "DeviceModel") -> float:
    """Sign of det A at the model's home pose: the device's assembly mode.

    Derived once per model by :func:`origami_haptics.mechanism.compiled.compiled` (the model itself stores nothing).

    Parameters
    ----------
    model : DeviceModel
        The device.

    Returns
    -------
    float
        +1.0 or −1.0.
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
        The singular pose (det A = 0) reached by the projection [m, m, m, rad].
    converged : bool
        True if the projection reached |det Â| < tol; otherwise ``distance`` is the first-order estimate
        |det Â| / |∇ det Â| and ``pose`` the last iterate.
    """

    distance: float
    pose: np.ndarray
    converged: bool

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form in the paper's units.

        Returns
        -------
        dict
            ``distance_mm``, ``pose`` as ``x_mm``, ``y_mm``, ``z_mm``, ``theta_deg``, and ``converged``.
        """
        x, y, z, th = (float(v) for v in self.pose)
        return {
            "distance_mm": self.distance * 1e3,
            "pose": {"x_mm": x * 1e3, "y_mm": y * 1e3, "z_mm": z * 1e3, "theta_deg": float(np.degrees(th))},
            "converged": bool(self.converged),
        }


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
    model : DeviceModel
        The device.
    pose : array_like, shape (4,)
        (x, y, z, θ) [m, m, m, rad].
    tol : float
        |det Â| (dimensionless) at which the projection stops.
    max_iter : int
        Largest number of projection steps.
    max_step : float
        Largest step [m, θ weighted by h/2].

    Returns
    -------
    SingularityDistance
        The distance [m], the singular pose reached and whether the projection converged.
    """
    p0 = _args.poses(pose).reshape(4)
    lc = model.geometry.rotation_length
    scale = np.array([1.0, 1.0, 1.0, lc])

    def det_at(y: np.ndarray) -> np.ndarray:
        p = y / scale
        q, status, _ = ik_raw(model, p, False, False)
        ok = np.all(status == LegStatus.OK, axis=-1)
        _, A, _ = system_raw(model, p, np.where(np.isnan(q), 0.0, q))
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
