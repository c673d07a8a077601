"""The mechanism: inverse and forward kinematics, Jacobians, singularities, the four-bar and the statics of the
4-DoF parallel device, and the compiled (derived, checked) form of a model.

Modules: :mod:`.ik`, :mod:`.fk`, :mod:`.tracking` (real-time FK), :mod:`.jacobian`, :mod:`.singularity`,
:mod:`.fourbar`, :mod:`.statics`, :mod:`.currents` (currents flagged against the amplifier limit),
:mod:`.realtime` (checked entry points to the fused per-tick kernels), :mod:`.compiled`; :mod:`.kinematics` gathers
the kinematic names.

The compiled kernels are private, one module per topic beside the public module that checks arguments for it:

=============================  ===================  ==========================================================
kernel module                  public module        owns
=============================  ===================  ==========================================================
``_chain_kernels``             (all of them)        packed geometry, the chain's constraints, 4×4 algebra, Newton
``_ik_kernels``                :mod:`.ik`           closed-form IK, leg status codes, the reach test
``_fk_kernels``                :mod:`.fk`           every FK solution (roots: ``_fk_roots``; coefficients:
                                                    ``_fk_coefficients``), the batched Newton polish
``_jacobian_kernels``          :mod:`.jacobian`     constraint Jacobians, J = dp/dq
``_singularity_kernels``       :mod:`.singularity`  condition number
``_statics_kernels``           :mod:`.statics`      force-capability bound
``_tracking_kernels``          :mod:`.tracking`     Newton FK from the previous pose
``_fourbar_kernels``           :mod:`.fourbar`      the four-bar transmission
``_realtime_kernels``          :mod:`.realtime`     the fused per-tick paths, J and dψ/dq in one call
``_batch_ik``                  (``design``,         IK and the reach test over many designs in one call
                               ``workspace``)       (the box search's fused test)
=============================  ===================  ==========================================================

Code in other subpackages calls the checked functions below; the few compiled or batched callers that cannot are
listed, each with its reason, in ``tests/test_layout.py``, which also keeps this list of kernel modules.

Every function checks its arguments up front: poses (x, y, z, θ) [m, m, m, rad] with a position beyond 0.2 m or
an angle beyond ±2π, and leg angles outside the mechanism's geometric range, are refused with an
:class:`~origami_haptics.errors.InputError` that suggests the unit slip (millimetres, degrees).
"""

from __future__ import annotations

from origami_haptics.mechanism.compiled import CompiledModel, check_model, compiled, load_model, model_from_dict
from origami_haptics.mechanism.currents import CurrentDemand, current_demand
from origami_haptics.mechanism.fourbar import fourbar_state, leg_angles, motor_angle_rate, motor_angles
from origami_haptics.mechanism.kinematics import (
    FK_RESIDUAL_TOL,
    FKSolutions,
    FKTracker,
    IKSolution,
    LegStatus,
    SingularityDistance,
    SingularityMeasures,
    TrackStatus,
    assembly_sign,
    check_jacobians,
    condition_number,
    constraint_jacobians,
    constraint_residuals,
    constraint_values,
    distance_to_singularity,
    fk,
    fk_all,
    fk_all_batch,
    fk_polynomial,
    fk_track,
    ik,
    jacobian,
    jacobian_motor,
    newton_polish,
    pose_distance,
    singularity_measures,
    solve_ik,
)
from origami_haptics.mechanism.realtime import EncoderPose, MotorTargets
from origami_haptics.mechanism.statics import (
    LIMIT_NAMES,
    ForceCapability,
    force_capability,
    joint_torques,
    motor_currents,
    motor_torques,
    output_torques,
    wrench_from_currents,
)

__all__ = [
    "CompiledModel",
    "compiled",
    "check_model",
    "load_model",
    "model_from_dict",
    "LegStatus",
    "IKSolution",
    "ik",
    "solve_ik",
    "pose_distance",
    "FKSolutions",
    "FK_RESIDUAL_TOL",
    "fk",
    "fk_all",
    "fk_all_batch",
    "fk_polynomial",
    "newton_polish",
    "TrackStatus",
    "fk_track",
    "FKTracker",
    "jacobian",
    "jacobian_motor",
    "constraint_residuals",
    "constraint_values",
    "constraint_jacobians",
    "check_jacobians",
    "SingularityMeasures",
    "SingularityDistance",
    "singularity_measures",
    "condition_number",
    "distance_to_singularity",
    "assembly_sign",
    "motor_angles",
    "leg_angles",
    "motor_angle_rate",
    "fourbar_state",
    "joint_torques",
    "output_torques",
    "motor_torques",
    "motor_currents",
    "wrench_from_currents",
    "ForceCapability",
    "force_capability",
    "LIMIT_NAMES",
    "CurrentDemand",
    "current_demand",
    "MotorTargets",
    "EncoderPose",
]
