"""The haptic tick from encoder counts to the safety verdict as ONE compiled call (:func:`tick`), composed of the
per-stage functions that stay readable on their own: sense (:func:`sense`), command (the clip rule and target of
:mod:`._kernels`, then the fused projection / IK / four-bar of mechanism), the Jᵀ feed-forward
(:func:`holding_currents`), the PID (``pid.pid_step``), the soft start and the safety rules
(:mod:`._safety_kernels`). It reads and writes the fields of one
:class:`~origami_haptics.control.tickdata.TickData` record and takes its constants from one record of
:data:`~origami_haptics.control.tickdata.PARAM_FIELDS`, so a tick crosses from Python to compiled code once.

Python stays at the backend boundary (counts in, currents out), for rendering, and for the rare paths the
compiled call hands back (:data:`GENERAL`: a four-bar that cannot close on the fast projection, or a feed-forward
pose the IK cannot reach, which the pipeline finishes through its checked functions exactly as before).
"""

from __future__ import annotations

from origami_haptics._util.jit import jit as _jit
from origami_haptics.control import _kernels as CK
from origami_haptics.control import _safety_kernels as SK
from origami_haptics.control.pid import pid_step
from origami_haptics.mechanism._fk_kernels import fk_pick_into
from origami_haptics.mechanism._ik_kernels import ik_into
from origami_haptics.mechanism._realtime_kernels import counts_to_pose, jacobian_rate_into, motor_targets_one

__all__: list[str] = []  # private kernels, imported by name

#: The return value of :func:`tick` when the pipeline must finish the tick in Python (module docstring).
GENERAL = -1

@_jit
def sense(d, p, counts):
    """Counts → ψ → q → pose tracked from the last pose, the polynomial FK nearest it if Newton fails; writes
    ``d.sense`` (1, 0, −1 four-bar open, −2 no pose; on −1/−2 the pose keeps its last value)."""
    r = counts_to_pose(p.geometry, p.fourbar, p.zero_angle, p.zero_counts, p.rad_per_count, counts, d.pose, d.psi,
                       d.q, d.pose_buf)
    for i in range(4):
        d.counts[i] = counts[i]
    if r == 1:
        for i in range(4):
            d.pose[i] = d.pose_buf[i]
    elif r == 0:
        q, ref, out = d.q_ff, d.fk_ref, d.fk_out
        for i in range(4):
            q[0, i], ref[0, i] = d.q[i], d.pose[i]
        if fk_pick_into(p.geometry, q, ref, p.assembly_sign, False, out) >= 0:
            r = -2
        else:
            for i in range(4):
                d.pose[i] = out[0, i]
            d.fallbacks += 1
    d.sense = r
    return r


@_jit
def sense_into(rec, prec, counts):
    """:func:`sense` on the records (for Python: a pose read outside a tick)."""
    return sense(rec[0], prec[0], counts)


@_jit
def holding_currents(d, p, pose, w, out):
    """Motor currents [A] that hold wrench ``w`` (on the finger) at ``pose``: τ_q = Jᵀ w (virtual work), through
    dψ/dq of the four-bars and the gearhead (motoring) to current; the statics' formula
    (mechanism.statics.motor_currents) on the working IK branch. False (``out`` untouched) where the IK or the
    four-bar fails or J is singular."""
    q, st = d.q_ff, d.ik_status
    for i in range(4):
        d.fk_ref[0, i] = pose[i]
    if ik_into(p.geometry, d.fk_ref, p.statics_opts, q, st) != 0:
        return False
    if jacobian_rate_into(p.geometry, p.fourbar, d.fk_ref, q, d.jac, d.rate) != 0:
        return False
    J = d.jac[0]
    for i in range(4):
        tau = 0.0
        for j in range(4):
            tau += w[j] * J[j, i]
        out[i] = tau / (d.rate[0, i] * p.torque_scale)
    return True


@_jit
def command(d, p, use_pose):
    """Clip → skin model (or direct pose) → rate limit → box → projection, IK, four-bar → feed-forward → PID →
    soft start, into ``d.current``. Returns False where the fast path cannot finish (``GENERAL``)."""
    inside = CK.command_target(d.w_des, p.cpar, p.JT_scaled, d.gain, d.cmd_pose, use_pose, d.w_cmd, d.target, d.tau)
    d.inside = 1 if inside else 0
    lo, hi = (p.box_lo, p.box_hi) if inside else (p.free_lo, p.free_hi)
    r = motor_targets_one(p.geometry, p.fourbar, p.box_opts, lo, hi, p.neutral, d.target, d.motor_target)
    d.motor_status = r
    if r < 0:
        return False
    d.projected += r
    if p.feedforward:
        if not holding_currents(d, p, d.target, d.w_cmd, d.feedforward):
            return False
        lim = p.current_limit
        for i in range(4):
            d.feedforward[i] = min(max(d.feedforward[i], -lim), lim)
    if not pid_step(p.pid, d.pid, d.motor_target, d.psi, d.feedforward, d.current):
        d.pid_faults += 1
    n = p.soft_start_ticks
    if d.enabled_ticks < n:
        d.enabled_ticks += 1
        f = d.enabled_ticks / n
        for i in range(4):
            d.current[i] *= f
    return True


@_jit
def verdict(rec, p, srec, order, backend_fault):
    """The safety rules on the candidate ``d.current`` (its load computed only when the stall rule asks); on a trip
    the candidate is zeroed, so what is written is zero on this very tick. Returns the rule code (0: none)."""
    d = rec[0]
    if SK.stall_needs_load(d, srec[0], d.psi, d.current):
        w = d.load_wrench
        for i in range(4):
            w[i] = p.k_pad[i] * (d.pose[i] - p.neutral[i])
        if not holding_currents(d, p, d.pose, w, d.load):
            for i in range(4):  # no load can be computed there: a still saturated motor is not explained
                d.load[i] = 0.0
    code = SK.check_rules(rec, srec, order, d.t, d.psi, d.pose, d.target, d.current, backend_fault, d.sense >= 0,
                          d.enabled_ticks < p.soft_start_ticks, d.load)
    if code != 0:
        for i in range(4):
            d.current[i] = 0.0
    return code


@_jit
def tick(rec, prec, srec, order, counts, t, enabled, use_pose, backend_fault):
    """One tick after rendering: sense, then (enabled) command and the safety verdict; ``d.current`` holds what to
    write. Returns the rule code that tripped (0: none) or :data:`GENERAL` (finish in Python)."""
    d, p = rec[0], prec[0]
    d.t = t
    sense(d, p, counts)
    if not enabled:
        for i in range(4):
            d.current[i] = 0.0
        return 0
    if not command(d, p, use_pose):
        return GENERAL
    return verdict(rec, p, srec, order, backend_fault)
