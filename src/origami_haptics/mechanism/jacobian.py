"""Constraints and Jacobians of the mechanism: f(p, q) = 0, A ṗ = B q̇ and J = dp/dq = A⁻¹ B.

With r_i = B_i − A_i the leg constraint is f_i = |r_i|² − l² (paper eq. 6); A = ∂f/∂p has rows
2 r_iᵀ [I₃, ∂B_i/∂θ] and B = −∂f/∂q is diagonal, B_ii = 2 r_i · ∂A_i/∂q_i (docs/device-facts.md §1).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from origami_haptics.mechanism import _args
from origami_haptics.mechanism._core import fourbar_raw, ik_q, jacobian_raw, pose_q, raise_fourbar_open, system_raw

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = [
    "jacobian",
    "jacobian_motor",
    "constraint_residuals",
    "constraint_values",
    "constraint_jacobians",
    "check_jacobians",
]


def constraint_residuals(model: "DeviceModel", pose: object, q: object) -> np.ndarray:
    """Loop-closure residuals |B_i − A_i| − l per leg.

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : array_like, shape (..., 4)
        (x, y, z, θ) [m, m, m, rad].
    q : array_like, shape (..., 4)
        Leg angles [rad]; broadcast against ``pose``.

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Residuals [m]: zero where pose and q are consistent.
    """
    f = constraint_values(model, pose, q)
    l = model.geometry.rod_length
    return np.sqrt(f + l * l) - l


def constraint_values(model: "DeviceModel", pose: object, q: object) -> np.ndarray:
    """The constraint values f_i = |B_i − A_i|² − l² per leg (paper eq. 6).

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : array_like, shape (..., 4)
        (x, y, z, θ) [m, m, m, rad].
    q : array_like, shape (..., 4)
        Leg angles [rad]; broadcast against ``pose``.

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        f [m²].
    """
    return system_raw(model, *pose_q(model, pose, q))[0]


def constraint_jacobians(model: "DeviceModel", pose: object, q: object) -> tuple[np.ndarray, np.ndarray]:
    """The parallel-robot form A ṗ = B q̇ of the velocity constraint (derivative of f_i = |B_i − A_i|² − l²).

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : array_like, shape (..., 4)
        (x, y, z, θ) [m, m, m, rad].
    q : array_like, shape (..., 4)
        Leg angles [rad]; broadcast against ``pose``.

    Returns
    -------
    A : numpy.ndarray, shape (..., 4, 4)
        ∂f/∂p: rows 2 (B_i − A_i)ᵀ [I₃, ∂B_i/∂θ] [m, m²/rad].
    B : numpy.ndarray, shape (..., 4)
        Diagonal of −∂f/∂q: 2 (B_i − A_i) · ∂A_i/∂q_i [m²/rad].
    """
    _, A, B = system_raw(model, *pose_q(model, pose, q))
    return A, B


def jacobian(model: "DeviceModel", pose: object, q: object | None = None) -> np.ndarray:
    """dp/dq at ``pose``: J = A⁻¹ B from A ṗ = B q̇ (analytic).

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : array_like, shape (..., 4)
        (x, y, z, θ) [m, m, m, rad].
    q : array_like, shape (..., 4), optional
        The leg angles at ``pose`` [rad] if already known (saves an IK); otherwise IK on the working branch.

    Returns
    -------
    numpy.ndarray, shape (..., 4, 4)
        J [m/rad in the rows of x, y, z; rad/rad in the row of θ].

    Raises
    ------
    UnreachableError
        A leg cannot reach ``pose``.
    InputError
        Bad shape, non-finite or implausible pose (a unit slip), or a leg angle outside the mechanism's range.
    numpy.linalg.LinAlgError
        Exactly at a parallel singularity (A singular), where dp/dq does not exist.
    """
    J, singular = jacobian_raw(model, *pose_q(model, pose, q))
    if singular:
        raise np.linalg.LinAlgError("dp/dq does not exist at a parallel singularity (det A = 0)")
    return J


def jacobian_motor(model: "DeviceModel", pose: object, q: object | None = None) -> np.ndarray:
    """dp/dψ = dp/dq · diag(dq/dψ), the Jacobian with respect to the motor (gearhead output) angles.

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : array_like, shape (..., 4)
        (x, y, z, θ) [m, m, m, rad].
    q : array_like, shape (..., 4), optional
        The leg angles at ``pose`` [rad] if known.

    Returns
    -------
    numpy.ndarray, shape (..., 4, 4)
        dp/dψ [m/rad, rad/rad].

    Raises
    ------
    TransmissionError
        A four-bar cannot be assembled at the leg angles of ``pose``.
    """
    pose, q = pose_q(model, pose, q)
    J, singular = jacobian_raw(model, pose, q)
    if singular:
        raise np.linalg.LinAlgError("dp/dq does not exist at a parallel singularity (det A = 0)")
    _, rate, ok = fourbar_raw(model, q)
    if not ok.all():
        raise_fourbar_open(q, ~ok, "leg angle q")
    return J / rate[..., None, :]


def check_jacobians(model: "DeviceModel", pose: object, h: float = 1e-7) -> dict[str, float]:
    """Compare the analytic Jacobians at ``pose`` with central finite differences (a self-check, as MuJoCo has).

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : array_like, shape (4,)
        (x, y, z, θ) [m, m, m, rad].
    h : float
        Difference step [m, rad].

    Returns
    -------
    dict of str to float
        The largest relative errors of ∂f/∂p (``"A"``), ∂f/∂q (``"B"``) and dp/dq (``"J"``, from differences of
        IK), each relative to the largest entry of the analytic matrix. Near 1e-8 or below, the analytic forms
        agree.
    """
    pose = _args.poses(pose).reshape(4)
    q = ik_q(model, pose)
    _, A, B = system_raw(model, pose, q)
    eye = np.eye(4)

    def f(p: np.ndarray, qq: np.ndarray) -> np.ndarray:
        return system_raw(model, p, qq)[0]

    fA = np.column_stack([(f(pose + h * e, q) - f(pose - h * e, q)) / (2 * h) for e in eye])
    fB = -np.column_stack([(f(pose, q + h * e) - f(pose, q - h * e)) / (2 * h) for e in eye])
    J, _ = jacobian_raw(model, pose, q)
    # dq/dp by differences of IK, inverted: independent of A and B
    dqdp = np.column_stack([(ik_q(model, pose + h * e) - ik_q(model, pose - h * e)) / (2 * h) for e in eye])
    J_fd = np.linalg.inv(dqdp)
    return {
        "A": float(np.max(np.abs(A - fA)) / np.max(np.abs(A))),
        "B": float(np.max(np.abs(np.diag(B) - fB)) / np.max(np.abs(B))),
        "J": float(np.max(np.abs(J - J_fd)) / np.max(np.abs(J))),
    }
