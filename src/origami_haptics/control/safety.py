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
from typing import TYPE_CHECKING

import numpy as np
from origami_haptics.errors import InputError
from origami_haptics.mechanism.compiled import compiled

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["SafetyLimits", "SafetySupervisor", "Rule", "RuleSpec", "RULES", "rules_table"]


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
    """One safety rule as data: what it watches, when it fires, which limits it uses, how fast it detects.

    Attributes
    ----------
    rule : Rule
    fires_when : str
        The condition, in words (limits named by their :class:`SafetyLimits` field).
    limits : tuple of str
        The :class:`SafetyLimits` fields (or model values) it uses.
    detection : str
        Its detection time: the time to zero current, since a trip writes zero on the same tick.
    """

    rule: Rule
    fires_when: str
    limits: tuple
    detection: str


#: Every rule, in the order :meth:`SafetySupervisor.check` applies them (tests/test_safety_rules.py injects faults
#: in every combination and checks that the first of them here is the reason). Adding a rule: a record here, its
#: branch in ``check`` at the same place, a fault-injection test.
RULES = (
    RuleSpec(Rule.GAP, "more than ``max_gap`` of pipeline time since the last write", ("max_gap",), "the next tick"),
    RuleSpec(Rule.NON_FINITE, "an encoder angle, the pose, the target or a candidate current is NaN or infinite", (),
             "the tick"),
    RuleSpec(Rule.ASSEMBLY, "the encoders read a pose at which the mechanism cannot be assembled", (), "the tick"),
    RuleSpec(Rule.SPEED, "a gearhead output moved faster than ``speed_margin`` × its no-load speed (a counter "
             "glitch, lost counts, a runaway)", ("speed_margin", "motor.no_load_speed", "gearhead.ratio"), "the tick"),
    RuleSpec(Rule.BACKEND, "the backend reports a fault (quadrature error, board watchdog tripped)", (), "the tick"),
    RuleSpec(Rule.CURRENT, "a candidate beyond the amplifier's limit (a bug upstream)", ("amplifier.current_limit",),
             "the tick"),
    RuleSpec(Rule.STALL, "a motor at ≥ ``stall_fraction`` of the current limit for ``stall_window`` whose encoder "
             "moved ``stall_counts`` against the current (flipped sign), or fewer than that along it while the load "
             "at the measured pose needs < ``load_fraction`` of its current (frozen)",
             ("stall_fraction", "stall_window", "stall_counts", "load_fraction"), "``stall_window``"),
    RuleSpec(Rule.TRACKING, "the pose is off the target by more than ``tracking_error`` for ``tracking_window`` "
             "(not during the soft start)", ("tracking_error", "tracking_window"), "``tracking_window``"),
    RuleSpec(Rule.BOX, "the pose leaves the task box grown by ``box_margin`` (after it has once been inside it: the "
             "device starts outside, in its fixture)", ("box_margin",), "the tick"),
)


def rules_table() -> str:
    """:data:`RULES` as a reStructuredText table (the module docstring's).

    Returns
    -------
    str
    """
    import textwrap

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


def _finite_sum(v: list) -> bool:
    """Whether the sum of four floats is finite, summed left to right as numpy sums four numbers: a NaN or an
    infinity anywhere (or finite values whose sum overflows, as the rule always treated them) makes it False."""
    return math.isfinite(v[0] + v[1] + v[2] + v[3])


