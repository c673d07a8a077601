"""All per-tick state of the haptic pipeline in one preallocated record, as pinocchio keeps a Data beside its Model
and MuJoCo an mjData beside its mjModel.

A :class:`TickData` is one numpy structured record whose fields are named in :data:`TICK_FIELDS` (name, shape,
unit, meaning). The compiled tick (:mod:`origami_haptics.control._tick_kernels`) reads and writes the fields by
name (``d.pose[i]``), and the pipeline's arrays (``pipeline.pose``, ``pipeline.last_angles``…) are views into the
same memory, so there is one copy of each number and nothing is packed by hand with magic indices. The constants a
tick reads are in records of the same kind, made once: :data:`PARAM_FIELDS` (the pipeline's) and
:data:`SAFETY_FIELDS` (the supervisor's limits).

Examples
--------
>>> from origami_haptics.control.tickdata import TickData
>>> d = TickData()
>>> d.pose.shape, d.rule
((4,), 0)
"""

from __future__ import annotations

import numpy as np

from origami_haptics.control._kernels import NC_ROWS
from origami_haptics.control.pid import STATE_SIZE
from origami_haptics.mechanism._chain_kernels import _NPACK

__all__ = ["TickData", "TICK_FIELDS", "PARAM_FIELDS", "SAFETY_FIELDS", "TICK_DTYPE", "PARAM_DTYPE", "SAFETY_DTYPE",
           "safety_params"]

_F, _I = "f8", "i8"

#: The per-tick state: (name, dtype, shape, unit, meaning). Grouped as the tick runs: measurement, command, PID,
#: supervisor history, the verdict, scratch.
TICK_FIELDS = (
    ("t", _F, (), "s", "pipeline time of the last tick"),
    ("counts", _F, (4,), "counts", "encoder counts read this tick"),
    ("psi", _F, (4,), "rad", "motor (gearhead output) angles from the counts"),
    ("q", _F, (4,), "rad", "leg angles (four-bar inverse of psi)"),
    ("pose", _F, (4,), "m, m, m, rad", "measured pose (FK tracked from the last one)"),
    ("sense", _I, (), "", "1 tracked, 0 polynomial fallback, -1 four-bar open, -2 no pose"),
    ("fallbacks", _I, (), "", "how many ticks needed the polynomial FK"),
    ("w_des", _F, (4,), "N, N, N, N·m", "rendered wrench on the finger, device frame, after the DoF mask"),
    ("w_cmd", _F, (4,), "N, N, N, N·m", "commanded wrench: after the clip rule and the heartbeat gain"),
    ("gain", _F, (), "", "heartbeat gain (1 while commands or a finger are fresh, fading to 0)"),
    ("cmd_pose", _F, (4,), "m, m, m, rad", "direct pose command (used when use_pose)"),
    ("use_pose", _I, (), "", "1: the target comes from cmd_pose, 0: from w_cmd through the skin model"),
    ("target", _F, (4,), "m, m, m, rad", "rate-limited pose target"),
    ("inside", _I, (), "", "1 if the target is inside the task box (else the approach's projection is used)"),
    ("motor_target", _F, (4,), "rad", "motor-angle targets after projection, IK and four-bar"),
    ("motor_status", _I, (), "", "0 as commanded, 1 projected, -1 a four-bar cannot close (general path)"),
    ("projected", _I, (), "ticks", "how many ticks had their target moved onto the allowed set"),
    ("feedforward", _F, (4,), "A", "Jᵀ feed-forward current of w_cmd (zero when off)"),
    ("current", _F, (4,), "A", "candidate currents (PID + feed-forward, soft start)"),
    ("enabled_ticks", _I, (), "ticks", "ticks since enable, counted up to the soft start's length"),
    ("pid", _F, (STATE_SIZE,), "rad·s, rad, rad/s, -", "PID state: integral, last measurement, derivative, started"),
    ("pid_faults", _I, (), "", "ticks the PID had a non-finite input (and gave zero current)"),
    ("sup_t_last", _F, (), "s", "time of the last check (NaN: none since reset)"),
    ("sup_has_last", _I, (), "", "1 once the speed rule has an angle to compare with"),
    ("sup_last", _F, (4,), "rad", "motor angles of the last check"),
    ("sat_sign", _F, (4,), "", "sign of each saturated motor's current (0: not saturated)"),
    ("sat_n", _I, (4,), "ticks", "ticks each motor has been saturated in the current window"),
    ("sat_start", _F, (4,), "rad", "motor angle at the start of the saturation window"),
    ("sat_mid", _F, (4,), "rad", "motor angle at the middle of the saturation window"),
    ("track_n", _I, (), "ticks", "consecutive ticks off the target beyond the tracking error"),
    ("in_box", _I, (), "", "1 once the pose has been inside the task box and its margin"),
    ("load_wrench", _F, (4,), "N, N, N, N·m", "the skin model's load at the measured pose (when the stall rule asks)"),
    ("load", _F, (4,), "A", "currents that hold load_wrench at the measured pose"),
    ("rule", _I, (), "", "the latched rule's code (0: none; safety.RULE_CODES)"),
    ("trip_leg", _I, (), "", "leg or axis index the trip names"),
    ("trip_value", _F, (3,), "", "the numbers the trip's reason quotes (rule-dependent, safety.explain)"),
    ("trip_vec", _F, (4,), "rad or m, m, m, rad", "the angles or pose the trip's reason quotes"),
    ("tau", _F, (4,), "", "scratch: leg holding torques as fractions of their limits (the clip rule)"),
    ("pose_buf", _F, (4,), "m, m, m, rad", "scratch: Newton's result before it is accepted"),
    ("jac", _F, (1, 4, 4), "m/rad", "scratch: dp/dq for the load and feed-forward currents"),
    ("rate", _F, (1, 4), "", "scratch: dψ/dq of the four-bars"),
    ("q_ff", _F, (1, 4), "rad", "scratch: leg angles for the statics and the FK fallback"),
    ("fk_ref", _F, (1, 4), "m, m, m, rad", "scratch: the one pose of the statics' IK and the FK fallback"),
    ("fk_out", _F, (1, 4), "m, m, m, rad", "scratch: the FK fallback's pose"),
    ("ik_status", "i1", (1, 4), "", "scratch: the statics' IK status per leg"),
)

