"""The safety supervisor of the haptic pipeline: rules checked on the CANDIDATE currents, before anything is written.

Every tick :meth:`SafetySupervisor.check` gets what the tick measured (motor angles from the encoders, the pose from
FK, the pipeline time) and what it is about to write (the candidate currents, the pose target). Any rule that fires
latches: the pipeline writes zero instead of the candidate on that same tick and on every later one, so the time to
zero current of a rule is its detection time (no tick with a current computed from a bad reading reaches the
backend). The rules, in the order :meth:`SafetySupervisor.check` applies them (the first that fires is the
reason), with the limits of :class:`SafetyLimits` (:data:`RULES`, from which this table is made):

{rules}

The limits for the speed and stall rules come from the model (docs/device-facts.md §3: no-load speed, gear ratio,
encoder resolution, current limit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Callable

import numpy as np
from origami_haptics.control import _safety_kernels as SK
from origami_haptics.control.tickdata import TickData, safety_params
from origami_haptics.errors import InputError
from origami_haptics.mechanism.compiled import compiled

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["SafetyLimits", "SafetySupervisor", "Rule", "RuleSpec", "RULES", "RULE_CODES", "ORDER", "rules_table"]


class Rule(str, Enum):
    """The rule that tripped (the value is what logs and reports show)."""

    NON_FINITE = "non-finite"
    ASSEMBLY = "assembly"
    SPEED = "speed"
    BACKEND = "backend fault"
    CURRENT = "current limit"
    STALL = "stall"
    TRACKING = "tracking"
    BOX = "box"
    GAP = "gap"
    STOP = "stop"
    ERROR = "error"


@dataclass(frozen=True)
class RuleSpec:
    """One safety rule as data: what it watches, when it fires, which limits it uses, how fast it detects, its
    code in the compiled check and how a trip of it is worded.

    Attributes
    ----------
    rule : Rule
    fires_when : str
        The condition, in words (limits named by their :class:`SafetyLimits` field).
    limits : tuple of str
        The :class:`SafetyLimits` fields (or model values) it uses.
    detection : str
        Its detection time: the time to zero current, since a trip writes zero on the same tick.
    code : int
        Its code in the compiled check (``_safety_kernels``: ``check_rules`` runs its function for this code).
    words : callable
        ``words(supervisor, backend_fault) -> str``: the reason of a trip, from the numbers the compiled check left
        in the record's ``trip_*`` fields.
    """

    rule: Rule
    fires_when: str
    limits: tuple
    detection: str
    code: int
    words: Callable[["SafetySupervisor", "str | None"], str]


# the reasons in words, one per rule (the compiled check leaves the leg or axis in trip_leg and the numbers it
# quotes in trip_value / trip_vec)
def _say_gap(s: "SafetySupervisor", fault: str | None) -> str:
    return (f"{s.data.trip_value[0] * 1e3:.1f} ms since the last write (limit {s.limits.max_gap * 1e3:.1f} ms): "
            "the loop was starved or blocked")


def _say_non_finite(s: "SafetySupervisor", fault: str | None) -> str:
    return "non-finite value in encoder angles, pose, target or candidate currents"


def _say_assembly(s: "SafetySupervisor", fault: str | None) -> str:
    return (f"the encoders read motor angles {np.degrees(s.data.trip_vec).round(2)}° at which the mechanism cannot "
            "be assembled (encoder fault or wrong calibration)")


def _say_speed(s: "SafetySupervisor", fault: str | None) -> str:
    d = s.data
    return (f"leg {d.trip_leg + 1}'s encoder moved {math.degrees(d.trip_value[0]):.3g}° in one tick, faster than the "
            f"motor can turn (limit {math.degrees(s.max_step):.3g}°): lost counts, a glitch or a runaway")


def _say_backend(s: "SafetySupervisor", fault: str | None) -> str:
    return f"hardware fault: {fault}"


def _say_current(s: "SafetySupervisor", fault: str | None) -> str:
    d = s.data
    return (f"candidate current {d.trip_value[0]:.4g} A on leg {d.trip_leg + 1} beyond the limit "
            f"{s.current_limit:.4g} A")


def _say_stall(s: "SafetySupervisor", fault: str | None) -> str:
    d, lim = s.data, s.limits
    v = d.trip_value
    counts = v[2] / s._stall_move * lim.stall_counts
    why = "moves against it (flipped encoder or motor sign)" if d.trip_vec[0] == 1.0 else \
        "stays still with no load at the measured pose that would hold it (frozen encoder or jam)"
    return (f"leg {d.trip_leg + 1}: current saturated at {v[0]:+.3g} A for {int(v[1]) * s.period * 1e3:.1f} ms "
            f"and its encoder moved {counts:+.0f} counts along it: it {why}")


def _say_tracking(s: "SafetySupervisor", fault: str | None) -> str:
    d, k = s.data, s.data.trip_leg
    v, tr = d.trip_value, s._track.tolist()
    unit, f = ("°", math.degrees(1)) if k == 3 else ("mm", 1e3)
    return (f"the pose has been off its target by {v[0] * f:.3g} {unit} along {'xyzθ'[k]} for "
            f"{int(v[1]) * s.period * 1e3:.1f} ms (limit {tr[k] * f:.3g} {unit} for "
            f"{s.limits.tracking_window * 1e3:.1f} ms)")


def _say_box(s: "SafetySupervisor", fault: str | None) -> str:
    vec = s.data.trip_vec
    return (f"the pose {np.round(vec[:3] * 1e3, 2)} mm, {math.degrees(vec[3]):.2f}° left the task box and its "
            "margin")


#: Every rule, in the order :meth:`SafetySupervisor.check` applies them (tests/test_safety_rules.py injects faults
#: in every combination and checks that the first of them here is the reason). The compiled check applies them in
#: this order (:data:`ORDER`) and the README's fault table is made from it. Adding a rule: its record here (with
#: its code and its words), its function in ``_safety_kernels`` (one branch of ``check_rules`` runs it for its
#: code; tests/test_safety_rules.py fails if a record's code has none), and a fault-injection test.
RULES = (
    RuleSpec(Rule.GAP, "more than ``max_gap`` of pipeline time since the last write", ("max_gap",), "the next tick",
             SK.GAP, _say_gap),
    RuleSpec(Rule.NON_FINITE, "an encoder angle, the pose, the target or a candidate current is NaN or infinite", (),
             "the tick", SK.NON_FINITE, _say_non_finite),
    RuleSpec(Rule.ASSEMBLY, "the encoders read a pose at which the mechanism cannot be assembled", (), "the tick",
             SK.ASSEMBLY, _say_assembly),
    RuleSpec(Rule.SPEED, "a gearhead output moved faster than ``speed_margin`` × its no-load speed (a counter "
             "glitch, lost counts, a runaway)", ("speed_margin", "motor.no_load_speed", "gearhead.ratio"), "the tick",
             SK.SPEED, _say_speed),
    RuleSpec(Rule.BACKEND, "the backend reports a fault (quadrature error, board watchdog tripped)", (), "the tick",
             SK.BACKEND, _say_backend),
    RuleSpec(Rule.CURRENT, "a candidate beyond the amplifier's limit (a bug upstream)", ("amplifier.current_limit",),
             "the tick", SK.CURRENT, _say_current),
    RuleSpec(Rule.STALL, "a motor at ≥ ``stall_fraction`` of the current limit for ``stall_window`` whose encoder "
             "moved ``stall_counts`` against the current (flipped sign), or fewer than that along it while the load "
             "at the measured pose needs < ``load_fraction`` of its current (frozen)",
             ("stall_fraction", "stall_window", "stall_counts", "load_fraction"), "``stall_window``", SK.STALL,
             _say_stall),
    RuleSpec(Rule.TRACKING, "the pose is off the target by more than ``tracking_error`` for ``tracking_window`` "
             "(not during the soft start)", ("tracking_error", "tracking_window"), "``tracking_window``",
             SK.TRACKING, _say_tracking),
    RuleSpec(Rule.BOX, "the pose leaves the task box grown by ``box_margin`` (after it has once been inside it: the "
             "device starts outside, in its fixture)", ("box_margin",), "the tick", SK.BOX, _say_box),
)
_SPEC_OF = {r.rule: r for r in RULES}


def rules_table(fmt: str = "rst") -> str:
    """:data:`RULES` as a table: reStructuredText (the module docstring's) or Markdown (the README's, which
    tests/test_safety_rules.py holds equal to this).

    Parameters
    ----------
    fmt : {"rst", "markdown"}

    Returns
    -------
    str
    """
    import textwrap

    if fmt == "markdown":
        rows = ["| order | rule | fires when | detected within |", "|---|---|---|---|"]
        rows += [f"| {k} | {r.rule.value} | {r.fires_when.replace('``', '`')} | {r.detection.replace('``', '`')} |"
                 for k, r in enumerate(RULES, 1)]
        return "\n".join(rows)
    if fmt != "rst":
        raise InputError(f"fmt must be 'rst' or 'markdown', got {fmt!r}")
    w0, w1, w2 = 16, 76, 20
    rows = [("rule", "fires when", "detected within")] + [(r.rule.value, r.fires_when, r.detection) for r in RULES]
    bar = f"{'=' * w0}  {'=' * w1}  {'=' * w2}"
    out = [bar]
    for k, (a, b, c) in enumerate(rows):
        lines = textwrap.wrap(b, w1) or [""]
        for j, line in enumerate(lines):
            out.append(f"{a if j == 0 else '':<{w0}}  {line:<{w1}}  {c if j == 0 else '':<{w2}}".rstrip())
        if k == 0:
            out.append(bar)
    out.append(bar)
    return "\n".join(out)


__doc__ = __doc__.replace("{rules}", rules_table())


@dataclass(frozen=True)
class SafetyLimits:
    """Limits of the supervisor's rules (see the module docstring).

    Attributes
    ----------
    max_gap : float [s]
        Longest pipeline time between two writes (wall time on hardware). ``math.inf`` switches the rule off.
    speed_margin : float
        Multiple of the gearhead output's no-load speed that no real motion exceeds.
    stall_window : float [s]
    stall_fraction : float
        Fraction of the current limit that counts as saturated.
    stall_counts : int
        Encoder counts a saturated motor must move along its current within ``stall_window`` (when the others move).
    load_fraction : float
        A saturated, still motor is plausible only if the finger's load at the measured pose (skin model, Jᵀ) needs
        at least this fraction of its current.
    tracking_error : tuple [m, m, m, rad]
    tracking_window : float [s]
    box_margin : tuple [m, m, m, rad]
    """

    max_gap: float = 0.005
    speed_margin: float = 1.2
    stall_window: float = 0.010
    stall_fraction: float = 0.95
    stall_counts: int = 4
    load_fraction: float = 0.5
    tracking_error: tuple = (0.003, 0.003, 0.003, math.radians(20.0))
    tracking_window: float = 0.010
    box_margin: tuple = (0.002, 0.002, 0.002, math.radians(10.0))

    def __post_init__(self) -> None:
        for name in ("max_gap", "speed_margin", "stall_window", "stall_fraction", "tracking_window"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0 and not math.isnan(v)):
                raise InputError(f"SafetyLimits.{name} must be a number > 0, got {v!r}")
        if not self.stall_fraction <= 1.0:
            raise InputError(f"SafetyLimits.stall_fraction must be within (0, 1], got {self.stall_fraction!r}")
        if isinstance(self.stall_counts, bool) or not isinstance(self.stall_counts, int) or self.stall_counts < 1:
            raise InputError(f"SafetyLimits.stall_counts must be an integer ≥ 1, got {self.stall_counts!r}")
        for name in ("tracking_error", "box_margin"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (4,) or not np.all(v > 0):
                raise InputError(f"SafetyLimits.{name} must be four numbers > 0 (m, m, m, rad), got {getattr(self, name)!r}")


#: Each rule's code in the compiled check (0 is "none"); STOP and ERROR are latched by Python (:meth:`trip`).
RULE_CODES = {**{r.rule: r.code for r in RULES}, Rule.STOP: SK.STOP, Rule.ERROR: SK.ERROR}
_RULE_OF_CODE = {v: k for k, v in RULE_CODES.items()}

#: The order the compiled check applies the rules in: the table's (tests/test_safety_rules.py).
ORDER = np.array([RULE_CODES[r.rule] for r in RULES], dtype=np.int64)
ORDER.setflags(write=False)


class SafetySupervisor:
    """The rules of the module docstring for one device; :meth:`check` returns None or the reason to stop.

    The rules run compiled (:mod:`origami_haptics.control._safety_kernels`) on the supervisor's fields of a
    :class:`~origami_haptics.control.tickdata.TickData` (the pipeline's own, so its tick checks in the same
    compiled call that computes the candidate) in the order of :data:`RULES`; Python only words the reason.

    Parameters
    ----------
    model : DeviceModel
    box_low, box_high : array_like (4,) [m, rad]
        The task box the pose targets are projected into.
    limits : SafetyLimits, optional
    rate : float, optional
        Control rate [Hz] (default the model's).
    data : TickData, optional
        The record that holds the supervisor's history (default: its own).
    """

    def __init__(self, model: "DeviceModel", box_low: object, box_high: object, limits: SafetyLimits | None = None,
                 *, rate: float | None = None, data: TickData | None = None) -> None:
        self.limits = lim = limits or SafetyLimits()
        rate = model.controller.rate if rate is None else float(rate)
        T = 1.0 / rate
        self.period = T
        # the fastest the gearhead output can turn (docs/device-facts.md §3: no-load speed / gear ratio), per tick
        self.max_step = lim.speed_margin * model.motor.no_load_speed / model.gearhead.ratio * T
        self.current_limit = model.amplifier.current_limit
        self._i_max = self.current_limit * (1 + 1e-9)
        self._i_sat = lim.stall_fraction * self.current_limit
        rad_per_count = compiled(model).rad_per_count
        self._stall_move = lim.stall_counts * rad_per_count
        self._count = rad_per_count
        self._stall_ticks = max(1, int(math.ceil(lim.stall_window * rate)))
        self._track_ticks = max(1, int(math.ceil(lim.tracking_window * rate)))
        self._track = np.asarray(lim.tracking_error, dtype=float)
        m = np.asarray(lim.box_margin, dtype=float)
        self._lo = np.asarray(box_low, dtype=float) - m
        self._hi = np.asarray(box_high, dtype=float) + m
        self.params = safety_params(max_gap=lim.max_gap, max_step=self.max_step, i_max=self._i_max,
                                    i_sat=self._i_sat, stall_move=self._stall_move, count=self._count,
                                    stall_ticks=self._stall_ticks, track_ticks=self._track_ticks, track=self._track,
                                    lo=self._lo, hi=self._hi, load_fraction=lim.load_fraction)
        self.data = TickData() if data is None else data
        #: callable () -> (4,) currents [A] that hold the load the finger puts on the tactor at the measured pose
        self.load = None
        self._no_load = np.zeros(4)
        self._fault: str | None = None
        self.reset()

    def reset(self) -> None:
        """Forget the history (at enable): the first tick after it has nothing to compare with."""
        self.data.reset_safety()
        self.rule: Rule | None = None
        self.reason: str | None = None

    def trip(self, rule: Rule, reason: str) -> str:
        """Latch ``reason`` (the first one wins) and return it.

        Parameters
        ----------
        rule : Rule
            The rule that tripped.
        reason : str
            Human-readable reason.

        Returns
        -------
        str
            The latched reason (the first trip's, if one was already latched).
        """
        self.latched()  # a rule the compiled check latched comes first
        if self.reason is None:
            self.rule, self.reason = rule, reason
            self.data.rule = RULE_CODES[rule]
        return self.reason

    def check(self, t: float, angles: np.ndarray, pose: np.ndarray, target: np.ndarray, candidate: np.ndarray,
              backend_fault: str | None, assembled: bool = True, ramping: bool = False) -> str | None:
        """None if ``candidate`` [A] may be written at pipeline time ``t`` [s], else the reason (latched).

        ``angles`` [rad] are the motor angles read this tick, ``pose`` [m, rad] the pose from them, ``target`` the
        pose target [m, rad] after projection and rate limit; while ``ramping`` (the soft start scales the currents
        down) the tracking rule waits.

        Parameters
        ----------
        t : float
            Pipeline time [s].
        angles : numpy.ndarray, shape (4,)
            Motor (gearhead output) angles read this tick [rad].
        pose, target : numpy.ndarray, shape (4,)
            Measured pose and pose target (x, y, z [m], θ [rad]).
        candidate : numpy.ndarray, shape (4,)
            Candidate motor currents [A].
        backend_fault : str or None
            The backend's fault, if any.
        assembled : bool
            False if the mechanism cannot be assembled at ``angles``.
        ramping : bool
            True during the soft start (the tracking rule waits).

        Returns
        -------
        str or None
            None if the candidate may be written, else the (latched) reason to stop.
        """
        if self.reason is not None:
            return self.reason
        d, c = self.data.rec, self.params
        a, p, g, i = (np.ascontiguousarray(v, dtype=float) for v in (angles, pose, target, candidate))
        load = self._no_load
        if self.load is not None and SK.stall_needs_load(d[0], c[0], a, i):
            load = np.asarray(self.load(), dtype=float).reshape(4)
        code = SK.check_rules(d, c, ORDER, float(t), a, p, g, i, bool(backend_fault), bool(assembled), bool(ramping),
                              load)
        return None if code == 0 else self.latched(backend_fault)

    def latched(self, backend_fault: str | None = None) -> str | None:
        """The reason of the rule the compiled check latched in the record (worded once, then kept), or None.

        Parameters
        ----------
        backend_fault : str, optional
            The backend's fault text (the backend rule quotes it).

        Returns
        -------
        str or None
        """
        if self.reason is None and self.data.rule != 0:
            rule = _RULE_OF_CODE[self.data.rule]
            self.rule, self.reason = rule, self.explain(rule, backend_fault)
        return self.reason

    def explain(self, rule: Rule, backend_fault: str | None = None) -> str:
        """The reason in words for a trip of ``rule`` that the compiled check recorded (its leg or axis and the
        numbers it quotes are in the record's ``trip_*`` fields).

        Parameters
        ----------
        rule : Rule
        backend_fault : str, optional

        Returns
        -------
        str
        """
        spec = _SPEC_OF.get(rule)
        if spec is not None:
            return spec.words(self, backend_fault)
        return rule.value
