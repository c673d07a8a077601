"""The statistics of the one paced loop (:mod:`control.loop`): :class:`LoopStats`, the record every loop reports
(``ohd run``, the bridge's state stream, the live view), and :class:`LoopMeter`, which the loop's thread writes as it
runs and others read."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from origami_haptics.errors import InputError

__all__ = ["LoopStats", "LoopMeter", "HookStats"]


@dataclass(frozen=True)
class HookStats:
    """How one hook used its budget.

    Attributes
    ----------
    name : str
    calls : int
        Calls of ``before`` and ``after`` together.
    over_budget : int
        Calls that took longer than the budget.
    max_seconds : float
        The longest call [s].
    budget : float
        Its budget per call [s].
    """

    name: str
    calls: int
    over_budget: int
    max_seconds: float
    budget: float


@dataclass(frozen=True)
class LoopStats:
    """What a loop achieved (the one statistics record of the project: ``ohd run``, the bridge's state stream and
    the live view all report this).

    Attributes
    ----------
    ticks : int
        Ticks run.
    duration : float
        Wall time of the run [s].
    rate : float
        Achieved rate [Hz] (ticks over wall time; over the recent window for a running loop).
    jitter_p50, jitter_p99, jitter_max : float
        Median, 99th percentile and largest period jitter |period − T| [s].
    overruns : int
        Ticks that ended after the next tick was due.
    max_compute : float
        Longest tick (hooks and step) [s].
    stop_reason : str
        Why the run ended (``"duration reached"``, a safety trip, a stop...; empty while running).
    max_gap : float
        Longest time between two tick starts, or from the start of the tick that stopped the loop to its end [s].
    compute_mean : float
        Mean tick compute [s].
    nominal_rate : float
        The rate asked for [Hz].
    late_max : float
        Latest start of a tick against its deadline [s].
    worst_overrun : float
        How far past the next deadline the worst overrun ended [s].
    hooks : tuple of HookStats
        Per hook: calls, calls over budget, longest call.
    """

    ticks: int = 0
    duration: float = 0.0
    rate: float = 0.0
    jitter_p50: float = 0.0
    jitter_p99: float = 0.0
    jitter_max: float = 0.0
    overruns: int = 0
    max_compute: float = 0.0
    stop_reason: str = ""
    max_gap: float = 0.0
    compute_mean: float = 0.0
    nominal_rate: float = 0.0
    late_max: float = 0.0
    worst_overrun: float = 0.0
    hooks: tuple = ()

    def to_dict(self) -> dict:
        """The fields as plain values (for JSON; hooks as dicts).

        Returns
        -------
        dict
            Field name → value (units as the attributes).
        """
        d = dict(self.__dict__)
        d["hooks"] = [dict(h.__dict__) for h in self.hooks]
        return d

    #: The numbers a live view shows, in the order of :meth:`as_array`.
    ARRAY_FIELDS = ("rate", "ticks", "overruns", "jitter_p99", "compute_mean")

    def as_array(self) -> np.ndarray:
        """The live view's numbers as a vector (:attr:`ARRAY_FIELDS`).

        Returns
        -------
        numpy.ndarray, shape (5,)
            rate [Hz], ticks, overruns, jitter_p99 [s], compute_mean [s].
        """
        return np.array([float(getattr(self, f)) for f in self.ARRAY_FIELDS])

    @classmethod
    def from_array(cls, a: object) -> "LoopStats":
        """The inverse of :meth:`as_array`.

        Parameters
        ----------
        a : array_like, shape (5,)

        Returns
        -------
        LoopStats
        """
        v = [float(x) for x in np.asarray(a, dtype=float).reshape(5)]
        return cls(rate=v[0], ticks=int(v[1]), overruns=int(v[2]), jitter_p99=v[3], compute_mean=v[4])


class LoopMeter:
    """The running statistics of a loop, written by the loop's thread alone (other threads read numbers, or take a
    :meth:`stats` picture). Rings of the last ``capacity`` periods and compute times; counters over the whole run.

    Parameters
    ----------
    rate : float
        Nominal rate [Hz].
    capacity : int
        Periods and compute times kept (a finite run sizes it to hold every tick).
    """

    def __init__(self, rate: float, capacity: int = 8192) -> None:
        if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
            raise InputError(f"loop rate must be a finite number > 0 Hz, got {rate!r}")
        if isinstance(capacity, bool) or not isinstance(capacity, int) or capacity < 1:
            raise InputError(f"capacity must be an integer ≥ 1, got {capacity!r}")
        self.rate = float(rate)
        self.period = 1.0 / self.rate
        self._periods = np.zeros(capacity)
        self._compute = np.zeros(capacity)
        self.reset()

    def reset(self) -> None:
        """Start counting anew."""
        self.ticks = 0
        self.overruns = 0
        self.worst_overrun = 0.0
        self.max_gap = 0.0
        self.late_mean = 0.0
        self.late_max = 0.0
        self.max_compute = 0.0
        self._n_periods = 0
        self._n_compute = 0
        self._last = -math.inf
        self._first = math.nan

    def tick(self, now: float, late: float) -> None:
        """Count a tick that starts at ``now`` [s], ``late`` [s] after its deadline.

        Parameters
        ----------
        now, late : float
        """
        self.ticks += 1
        if self._last > -math.inf:
            gap = now - self._last
            self._periods[self._n_periods % self._periods.size] = gap
            self._n_periods += 1
            if gap > self.max_gap:
                self.max_gap = gap
        else:
            self._first = now
        self._last = now
        self.late_mean += 0.01 * (late - self.late_mean)
        if late > self.late_max:
            self.late_max = late

    def period_done(self, seconds: float) -> None:
        """Record a period directly (the simulated clock, where no wall time passes between ticks).

        Parameters
        ----------
        seconds : float
        """
        self._periods[self._n_periods % self._periods.size] = seconds
        self._n_periods += 1
        self.max_gap = max(self.max_gap, seconds)

    def compute(self, seconds: float) -> None:
        """Record one tick's compute time [s].

        Parameters
        ----------
        seconds : float
        """
        self._compute[self._n_compute % self._compute.size] = seconds
        self._n_compute += 1
        if seconds > self.max_compute:
            self.max_compute = seconds

    def overrun(self, by: float) -> None:
        """Count one overrun that ended ``by`` seconds past the next deadline.

        Parameters
        ----------
        by : float
        """
        self.overruns += 1
        if by > self.worst_overrun:
            self.worst_overrun = by

    def reset_compute(self) -> None:
        """Forget the compute times recorded (e.g. at a scene change)."""
        self._n_compute = 0
        self.max_compute = 0.0

    def compute_percentiles(self) -> tuple[float, float]:
        """Median and 99th percentile of the recorded tick compute times.

        Returns
        -------
        p50, p99 : float
            [s]; NaN before any tick.
        """
        a = self._compute[:min(self._n_compute, self._compute.size)]
        return (float(np.percentile(a, 50)), float(np.percentile(a, 99))) if a.size else (math.nan, math.nan)

    def jitter(self) -> np.ndarray:
        """Period jitter |period − T| [s] of the kept periods, oldest first.

        Returns
        -------
        numpy.ndarray
        """
        n, c = self._n_periods, self._periods.size
        per = self._periods[:n] if n <= c else np.roll(self._periods, -(n % c))
        return np.abs(per - self.period)

    def compute_times(self) -> np.ndarray:
        """The kept tick compute times [s], oldest first.

        Returns
        -------
        numpy.ndarray
        """
        n, c = self._n_compute, self._compute.size
        return self._compute[:n].copy() if n <= c else np.roll(self._compute, -(n % c))

    def to_dict(self) -> dict:
        """The counters in milliseconds (the ``loop`` of a bridge state message).

        Returns
        -------
        dict
        """
        return {"ticks": self.ticks, "overruns": self.overruns, "worst_overrun_ms": self.worst_overrun * 1e3,
                "max_gap_ms": self.max_gap * 1e3, "late_mean_ms": self.late_mean * 1e3,
                "late_max_ms": self.late_max * 1e3}

    def live(self) -> LoopStats:
        """A cheap picture for a running loop (a partition, not percentiles: it may run inside the loop, ~25 µs):
        rate over the window, p99 jitter, mean compute.

        Returns
        -------
        LoopStats
        """
        n = min(self._n_periods, self._periods.size)
        m = min(self._n_compute, self._compute.size)
        if n == 0:
            return LoopStats(ticks=self.ticks, overruns=self.overruns, nominal_rate=self.rate, rate=self.rate)
        per = self._periods[:n]
        jit = np.abs(per - self.period)
        k = int(0.99 * (n - 1))
        return LoopStats(ticks=self.ticks, rate=float(n / per.sum()) if per.sum() > 0 else 0.0,
                         jitter_p99=float(np.partition(jit, k)[k]), overruns=self.overruns,
                         compute_mean=float(self._compute[:m].mean()) if m else 0.0, nominal_rate=self.rate,
                         max_gap=self.max_gap)

    def stats(self, stop_reason: str = "", duration: float | None = None, hooks: tuple = ()) -> LoopStats:
        """The full statistics (percentiles over the kept periods).

        Parameters
        ----------
        stop_reason : str
        duration : float, optional
            Wall time of the run [s] (default: first tick start to last).
        hooks : tuple of HookStats

        Returns
        -------
        LoopStats
        """
        n = min(self._n_periods, self._periods.size)
        m = min(self._n_compute, self._compute.size)
        jit = np.abs(self._periods[:n] - self.period) if n else np.zeros(1)
        wall = duration if duration is not None else (self._last - self._first if self.ticks > 1 else 0.0)
        return LoopStats(
            ticks=self.ticks, duration=wall, rate=self.ticks / wall if wall > 0 else 0.0,
            jitter_p50=float(np.percentile(jit, 50)), jitter_p99=float(np.percentile(jit, 99)),
            jitter_max=float(np.max(jit)), overruns=self.overruns, max_compute=self.max_compute,
            stop_reason=stop_reason, max_gap=self.max_gap,
            compute_mean=float(self._compute[:m].mean()) if m else 0.0, nominal_rate=self.rate,
            late_max=self.late_max, worst_overrun=self.worst_overrun, hooks=hooks)
