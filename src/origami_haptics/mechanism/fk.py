"""Forward kinematics: every real pose for given leg angles (the degree-8 polynomial), and the device's own one.

The polynomial in t = tan(θ/2) (paper eq. 12) is derived without dividing by det U by
``tools/derive_fk_coefficients.py``; the compiled kernels find its real roots, recover D for each and polish every
candidate by Newton on the four leg constraints (docs/device-facts.md §1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics.errors import InputError
from origami_haptics.mechanism import _args
from origami_haptics.mechanism import _chain_kernels as CH
from origami_haptics.mechanism import _fk_kernels as FK
from origami_haptics.mechanism._args import flat
from origami_haptics.mechanism._core import fk_pick
from origami_haptics.mechanism.compiled import compiled

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["FKSolutions", "FK_RESIDUAL_TOL", "fk", "fk_all", "fk_all_batch", "fk_polynomial", "newton_polish"]

#: Residual [m] a forward-kinematics solution must meet on every leg constraint.
FK_RESIDUAL_TOL = CH.FK_RESIDUAL_TOL
_MAX_SOL = FK.MAX_SOL
_F64 = np.dtype(np.float64)
# fk_all's fast path runs per tick in real-time callers; names bound here save a module lookup each (~20 ns)
_ndarray, _empty, _fk_all_checked = np.ndarray, np.empty, FK.fk_all_checked


@dataclass(frozen=True)
class FKSolutions:
    """Every real forward-kinematics solution for a batch of leg-angle vectors.

    Attributes
    ----------
    poses : numpy.ndarray, shape (..., 8, 4)
        Solutions (x, y, z, θ) [m, m, m, rad] sorted by z (lowest first), padded with NaN after ``count`` entries.
    count : numpy.ndarray of int, shape (...)
        Number of real solutions.
    residual : numpy.ndarray, shape (..., 8)
        Largest leg-constraint residual | |B_i − A_i| − l | [m] of each solution (NaN in the padding).
    """

    poses: np.ndarray
    count: np.ndarray
    residual: np.ndarray

    def solutions(self, index: tuple[int, ...] = ()) -> np.ndarray:
        """The solutions of the leg-angle vector at ``index``.

        Parameters
        ----------
        index : tuple of int
            Index into the batch (empty for a single q).

        Returns
        -------
        numpy.ndarray, shape (n, 4)
            The n real poses [m, m, m, rad], lowest first.
        """
        n = int(self.count[index])
        return self.poses[index][:n]

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form in the paper's units.

        Returns
        -------
        dict
            ``count`` and, per leg-angle vector, ``solutions`` as lists of {x_mm, y_mm, z_mm, theta_deg,
            residual_m}.
        """
        flat_count = np.ravel(self.count)
        poses = self.poses.reshape(-1, _MAX_SOL, 4)
        res = self.residual.reshape(-1, _MAX_SOL)
        out = []
        for k, n in enumerate(flat_count.tolist()):
            out.append([
                {"x_mm": p[0] * 1e3, "y_mm": p[1] * 1e3, "z_mm": p[2] * 1e3, "theta_deg": float(np.degrees(p[3])),
                 "residual_m": float(r)}
                for p, r in zip(poses[k, :n].tolist(), res[k, :n].tolist())
            ])
        return {"count": np.asarray(self.count).tolist(), "solutions": out if self.count.ndim else out[0]}


def fk_polynomial(model: "DeviceModel", q: object) -> np.ndarray:
    """Coefficients of the degree-8 polynomial in t = tan(θ/2) whose real roots are the FK solutions (paper eq. 12).

    Derived by ``tools/derive_fk_coefficients.py``.

    Parameters
    ----------
    model : DeviceModel
        The device.
    q : array_like, shape (..., 4)
        Leg angles [rad].

    Returns
    -------
    numpy.ndarray, shape (..., 9)
        Coefficients, ascending (t⁰..t⁸), computed with lengths divided by the arm length L (dimensionless).
    """
    qa = _args.leg_angles(model, q)
    fq = flat(qa)
    out = np.empty((fq.shape[0], 9))
    G = np.empty((4, 3))
    for k in range(fq.shape[0]):
        FK.fk_polynomial(compiled(model).geometry, fq[k], G, out[k])
    return out.reshape(qa.shape[:-1] + (9,))


def newton_polish(
    model: "DeviceModel", pose: object, q: object, max_iter: int = 40, tol: float = 1e-15
) -> tuple[np.ndarray, np.ndarray]:
    """Newton on the four leg constraints for fixed leg angles, from each starting pose.

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : array_like, shape (..., 4)
        Starting poses (x, y, z, θ) [m, m, m, rad].
    q : array_like, shape (..., 4)
        Leg angles [rad]; broadcast against ``pose``.
    max_iter : int
        Largest number of Newton steps.
    tol : float
        Step size [m, θ weighted by h/2] below which Newton stops.

    Returns
    -------
    poses : numpy.ndarray, shape (..., 4)
        The polished poses [m, m, m, rad].
    residual : numpy.ndarray, shape (...)
        Largest leg-constraint residual [m] of each.
    """
    pose = _args.poses(pose)
    q = np.broadcast_to(_args.leg_angles(model, q), pose.shape)
    out, res = FK.newton_batch(compiled(model).geometry, flat(pose), flat(q), int(max_iter), float(tol))
    return out.reshape(pose.shape), res.reshape(pose.shape[:-1])


