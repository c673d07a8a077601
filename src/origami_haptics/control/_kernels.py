"""Compiled per-tick arithmetic of the haptic pipeline's command path (:mod:`origami_haptics.control.haptic`): the
one clip rule and the pose target it gives, in one call instead of a dozen numpy calls on four-element arrays.

The element-wise maximum and minimum are numpy's (a NaN on either side gives NaN), so a non-finite wrench reaches the
target as it did through numpy and the safety supervisor sees it.
"""

from __future__ import annotations

from origami_haptics._util.jit import jit as _jit

__all__: list[str] = []  # private kernels, imported by name

# rows of the packed command parameters (pack with haptic.HapticPipeline): wrench limits [N, N, N, N·m], pad
# stiffness [N/m, N/m, N/m, N·m/rad], neutral pose, task box low and high [m, m, m, rad], the rate limit's lower and
# upper step per tick [m, m, m, rad]
C_LIMITS, C_KPAD, C_NEUTRAL, C_LO, C_HI, C_DMIN, C_DMAX = range(7)
NC_ROWS = 7


@_jit
def _maximum(a, b):
    """numpy.maximum of two floats: NaN if either is NaN."""
    return a if (a >= b or a != a) else b


@_jit
def _minimum(a, b):
    """numpy.minimum of two floats: NaN if either is NaN."""
    return a if (a <= b or a != a) else b


@_jit
def clip_into(w, limits, JT_scaled, out, tau):
    """The one clip rule (:meth:`control.haptic.HapticPipeline.clip_wrench`): each component of ``w`` to ±``limits``,
    then the whole scaled back along its direction by the largest |leg holding torque| as a fraction of its limit
    (``tau`` = ``JT_scaled`` ``out``, kept as scratch) when that exceeds 1. Writes ``out``."""
    for i in range(4):
        out[i] = _minimum(_maximum(w[i], -limits[i]), limits[i])
    for i in range(4):
        s = 0.0
        for j in range(4):
            s += JT_scaled[i, j] * out[j]
        tau[i] = s
    over = abs(tau[0])  # the largest as Python's max takes it (the first of equals; a NaN first stays)
    for i in range(1, 4):
        if abs(tau[i]) > over:
            over = abs(tau[i])
    if over > 1.0:
        for i in range(4):
            out[i] /= over


@_jit
def command_target(w_des, par, JT_scaled, gain, pose_cmd, use_pose, w_cmd, target, tau):
    """Clip ``w_des`` into ``w_cmd`` (:func:`clip_into`) times the heartbeat ``gain``; the goal: neutral + ``w_cmd``
    / pad stiffness (the skin model) or, with ``use_pose``, neutral + gain (``pose_cmd`` − neutral); clamped to the
    task box; ``target`` moved toward it by at most the rate limit's step (in place). Returns whether the new
    target is inside the task box (else the caller projects it with the approach's unbounded box)."""
    clip_into(w_des, par[C_LIMITS], JT_scaled, w_cmd, tau)
    inside = True
    for i in range(4):
        w_cmd[i] *= gain
        if use_pose:
            goal = (pose_cmd[i] - par[C_NEUTRAL, i]) * gain
        else:
            goal = w_cmd[i] / par[C_KPAD, i]
        goal += par[C_NEUTRAL, i]
        goal = _minimum(_maximum(goal, par[C_LO, i]), par[C_HI, i])
        step = _minimum(_maximum(goal - target[i], par[C_DMIN, i]), par[C_DMAX, i])
        target[i] += step
        inside = inside and par[C_LO, i] <= target[i] <= par[C_HI, i]
    return inside
