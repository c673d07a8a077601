"""Inverse kinematics: the leg angles that put the tactor at a pose, closed form, for any batch of poses.

Pose p = (x, y, z, θ) of the tactor centre D in the base frame [m, m, m, rad]; leg angles q (4,) [rad].
Kinematic chain (paper eqs. 1-5, Appendix A; docs/device-facts.md §1):

    A_i = P_i + L (cos φ_i cos q_i, sin φ_i cos q_i, −sin q_i)
    B_i = D + C_i + σy_i (h/2) (−sin θ, cos θ, 0)
    f_i(p, q) = |B_i − A_i|² − l² = 0
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from origami_haptics.mechanism import _args
from origami_haptics.mechanism._core import ik_raw, wrap
from origami_haptics.mechanism._status import IKSolution, LegStatus

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel, Geometry

__all__ = ["LegStatus", "IKSolution", "ik", "solve_ik", "pose_distance"]


def pose_distance(geom: "Geometry", a: object, b: object) -> np.ndarray:
    """Distance between poses, with θ turned into a length by the plate's rotation lever h/2.

    Parameters
    ----------
    geom : Geometry
        The model's geometry (for h/2 [m]).
    a, b : array_like, shape (..., 4)
        Poses (x, y, z, θ) [m, m, m, rad]; broadcast against each other.

    Returns
    -------
    numpy.ndarray, shape (...)
        √(Δx² + Δy² + Δz² + ((h/2) Δθ)²) [m], Δθ wrapped to (−π, π].
    """
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d = np.concatenate([d[..., :3], (geom.rotation_length * wrap(d[..., 3]))[..., None]], axis=-1)
    return np.linalg.norm(d, axis=-1)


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
        The device.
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
        Leg angles [rad] and a :class:`LegStatus` per leg.

    Raises
    ------
    InputError
        Wrong shape, non-finite, or implausible (|x|, |y| or |z| > 0.2 m, |θ| > 2π: a unit slip).
    """
    pose = _args.poses(pose)
    q, status, _ = ik_raw(model, pose, limits, mode)
    return IKSolution(pose=pose, q=q, status=status, limits_checked=limits)


def ik(model: "DeviceModel", pose: object, *, limits: bool = True, mode: bool = True, return_mask: bool = False):
    """Leg angles [rad] that put the tactor at ``pose``.

    Parameters
    ----------
    model : DeviceModel
        The device.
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
    InputError
        Wrong shape, non-finite input, or a value no device can have (|x|, |y| or |z| > 0.2 m: millimetres?;
        |θ| > 2π: degrees?). A :class:`ValueError`.

    Examples
    --------
    >>> import numpy as np, origami_haptics as oh
    >>> m = oh.default_model()
    >>> np.round(np.degrees(oh.ik(m, [0.0, 0.0, -0.021, 0.0])), 4)
    array([45.6976, 45.6976, 45.6976, 45.6976])
    """
    pose = _args.poses(pose)
    q, status, bad = ik_raw(model, pose, limits, mode)
    if return_mask:
        return q, np.all(status == LegStatus.OK, axis=-1)
    if bad:
        IKSolution(pose=pose, q=q, status=status, limits_checked=limits).raise_if_unreachable()
    return q