def fk_all_batch(model: "DeviceModel", q: object) -> FKSolutions:
    """Every real forward-kinematics solution for each leg-angle vector of a batch.

    Method: the degree-8 polynomial in tan(θ/2) (paper eq. 12, derived without dividing by det U, see
    ``tools/derive_fk_coefficients.py``), whose real roots are isolated directly on the real line: t = tan(θ/2)
    for |θ| ≤ 90° and s = 1/t for the rest (θ = ±180° is then s = 0, an ordinary root), each cut into cells that a
    Taylor bound proves empty or proves to hold one root, found by bracketed Newton; double roots (the symmetric
    pose) are taken at their extremum (see ``_fk_roots.py``). For each root, D comes from the linear system U X = b
    along its two well-determined directions plus the two points of the sphere |X| = l along the third (which is how
    the mirror-image pair of the symmetric pose q1 = q2 = q3 = q4, where det U ≡ 0, is recovered); each candidate is
    polished by Newton on the four leg constraints, kept if every residual is ≤ ``FK_RESIDUAL_TOL`` (1e-9 m), and
    de-duplicated.

    Parameters
    ----------
    model : DeviceModel
        The device.
    q : array_like, shape (..., 4)
        Leg angles [rad].

    Returns
    -------
    FKSolutions
        Up to 8 poses [m, m, m, rad] per leg-angle vector, their count and residuals [m].

    Raises
    ------
    InputError
        Bad shape, non-finite, or a leg angle outside the mechanism's geometric range (degrees passed as radians?).
    """
    qa = _args.leg_angles(model, q)
    out, res, _, count = FK.fk_all_batch(compiled(model).geometry, flat(qa))
    batch = qa.shape[:-1]
    return FKSolutions(
        poses=out.reshape(batch + (_MAX_SOL, 4)), count=count.reshape(batch), residual=res.reshape(batch + (_MAX_SOL,))
    )


def fk_all(model: "DeviceModel", q: object) -> np.ndarray:
    """Every real pose with leg angles ``q``, sorted by z, lowest first.

    Parameters
    ----------
    model : DeviceModel
        The device.
    q : array_like, shape (4,)
        Leg angles [rad]. For many q at once use :func:`fk_all_batch`.

    Returns
    -------
    numpy.ndarray, shape (n, 4)
        Poses (x, y, z, θ) [m, m, m, rad]; each meets every leg constraint to 1e-9 m. n may be 0.

    Raises
    ------
    InputError
        Not one vector of 4, non-finite, or a leg angle outside the mechanism's geometric range.
    """
    c = compiled(model)
    if type(q) is _ndarray and q.dtype is _F64 and q.shape == (4,):
        # Fast path (the real-time case): the kernel checks finiteness and the leg range itself and answers −1
        # on a bad value, which then goes through the full check below for its message.
        out = _empty((_MAX_SOL, 4))
        lo, hi = c.leg_range
        n = _fk_all_checked(c.geometry, lo, hi, q, out)
        if n >= 0:
            return out[:n]
    out = np.empty((_MAX_SOL, 4))
    qa = _args.leg_angles(model, q)
    if qa.ndim != 1:
        raise InputError(f"fk_all takes one leg-angle vector of shape (4,), got {qa.shape}; use fk_all_batch")
    n = FK.fk_all_checked(c.geometry, -np.inf, np.inf, np.ascontiguousarray(qa), out)
    return out[:n]


def fk(model: "DeviceModel", q: object, guess: object | None = None) -> np.ndarray:
    """The pose of the device for leg angles ``q``.

    Without ``guess``: the solution in the device's assembly mode (the same sign of det A as at the home pose,
    which puts the plate below the parallel singularity); if several share that sign, the one nearest the home
    pose. With ``guess``: the solution nearest to ``guess`` (distance with θ weighted by h/2), in any mode.

    Parameters
    ----------
    model : DeviceModel
        The device.
    q : array_like, shape (..., 4)
        Leg angles [rad].
    guess : array_like, shape (..., 4), optional
        Pose near the wanted solution [m, m, m, rad].

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Poses (x, y, z, θ) [m, m, m, rad].

    Raises
    ------
    ForwardKinematicsError
        No real solution (or none in the device's assembly mode).
    InputError
        Bad shape, non-finite, a leg angle outside the mechanism's geometric range (``fk(m, [45.7] * 4)``:
        degrees passed as radians), or an implausible ``guess``.
    """
    qa = _args.leg_angles(model, q)
    ref = compiled(model).home_pose if guess is None else _args.poses(guess, "guess")
    if ref.shape != qa.shape:
        ref = np.broadcast_to(ref, qa.shape)
    return fk_pick(model, qa, ref, guess is None)