#: The supervisor's constants, derived once from SafetyLimits and the model (safety.SafetySupervisor).
SAFETY_FIELDS = (
    ("max_gap", _F, (), "s", "longest time between two writes"),
    ("max_step", _F, (), "rad", "fastest gearhead-output step in one tick"),
    ("i_max", _F, (), "A", "current limit (with a 1e-9 relative allowance for rounding)"),
    ("i_sat", _F, (), "A", "current that counts as saturated"),
    ("stall_move", _F, (), "rad", "stall_counts encoder counts"),
    ("count", _F, (), "rad", "one encoder count"),
    ("stall_ticks", _I, (), "ticks", "length of the stall window"),
    ("track_ticks", _I, (), "ticks", "length of the tracking window"),
    ("track", _F, (4,), "m, m, m, rad", "tracking error limits"),
    ("lo", _F, (4,), "m, m, m, rad", "task box low corner less its margin"),
    ("hi", _F, (4,), "m, m, m, rad", "task box high corner plus its margin"),
    ("load_fraction", _F, (), "", "fraction of a saturated current a load must need to explain a still motor"),
)


#: The tick's constants, derived once per pipeline (haptic.HapticPipeline; the encoder zero at homing).
PARAM_FIELDS = (
    ("cpar", _F, (NC_ROWS, 4), "", "the command path's constants (_kernels.C_* rows)"),
    ("JT_scaled", _F, (4, 4), "1/N, 1/N, 1/N, 1/(N·m)", "leg holding torques per unit wrench / their limits"),
    ("pid", _F, (8,), "", "the PID's packed gains (pid.PIDGains.packed)"),
    ("geometry", _F, (_NPACK,), "m", "packed geometry (mechanism.compiled)"),
    ("fourbar", _F, (7,), "m, rad", "packed four-bar (mechanism.compiled)"),
    ("assembly_sign", _F, (), "", "sign of det A at the home pose"),
    ("zero_angle", _F, (4,), "rad", "motor angles at the encoder zero"),
    ("zero_counts", _F, (4,), "counts", "encoder counts at the zero"),
    ("rad_per_count", _F, (), "rad", "one encoder count at the gearhead output"),
    ("box_opts", _F, (5,), "", "IK options of the task box's projection (limits and mode checked)"),
    ("box_lo", _F, (4,), "m, m, m, rad", "task box low corner"),
    ("box_hi", _F, (4,), "m, m, m, rad", "task box high corner"),
    ("free_lo", _F, (4,), "m, m, m, rad", "the approach's box: -inf (reachability only)"),
    ("free_hi", _F, (4,), "m, m, m, rad", "the approach's box: +inf"),
    ("neutral", _F, (4,), "m, m, m, rad", "neutral pose (the projection's centre, the skin model's zero)"),
    ("statics_opts", _F, (5,), "", "IK options of the statics (no limits, no mode)"),
    ("k_pad", _F, (4,), "N/m, N/m, N/m, N·m/rad", "fingerpad stiffness (the skin model)"),
    ("torque_scale", _F, (), "N·m/A", "gear ratio × efficiency × torque constant (motoring)"),
    ("current_limit", _F, (), "A", "the amplifier's limit (clips the feed-forward)"),
    ("soft_start_ticks", _I, (), "ticks", "length of the soft start"),
    ("feedforward", _I, (), "", "1: add the Jᵀ feed-forward current"),
)


