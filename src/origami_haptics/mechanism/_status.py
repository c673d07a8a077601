"""Leg status codes and the IK result type, shared by the kinematics and the compiled model's assembly checks."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from origami_haptics.errors import UnreachableError

__all__ = ["LegStatus", "IKSolution"]


class LegStatus(enum.IntEnum):
    """Why a leg can or cannot take a pose."""

    OK = 0
    OUT_OF_REACH = 1  # discriminant I² + J² − K² < 0: the rod cannot span the gap
    BELOW_LIMIT = 2
    ABOVE_LIMIT = 3
    BEYOND_SINGULARITY = 4  # set on every leg: each leg is fine, but det A has the other sign than at home


_REASONS = {
    LegStatus.OUT_OF_REACH: "cannot reach it (discriminant I² + J² − K² < 0)",
    LegStatus.BELOW_LIMIT: "would need an angle below the lower leg-angle limit",
    LegStatus.ABOVE_LIMIT: "would need an angle above the upper leg-angle limit",
    LegStatus.BEYOND_SINGULARITY: "is fine, but the pose lies beyond the parallel singularity",
}
_MECHANISM_REASON = (
    "lies beyond the parallel singularity (det A has the opposite sign to the home pose): the device "
    "cannot get there without passing through the singularity"
)


@dataclass(frozen=True)
class IKSolution:
    """Result of :func:`solve_ik` for a batch of poses.

    Attributes
    ----------
    pose : numpy.ndarray, shape (..., 4)
        The poses asked for [m, rad].
    q : numpy.ndarray, shape (..., 4)
        Leg angles on the working branch [rad]. Where a leg is OUT_OF_REACH its entry is NaN (there is no angle);
        where it is only outside the limits the geometric angle is kept so that callers can see by how much.
    status : numpy.ndarray of LegStatus values, shape (..., 4)
        BEYOND_SINGULARITY on all four legs means that each leg reaches, but the pose is in another assembly mode.
    limits_checked : bool
        Whether the leg-angle limits were checked (else only geometric reach).
    """

    pose: np.ndarray
    q: np.ndarray
    status: np.ndarray
    limits_checked: bool

    @property
    def reachable(self) -> np.ndarray:
        """True where all four legs are OK and the pose is in the device's assembly mode, shape (...)."""
        return np.all(self.status == LegStatus.OK, axis=-1)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form in the paper's units.

        Returns
        -------
        dict
            ``pose_mm_deg`` (x, y, z [mm], θ [deg]), ``q_deg`` (NaN as None), ``status`` (LegStatus names),
            ``reachable`` and ``limits_checked``; batches as nested lists.
        """
        scale = np.array([1e3, 1e3, 1e3, 180.0 / np.pi])

        def clean(a: np.ndarray) -> object:
            return np.where(np.isnan(a), None, a).tolist()

        names = np.vectorize(lambda v: LegStatus(int(v)).name, otypes=[object])(self.status)
        return {
            "pose_mm_deg": clean(self.pose * scale),
            "q_deg": clean(np.degrees(self.q)),
            "status": names.tolist(),
            "reachable": np.asarray(self.reachable).tolist(),
            "limits_checked": bool(self.limits_checked),
        }

    def reason(self, leg: int, index: tuple[int, ...] = ()) -> str:
        """Human-readable reason for one leg of one pose.

        Parameters
        ----------
        leg : int
            The leg, 0-based.
        index : tuple of int
            Index of the pose in the batch (empty for one pose).

        Returns
        -------
        str
            "is fine", or why the leg cannot take the pose (with the angle it would need, in degrees).
        """
        st = LegStatus(int(self.status[index + (leg,)]))
        if st == LegStatus.OK:
            return "is fine"
        text = _REASONS[st]
        if st != LegStatus.OUT_OF_REACH:
            text += f" (needs {np.degrees(self.q[index + (leg,)]):.4g}°)"
        return text

    def explain(self, index: tuple[int, ...] = ()) -> str:
        """Why one pose is unreachable.

        Parameters
        ----------
        index : tuple of int
            Index of the pose in the batch (empty for one pose).

        Returns
        -------
        str
            The first failing leg and its reason, or "reachable".
        """
        st = self.status[index]
        if np.all(st == LegStatus.BEYOND_SINGULARITY):
            return "beyond the parallel singularity (other assembly mode)"
        if np.any(st != LegStatus.OK):
            leg = int(np.argmax(st != LegStatus.OK))
            return f"leg {leg + 1} {self.reason(leg, index)}"
        return "reachable"

    def raise_if_unreachable(self) -> None:
        """Raise :class:`UnreachableError` for the first pose with a failing leg."""
        bad = ~self.reachable
        if not np.any(bad):
            return
        index = tuple(int(i) for i in np.argwhere(bad)[0]) if bad.ndim else ()
        if np.all(self.status[index] == LegStatus.BEYOND_SINGULARITY):
            raise UnreachableError(self.pose[index], None, _MECHANISM_REASON, index)
        leg = int(np.argmax(self.status[index] != LegStatus.OK))
        raise UnreachableError(self.pose[index], leg + 1, self.reason(leg, index), index)