class SafetySupervisor:
    """The rules of the module docstring for one device; :meth:`check` returns None or the reason to stop.

    Parameters
    ----------
    model : DeviceModel
    box_low, box_high : array_like (4,) [m, rad]
        The task box the pose targets are projected into.
    limits : SafetyLimits, optional
    rate : float, optional
        Control rate [Hz] (default the model's).
    """

    def __init__(self, model: "DeviceModel", box_low: object, box_high: object, limits: SafetyLimits | None = None,
                 *, rate: float | None = None) -> None:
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
        self._lo_f, self._hi_f, self._track_f = self._lo.tolist(), self._hi.tolist(), self._track.tolist()
        # the per-tick state in plain Python floats: check runs every tick on four numbers, where one numpy call
        # costs more than the arithmetic (the rules and their order are those of the module docstring, unchanged)
        self._last = [0.0] * 4
        self._sat_start = [0.0] * 4
        self._sat_mid = [0.0] * 4
        self._sat_sign = [0.0] * 4
        self._sat_n = [0] * 4
        #: callable () -> (4,) currents [A] that hold the load the finger puts on the tactor at the measured pose
        self.load = None
        self.reset()

    def reset(self) -> None:
        """Forget the history (at enable): the first tick after it has nothing to compare with."""
        self._has_last = False
        self._t_last = math.nan
        self._sat_n[:] = [0] * 4
        self._sat_sign[:] = [0.0] * 4
        self._track_n = 0
        self._in_box = False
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
        if self.reason is None:
            self.rule, self.reason = rule, reason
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
        gap = t - self._t_last
        self._t_last = t
        if gap > self.limits.max_gap:  # NaN on the first tick compares False
            return self.trip(Rule.GAP, f"{gap * 1e3:.1f} ms since the last write (limit {self.limits.max_gap * 1e3:.1f} ms): "
                                       "the loop was starved or blocked")
        a, p, g, c = angles.tolist(), pose.tolist(), target.tolist(), candidate.tolist()
        if not (_finite_sum(a) and _finite_sum(p) and _finite_sum(g) and _finite_sum(c)):
            return self.trip(Rule.NON_FINITE, "non-finite value in encoder angles, pose, target or candidate currents")
        if not assembled:
            return self.trip(Rule.ASSEMBLY, f"the encoders read motor angles {np.degrees(angles).round(2)}° at which "
                                            "the mechanism cannot be assembled (encoder fault or wrong calibration)")
        if self._has_last:
            d = [abs(x - y) for x, y in zip(a, self._last)]
            m = max(d)
            if m > self.max_step:
                k = d.index(m)  # the first largest, as numpy's argmax
                return self.trip(Rule.SPEED, (
                    f"leg {k + 1}'s encoder moved {math.degrees(d[k]):.3g}° in one tick, faster than the motor can "
                    f"turn (limit {math.degrees(self.max_step):.3g}°): lost counts, a glitch or a runaway"))
        self._last = a
        self._has_last = True
        if backend_fault:
            return self.trip(Rule.BACKEND, f"hardware fault: {backend_fault}")
        d = [abs(x) for x in c]
        m = max(d)
        if m > self._i_max:
            k = d.index(m)
            return self.trip(Rule.CURRENT, f"candidate current {c[k]:.4g} A on leg {k + 1} beyond the limit "
                                           f"{self.current_limit:.4g} A")
        r = self._stall(a, c)
        if r is not None:
            return r
        d = [abs(x - y) for x, y in zip(p, g)]
        tr = self._track_f
        if not ramping and (d[0] > tr[0] or d[1] > tr[1] or d[2] > tr[2] or d[3] > tr[3]):
            self._track_n += 1
            if self._track_n >= self._track_ticks:
                ratio = [x / y for x, y in zip(d, tr)]
                k = ratio.index(max(ratio))
                unit, f = ("°", math.degrees(1)) if k == 3 else ("mm", 1e3)
                return self.trip(Rule.TRACKING, (
                    f"the pose has been off its target by {d[k] * f:.3g} {unit} along {'xyzθ'[k]} for "
                    f"{self._track_n * self.period * 1e3:.1f} ms (limit {tr[k] * f:.3g} {unit} for "
                    f"{self.limits.tracking_window * 1e3:.1f} ms)"))
        else:
            self._track_n = 0
        lo, hi = self._lo_f, self._hi_f
        if (lo[0] <= p[0] <= hi[0] and lo[1] <= p[1] <= hi[1] and lo[2] <= p[2] <= hi[2]
                and lo[3] <= p[3] <= hi[3]):
            self._in_box = True
        elif self._in_box:
            return self.trip(Rule.BOX, f"the pose {np.round(pose[:3] * 1e3, 2)} mm, {math.degrees(pose[3]):.2f}° left "
                                       "the task box and its margin")
        return None

    def _stall(self, angles: list, candidate: list) -> str | None:
        """A saturated motor must move along its current, unless a load holds it (a finger pressing harder than the
        device can push is a legitimate stall). It trips when its encoder moves against its current (a flipped sign),
        or stays still although the load the skin model gives at the measured pose needs far less current (a frozen
        encoder: the real motor turns, its reading does not). ``angles`` [rad] and ``candidate`` [A]: four floats each."""
        sign, n_sat, start, mid = self._sat_sign, self._sat_n, self._sat_start, self._sat_mid
        for i in range(4):
            c = candidate[i]
            s = 1.0 if c >= self._i_sat else (-1.0 if c <= -self._i_sat else 0.0)
            if s == 0.0 or s != sign[i]:
                sign[i] = s
                n_sat[i] = 0
                start[i] = angles[i]
                if s == 0.0:
                    continue
            n_sat[i] += 1
            if n_sat[i] == (self._stall_ticks + 1) // 2:
                mid[i] = angles[i]
            if n_sat[i] >= self._stall_ticks:
                moved = s * (angles[i] - start[i])
                # against the current AND not slowing down: a flipped sign accelerates the wrong way, while a motor
                # braking a fast move (full current against its speed, legitimately) slows down over the window
                first, second = s * (mid[i] - start[i]), s * (angles[i] - mid[i])
                wrong_way = moved <= -self._stall_move and second <= first + self._count
                frozen = False
                if not wrong_way and abs(moved) < self._stall_move:  # still: braking moves, a frozen one does not
                    # still at full current: only a load that needs that current explains it
                    hold = 0.0 if self.load is None else float(self.load()[i])
                    frozen = s * hold < self.limits.load_fraction * abs(c)
                if wrong_way or frozen:
                    counts = moved / self._stall_move * self.limits.stall_counts
                    why = "moves against it (flipped encoder or motor sign)" if wrong_way else \
                        "stays still with no load at the measured pose that would hold it (frozen encoder or jam)"
                    return self.trip(Rule.STALL, (
                        f"leg {i + 1}: current saturated at {c:+.3g} A for {n_sat[i] * self.period * 1e3:.1f} ms "
                        f"and its encoder moved {counts:+.0f} counts along it: it {why}"))
                n_sat[i] = 0  # judge the next window from here
                start[i] = angles[i]
                mid[i] = angles[i]
        return None
