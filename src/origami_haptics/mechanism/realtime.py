"""Checked entry points to the fused real-time kernels: pose target → motor angles, encoder counts → pose.

The per-tick work of the device is fused into single compiled kernels (a few µs instead of ~170 µs through the
Python-level functions). These two classes check their set-up once and each call's input cheaply (one pose, four
comparisons), keep the scratch arrays, and return results or raise the package's errors, so that code outside
``mechanism`` need not call the private kernels. Each also has an unchecked in-place form for the real-time loop
(:meth:`MotorTargets.into`, :meth:`EncoderPose.step`), which returns a status code instead of raising: the haptic
pipeline uses those, and its safety supervisor turns a bad status into zero current.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from origami_haptics._util.checks import as_vectors
from origami_haptics.errors import ForwardKinematicsError, InputError, TransmissionError
from origami_haptics.mechanism import _args
from origami_haptics.mechanism import _realtime_kernels as RT
from origami_haptics.mechanism._core import fk_pick
from origami_haptics.mechanism.compiled import compiled

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["MotorTargets", "EncoderPose"]


def _bound(v: object, name: str) -> np.ndarray:
    """A task-box corner: four numbers, each a plausible pose coordinate or ±inf (no bound), never NaN."""
    a = np.array(v, dtype=float).reshape(-1)
    if a.shape != (4,) or np.any(np.isnan(a)):
        raise InputError(f"{name} must be four numbers (x, y, z [m], θ [rad]; ±inf for no bound), got {v!r}")
    fin = np.isfinite(a)
    if np.any(fin):
        _args.poses(np.where(fin, a, 0.0), name)  # the finite ones: the plausibility (unit-slip) check
    return a


class MotorTargets:
    """Pose target → motor-angle targets on the allowed set, one pose per call (the command path of a tick).

    The target is clipped to the task box [``low``, ``high``]; where it is still unreachable (leg limits, assembly
    mode) it is moved along the segment from ``neutral`` (the reachable set is star-shaped about it) to the
    farthest reachable point, by 40 bisections. Then IK and the four-bar give ψ.

    Parameters
    ----------
    model : DeviceModel
        The device.
    low, high : array_like, shape (4,)
        The task box (x, y, z, θ) [m, m, m, rad]; ±inf: no bound on that axis (reachability alone).
    neutral : array_like, shape (4,), optional
        The pose the projection moves towards [m, m, m, rad] (default ``model.limits.neutral_pose``); it must be
        reachable.

    Attributes
    ----------
    projected : int
        How many calls had their target moved (clipped or projected).
    """

    def __init__(self, model: "DeviceModel", low: object, high: object, neutral: object | None = None) -> None:
        self.model = model
        self._c = compiled(model)
        self._lo, self._hi = _bound(low, "low"), _bound(high, "high")
        if np.any(self._lo > self._hi):
            raise InputError(f"task box low {self._lo.tolist()} exceeds high {self._hi.tolist()} somewhere")
        ref = model.limits.neutral_pose if neutral is None else neutral
        self._neutral = _args.poses(ref, "neutral").reshape(4).copy()
        self._opts = self._c.ik_opts(True, True)
        self._psi = np.empty(4)
        self.projected = 0

    def __call__(self, pose: object) -> np.ndarray:
        """Motor-angle targets for one pose target.

        Parameters
        ----------
        pose : array_like, shape (4,)
            Target (x, y, z, θ) [m, m, m, rad].

        Returns
        -------
        numpy.ndarray, shape (4,)
            ψ [rad] (a new array).

        Raises
        ------
        InputError
            Not one plausible pose (a unit slip).
        TransmissionError
            A four-bar cannot close at the leg angles of the projected pose.
        """
        p = _args.poses(pose).reshape(4)
        if self.into(p, self._psi) < 0:
            raise TransmissionError(f"a four-bar cannot be assembled at the leg angles of the target {p.tolist()}")
        return self._psi.copy()

    def project(self, poses: object) -> np.ndarray:
        """The allowed poses for targets (the projection alone, without the four-bar): clipped to the task box, and
        where still unreachable moved towards ``neutral`` to the farthest reachable point (the same compiled
        projection as :meth:`into`).

        Parameters
        ----------
        poses : array_like, shape (4,) or (..., 4)
            Targets (x, y, z, θ) [m, m, m, rad].

        Returns
        -------
        numpy.ndarray, same shape
            The allowed poses [m, m, m, rad].

        Raises
        ------
        InputError
            Not plausible poses (a unit slip) or not finite.
        """
        p = _args.poses(poses)
        flat = np.ascontiguousarray(p.reshape(-1, 4), dtype=float)
        out = np.empty_like(flat)
        self.projected += RT.project_many(self._c.geometry, self._opts, self._lo, self._hi, self._neutral, flat, out)
        return out.reshape(p.shape)

    def into(self, pose: np.ndarray, out: np.ndarray) -> int:
        """The unchecked real-time form: ψ for ``pose`` written into ``out``, no allocation, no argument check.

        Parameters
        ----------
        pose : numpy.ndarray, shape (4,), float64
            A finite target (x, y, z, θ) [m, m, m, rad]; the caller guarantees it.
        out : numpy.ndarray, shape (4,), float64
            Receives ψ [rad].

        Returns
        -------
        int
            0: the target was allowed as it is; 1: it was moved (clipped or projected); −1: a four-bar cannot close
            there (``out`` is then not valid; the caller falls back or stops).
        """
        r = RT.motor_targets_one(self._c.geometry, self._c.fourbar, self._opts, self._lo, self._hi, self._neutral,
                                 pose, out)
        if r > 0:
            self.projected += r
        return r


class EncoderPose:
    """Encoder counts → motor angles → leg angles (four-bar inverse) → pose by Newton from the last pose, with the
    polynomial FK nearest the last pose as the fallback (the measurement path of a tick).

    Parameters
    ----------
    model : DeviceModel
        The device.
    zero_angle : array_like, shape (4,)
        Motor angles at the homing zero [rad].
    zero_counts : array_like, shape (4,)
        Encoder counts at the homing zero.
    pose : array_like, shape (4,)
        The pose at the homing zero [m, m, m, rad].

    Attributes
    ----------
    pose : numpy.ndarray, shape (4,)
        The last pose [m, m, m, rad].
    psi, q : numpy.ndarray, shape (4,)
        The last motor and leg angles [rad].
    fallbacks : int
        How many updates needed the polynomial.
    """

    def __init__(self, model: "DeviceModel", zero_angle: object, zero_counts: object, pose: object) -> None:
        self.model = model
        self._c = compiled(model)
        self._zero_angle = _args.motor_angles(zero_angle, "zero_angle").reshape(4).copy()
        self._zero_counts = as_vectors(zero_counts, "zero_counts").reshape(4).copy()
        self._rad_per_count = compiled(model).rad_per_count
        self.pose = _args.poses(pose).reshape(4).copy()
        self.psi, self.q, self._buf = np.empty(4), np.empty(4), np.empty(4)
        self.fallbacks = 0

    def update(self, counts: object) -> np.ndarray:
        """The pose for new encoder counts.

        Parameters
        ----------
        counts : array_like, shape (4,)
            Encoder counts (the same counter as ``zero_counts``).

        Returns
        -------
        numpy.ndarray, shape (4,)
            Pose (x, y, z, θ) [m, m, m, rad] (a copy).

        Raises
        ------
        TransmissionError
            The counts give a motor angle at which a four-bar cannot be assembled (encoder fault, wrong zero).
        ForwardKinematicsError
            Newton failed and the polynomial found no pose.
        """
        c = as_vectors(counts, "counts").reshape(4)
        r = RT.counts_to_pose(self._c.geometry, self._c.fourbar, self._zero_angle, self._zero_counts,
                              self._rad_per_count, c, self.pose, self.psi, self.q, self._buf)
        if r < 0:
            raise TransmissionError(f"the encoders read motor angles {np.degrees(self.psi).round(2).tolist()}° at "
                                    "which a four-bar cannot be assembled (encoder fault or wrong calibration)")
        if r == 1:
            self.pose[:] = self._buf
        else:
            self.fallbacks += 1
            self.pose[:] = fk_pick(self.model, self.q, self.pose, False)
        return self.pose.copy()

    def step(self, counts: np.ndarray) -> int:
        """The unchecked real-time form of :meth:`update`: ``pose``, ``psi`` and ``q`` updated in place.

        Parameters
        ----------
        counts : numpy.ndarray, shape (4,), int64
            Encoder counts (the same counter as ``zero_counts``); the caller guarantees the shape and type.

        Returns
        -------
        int
            1: Newton from the last pose converged; 0: it did not and the polynomial FK nearest the last pose was
            taken; −1: a four-bar cannot be assembled at the motor angles read; −2: no pose for the leg angles.
            On −1 or −2 ``pose`` keeps the last good value (``psi`` holds the angles read).
        """
        r = RT.counts_to_pose(self._c.geometry, self._c.fourbar, self._zero_angle, self._zero_counts,
                              self._rad_per_count, counts, self.pose, self.psi, self.q, self._buf)
        if r == 1:
            self.pose[:] = self._buf
            return 1
        if r < 0:
            return -1
        try:
            self.pose[:] = fk_pick(self.model, self.q, self.pose, False)
        except ForwardKinematicsError:
            return -2
        self.fallbacks += 1
        return 0
