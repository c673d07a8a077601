"""The box search's pass/fail test with the fused reach kernel (:func:`mechanism._batch_ik.reach_many`), and when it
decides exactly as :func:`~origami_haptics.workspace.poses.evaluate_poses` (tests/test_workspace_fused.py):
:func:`~origami_haptics.workspace.convergence.coarse_to_fine` uses it by default where it does, and the design
sweep (:mod:`origami_haptics.design.evaluate`) at its fine levels.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics.workspace.grid import Constraints

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["FusedReachTest", "fused_constraints", "fused_reach_applies"]


def fused_constraints(constraints: Constraints) -> bool:
    """Whether ``constraints`` are the ones the fused reach kernel (:func:`mechanism._batch_ik.reach_many`) tests:
    reach, assembly mode, the model's leg limits, the four-bar and θ limits, and nothing else.

    Parameters
    ----------
    constraints : Constraints

    Returns
    -------
    bool
    """
    c = constraints
    return (c.leg_limits and c.fourbar and c.leg_angle_range is None and c.motor_angle_window is None
            and c.max_condition is None and c.min_force is None and c.min_torque is None)


def fused_reach_applies(model: "DeviceModel", constraints: Constraints) -> bool:
    """Whether the fused reach kernel decides ``constraints`` exactly as
    :func:`~origami_haptics.workspace.poses.evaluate_poses` does: :func:`fused_constraints`, and a rotation
    amplification r = 1 (the kernel compares the pose's θ with the limits directly, evaluate_poses θ / r).

    Parameters
    ----------
    model : DeviceModel
    constraints : Constraints

    Returns
    -------
    bool
    """
    return fused_constraints(constraints) and model.geometry.rotation_amplification == 1.0


class FusedReachTest:
    """The pass/fail test of :func:`coarse_to_fine` with the fused reach kernel (:func:`mechanism._batch_ik.reach_many`:
    one compiled loop over poses, about 1.6× faster than :func:`~origami_haptics.workspace.poses.evaluate_poses`
    with the same verdicts, tests/test_workspace.py). Use only where :func:`fused_reach_applies`.

    With ``early_exit`` (for the fine levels of a ``mode="range"`` requirement, where every θ sample must pass) a
    position's θ samples are tested a few at a time and a position that fails one is not tested further: its later
    samples are left False, not evaluated. coarse_to_fine reduces such a test over θ with ``all``, so a sample past
    a position's first failure cannot change the box. The first and last samples go first because the extreme
    rotations are where a position near the boundary fails (measured on design sweeps: 3 of 4 of the tested
    positions fail, most at the first sample, so the test costs half the poses). Never with ``early_exit`` on the
    full-grid first level, whose 4-D connectivity needs every sample.

    Parameters
    ----------
    model : DeviceModel
    theta_limits : (float, float) or None
        The plate's θ limits [rad] (None: none).
    early_exit : bool

    Attributes
    ----------
    evaluated : int
        Poses actually evaluated so far (what a level reports as its work).
    """

    def __init__(self, model: "DeviceModel", theta_limits: tuple[float, float] | None, *,
                 early_exit: bool = False) -> None:
        self.model = model
        self.theta_limits = (-math.inf, math.inf) if theta_limits is None else tuple(theta_limits)
        self.early_exit = early_exit
        self.evaluated = 0

    def _test(self, pts: np.ndarray, th: np.ndarray) -> np.ndarray:
        from origami_haptics.mechanism._batch_ik import reach_many

        self.evaluated += pts.shape[0] * th.size
        return reach_many([self.model], pts, [th], [self.theta_limits])[0, :, : th.size]

    def __call__(self, pts: np.ndarray, th: np.ndarray) -> np.ndarray:
        if not self.early_exit:
            return self._test(pts, th)
        out = np.zeros((pts.shape[0], th.size), dtype=bool)
        alive = np.arange(pts.shape[0])
        order = np.r_[0, th.size - 1, 1:th.size - 1] if th.size > 2 else np.arange(th.size)
        for cols in (order[:1], order[1:2], order[2:]):
            if not (alive.size and cols.size):
                continue
            ok = self._test(pts[alive], th[cols])
            out[np.ix_(alive, cols)] = ok
            alive = alive[np.all(ok, axis=1)]
        return out
