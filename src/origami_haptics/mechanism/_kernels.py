"""Compatibility shim: every compiled kernel under its old name (this module was split by topic).

The kernels live in :mod:`._kin_kernels` (chain, IK, Jacobians, tracking, conditioning, capability),
:mod:`._fk_kernels` (the FK polynomial and all its solutions) and :mod:`._fourbar_kernels` (four-bar and the fused
real-time paths). Kernels are private to ``mechanism``: code in other subpackages should call the checked public
functions instead; this module only keeps their old imports working. The replacements:

* ``motor_targets_one`` → :class:`origami_haptics.mechanism.realtime.MotorTargets`;
* ``counts_to_pose`` → :class:`origami_haptics.mechanism.realtime.EncoderPose` (with the polynomial fallback);
* ``ik_into`` and the status codes → :func:`~origami_haptics.mechanism.ik.solve_ik` and
  :class:`~origami_haptics.mechanism.ik.LegStatus`;
* ``jacobian_into`` / ``condition_into`` → :func:`~origami_haptics.mechanism.jacobian.jacobian` /
  :func:`~origami_haptics.mechanism.singularity.condition_number` (both take a known ``q``);
* ``fb_motor_into`` → :func:`~origami_haptics.mechanism.fourbar.fourbar_state`; ``pack_*`` →
  :func:`~origami_haptics.mechanism.compiled.compiled` (``.geometry``, ``.fourbar``).

The haptic pipeline (``control``) calls the real-time classes, not these. Three callers outside ``mechanism`` import
kernels by design, and ``tests/test_layout.py`` lists them so no other creeps in: the simulated plant
(``sim.plant``: compiled code can only call compiled code), the workspace analysis (``workspace.poses``: millions of
poses through the batched kernels, and ``capability_into`` has no batched checked equivalent) and the design
evaluation (``design.evaluate``).
"""

from __future__ import annotations

from origami_haptics.mechanism._fk_coefficients import fk_coefficients as _fk_coefficients_py  # noqa: F401
from origami_haptics.mechanism._fk_kernels import (  # noqa: F401
    FK_DEDUP_TOL,
    MAX_SOL,
    _fkc,
    _pose_dist,
    fk_all_batch,
    fk_all_one,
    fk_pick_into,
    fk_polynomial,
)
from origami_haptics.mechanism._fk_roots import real_thetas  # noqa: F401
from origami_haptics.mechanism._fourbar_kernels import (  # noqa: F401
    _reachable,
    counts_to_pose,
    fb_leg,
    fb_leg_into,
    fb_motor,
    fb_motor_into,
    jacobian_rate_into,
    motor_targets_one,
    pack_fourbar,
)
from origami_haptics.mechanism._kin_kernels import (  # noqa: F401
    _AU,
    _C,
    _HH,
    _L,
    _LR,
    _NPACK,
    _P,
    _RL,
    _SY,
    ABOVE_LIMIT,
    BELOW_LIMIT,
    BEYOND_SINGULARITY,
    FK_RESIDUAL_TOL,
    OK,
    OUT_OF_REACH,
    _jit,
    _sym_eig_extremes,
    capability_into,
    condition_into,
    det4,
    ik_into,
    ik_one,
    jacobian_into,
    jacobian_one,
    newton,
    newton_batch,
    pack_geometry,
    residual,
    same_sign,
    solve4,
    system,
    system_cs,
    system_into,
    track,
    wrap,
)

__all__ = ["pack_geometry", "pack_fourbar"]