def _dtype(spec: tuple) -> np.dtype:
    return np.dtype([(name, dt, shape) for name, dt, shape, _, _ in spec], align=True)


TICK_DTYPE = _dtype(TICK_FIELDS)
PARAM_DTYPE = _dtype(PARAM_FIELDS)
SAFETY_DTYPE = _dtype(SAFETY_FIELDS)


class TickData:
    """One tick's state (:data:`TICK_FIELDS`), preallocated once: each field is an attribute that is a view into
    the one record (scalars read as Python numbers and are set by assignment).

    Parameters
    ----------
    None

    Attributes
    ----------
    rec : numpy.ndarray, shape (1,), dtype TICK_DTYPE
        The record the compiled tick takes.
    """

    __slots__ = ("rec", "_views")

    def __init__(self) -> None:
        rec = np.zeros(1, dtype=TICK_DTYPE)
        object.__setattr__(self, "rec", rec)
        object.__setattr__(self, "_views", {n: rec[n][0] for n, _, shape, _, _ in TICK_FIELDS if shape != ()})
        self.reset_safety()

    def __getattr__(self, name: str) -> object:
        views = object.__getattribute__(self, "_views")
        if name in views:
            return views[name]
        rec = object.__getattribute__(self, "rec")
        if name in rec.dtype.names:
            return rec[name][0].item()
        raise AttributeError(f"TickData has no field {name!r}")

    def __setattr__(self, name: str, value: object) -> None:
        if name in self._views:
            self._views[name][...] = value
        elif name in self.rec.dtype.names:
            self.rec[name] = value
        else:
            raise AttributeError(f"TickData has no field {name!r}")

    def reset_safety(self) -> None:
        """Forget the supervisor's history and its verdict (at enable)."""
        self.sup_t_last = np.nan
        self.sup_has_last = 0
        self.sat_n = 0
        self.sat_sign = 0.0
        self.track_n = 0
        self.in_box = 0
        self.rule = 0
        self.trip_leg = 0

    def copy_record(self) -> np.ndarray:
        """A copy of the whole record (a warm-up restores it with :meth:`restore_record`).

        Returns
        -------
        numpy.ndarray, shape (1,), dtype TICK_DTYPE
        """
        return self.rec.copy()

    def restore_record(self, saved: np.ndarray) -> None:
        """Put back a record taken with :meth:`copy_record`.

        Parameters
        ----------
        saved : numpy.ndarray, shape (1,), dtype TICK_DTYPE
        """
        self.rec[...] = saved


def safety_params(**values: object) -> np.ndarray:
    """The supervisor's constants as one record (:data:`SAFETY_FIELDS`).

    Parameters
    ----------
    **values : float, int or array_like
        One value per field of :data:`SAFETY_FIELDS`, in its unit.

    Returns
    -------
    numpy.ndarray, shape (1,), dtype SAFETY_DTYPE
    """
    missing = set(SAFETY_DTYPE.names) - set(values)
    if missing:
        raise TypeError(f"safety_params needs {sorted(missing)}")
    rec = np.zeros(1, dtype=SAFETY_DTYPE)
    for k, v in values.items():
        rec[k] = v
    return rec
