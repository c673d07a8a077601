"""The command pipeline: a pose target outside the allowed set is projected onto it in task space (clip to the task
box, then, if still unreachable, the farthest reachable point on the segment from the neutral pose), never clamped
leg by leg; then IK and the four-bar give motor-angle targets. A wrench target becomes a pose target through the
skin model (the authors' method: displacement = wrench / skin stiffness from the neutral pose), optionally with a
Jᵀ feed-forward current.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics._util.checks import as_vectors
from origami_haptics.mechanism.realtime import MotorTargets

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["TaskBox", "PoseCommander"]


@dataclass(frozen=True)
class TaskBox:
    """An axis-aligned allowed set in task space [m, rad], centred on a pose.

    Attributes
    ----------
    low, high : tuple of 4 floats
        Lower and upper corners (x, y, z [m], θ [rad]).
    """

    low: tuple[float, float, float, float]
    high: tuple[float, float, float, float]

    @classmethod
    def around(cls, centre: object, half: object) -> "TaskBox":
        """The box ``centre ± half``.

        Parameters
        ----------
        centre, half : array_like, shape (4,)
            Centre pose and half-widths (x, y, z [m], θ [rad]).

        Returns
        -------
        TaskBox
        """
        c = np.asarray(centre, dtype=float)
        h = np.asarray(half, dtype=float)
        return cls(tuple(c - h), tuple(c + h))

    def clip(self, pose: np.ndarray) -> np.ndarray:
        """Clip ``pose`` component-wise into the box.

        Parameters
        ----------
        pose : numpy.ndarray, shape (..., 4)
            Poses (x, y, z [m], θ [rad]).

        Returns
        -------
        numpy.ndarray, shape (..., 4)
            The clipped poses [m, rad].
        """
        return np.minimum(np.maximum(pose, self.low), self.high)


class PoseCommander:
    """Pose (or wrench) targets → motor-angle targets, projected onto the allowed set in task space.

    Parameters
    ----------
    model : DeviceModel
        The device model.
    box : TaskBox, optional
        Allowed set; default: the paper's 7 × 9 × 7 mm software box (paper Section VI) and ±30° about the neutral pose.
    """

    def __init__(self, model: "DeviceModel", box: TaskBox | None = None) -> None:
        self.model = model
        self.neutral = np.array(model.limits.neutral_pose)
        self.box = box or TaskBox.around(self.neutral, [0.0035, 0.0045, 0.0035, math.radians(30)])
        self.projected = 0

        # the one-pose fast path: one fused kernel, through mechanism's checked real-time entry point
        self.fast = MotorTargets(model, self.box.low, self.box.high, self.neutral)
        self._psi = np.empty(4)

    def project(self, pose: object) -> np.ndarray:
        """The allowed pose nearest ``pose`` along the way from the neutral pose (consistent for all legs).

        Works on one pose (4,) or a batch (..., 4): clip to the task box, then, where still unreachable, bisect on
        the segment from the neutral pose (the reachable set is star-shaped about it) for the farthest reachable
        point.

        Parameters
        ----------
        pose : array_like, shape (4,) or (..., 4)
            Pose targets (x, y, z [m], θ [rad]).

        Returns
        -------
        numpy.ndarray, shape (..., 4)
            The allowed poses [m, rad].
        """
        return self.fast.project(as_vectors(pose, "pose"))

    def motor_targets(self, pose: object) -> np.ndarray:
        """Motor-angle targets [rad] for a pose target [m, rad] (projected first if needed).

        Parameters
        ----------
        pose : array_like, shape (4,) or (..., 4)
            Pose targets (x, y, z [m], θ [rad]).

        Returns
        -------
        numpy.ndarray, shape (..., 4)
            Gearhead output (motor) angles [rad].
        """
        from origami_haptics.mechanism.kinematics import ik
        from origami_haptics.mechanism.fourbar import motor_angles

        p = as_vectors(pose, "pose")
        if p.shape == (4,):  # the real-time case: one fused kernel, same result as the batch path below
            r = self.fast.into(p, self._psi)
            if r >= 0:
                self.projected += r
                return self._psi.copy()
        pp = self.project(p)
        self.projected += int(np.count_nonzero(np.any(pp != p, axis=-1)))
        return motor_angles(self.model, ik(self.model, pp))

    def feedforward_current(self, pose: object, wrench: object) -> np.ndarray:
        """Jᵀ feed-forward [A]: the motor currents that hold ``wrench`` (on the finger) at ``pose``, through the
        four-bar, the gearhead (motoring efficiency) and k_t; clipped to the amplifier's limit.

        Parameters
        ----------
        pose : array_like, shape (4,)
            Tactor pose (x, y, z [m], θ [rad]).
        wrench : array_like, shape (4,)
            Wrench on the finger (Fx, Fy, Fz [N], Mz [N·m]).

        Returns
        -------
        numpy.ndarray, shape (4,)
            Motor currents [A].
        """
        from origami_haptics.mechanism.statics import motor_currents

        i = motor_currents(self.model, pose, wrench)
        lim = self.model.amplifier.current_limit
        return np.clip(i, -lim, lim)

    def pose_for_wrench(self, wrench: object) -> np.ndarray:
        """The authors' skin model: tactor displacement = wrench / skin stiffness, from the neutral pose.

        The wrench is the one ON the finger (docs/device-facts.md §0, wrench): to push the finger along +z the tactor moves +z into it.

        Parameters
        ----------
        wrench : array_like, shape (4,)
            Wrench on the finger (Fx, Fy, Fz [N], Mz [N·m]).

        Returns
        -------
        numpy.ndarray, shape (4,)
            Tactor pose target (x, y, z [m], θ [rad]).
        """
        w = as_vectors(wrench, "wrench").reshape(4)
        fp = self.model.fingerpad
        d = np.array([w[0] / fp.stiffness, w[1] / fp.stiffness, w[2] / fp.stiffness, w[3] / fp.torsional_stiffness])
        return self.neutral + d
