"""Inverse and forward kinematics, Jacobian and singularity measures of the 4-DoF parallel mechanism, in one place.

This module gathers the public names of :mod:`.ik`, :mod:`.fk`, :mod:`.tracking`, :mod:`.jacobian` and
:mod:`.singularity` (where they are defined), so that ``from origami_haptics.mechanism.kinematics import ik`` keeps
working.

Pose p = (x, y, z, θ) of the tactor centre D in the base frame [m, m, m, rad]; leg angles q (4,) [rad].
Kinematic chain (paper eqs. 1-5, Appendix A; docs/device-facts.md §1):

    A_i = P_i + L (cos φ_i cos q_i, sin φ_i cos q_i, −sin q_i)
    B_i = D + C_i + σy_i (h/2) (−sin θ, cos θ, 0)
    f_i(p, q) = |B_i − A_i|² − l² = 0

Every function takes any leading batch shape; the formulas themselves live once, in the compiled kernels by topic
(``_chain_kernels``, ``_ik_kernels``, ``_fk_kernels``, ... : the map is in :mod:`origami_haptics.mechanism`), which
these functions check arguments for and call.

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

from origami_haptics.mechanism.fk import FK_RESIDUAL_TOL, FKSolutions, fk, fk_all, fk_all_batch, fk_polynomial, newton_polish
from origami_haptics.mechanism.ik import IKSolution, LegStatus, ik, pose_distance, solve_ik
from origami_haptics.mechanism.jacobian import (
    check_jacobians,
    constraint_jacobians,
    constraint_residuals,
    constraint_values,
    jacobian,
    jacobian_motor,
)
from origami_haptics.mechanism.singularity import (
    SingularityDistance,
    SingularityMeasures,
    assembly_sign,
    condition_number,
    distance_to_singularity,
    singularity_measures,
)
from origami_haptics.mechanism.tracking import FKTracker, TrackStatus, fk_track

__all__ = [
    "LegStatus",
    "IKSolution",
    "FKSolutions",
    "SingularityMeasures",
    "SingularityDistance",
    "TrackStatus",
    "FK_RESIDUAL_TOL",
    "ik",
    "solve_ik",
    "fk",
    "fk_all",
    "fk_all_batch",
    "fk_polynomial",
    "newton_polish",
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
