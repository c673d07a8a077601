"""The one paced loop of the project: fixed period, absolute deadlines, its statistics, real-time service, and hooks.

Everything that runs the haptic pipeline against a clock runs it here: ``ohd run`` (:class:`device.loop.RealTimeLoop`
is this loop with a finger source, a log and records as its step), the bridge (its inbound messages, pings and
state stream as hooks), the live view's interactive demos (the page's input and the frames as a hook). As MuJoCo has
one ``mj_step`` and rclpy one executor apart from the nodes it runs, the pacing, the statistics and the ways out exist
once; a layout test fails if a second paced loop or statistics class appears.

One tick of :meth:`PacedLoop.run`:

1. wait for the tick's start (wall clock): under SCHED_FIFO sleep to the absolute deadline with
   ``clock_nanosleep(TIMER_ABSTIME)``; otherwise sleep to ``spin`` before it and busy-wait the rest (a sleeping thread
   wakes 50–150 µs late on the project's VM, milliseconds on a loaded one). ``clock="sim"``: no waiting, t = k T;
2. each hook's ``before(t)``, then ``step(t, late)`` (the pipeline's tick), then each hook's ``after(t)``;
3. the statistics (:class:`LoopMeter`): period, lateness, compute, overruns. A tick that ends after the next one was
   due is an overrun; the deadline is re-anchored (no burst of catch-up ticks).

The hook protocol (:class:`Hook`): a hook is any object with ``before(t)`` and/or ``after(t)`` (t the loop time [s]),
a ``name`` and a ``budget`` [s] (default :data:`HOOK_BUDGET`). Both run in the loop's thread, between steps, with the
GIL held: a hook may read or hand on data without blocking (a non-blocking read of a pipe, ``put_nowait`` on a queue,
assigning one reference), never wait for another thread, a lock, the network or the disk. Each call is timed; one over
its budget is counted and reported in :attr:`LoopStats.hooks`, not stopped (the pipeline's gap rule stops a loop that
is really starved). A hook that raises ends the loop like a failing step: ``safe(reason)`` writes zero current.

Every exit of :meth:`PacedLoop.run` — duration reached, a step's stop reason, :meth:`PacedLoop.stop` from any thread,
SIGTERM (with ``handle_signals``), Ctrl-C, an exception anywhere — calls ``safe`` (zero current) before it returns or
raises. While the loop runs, garbage collection is off (unless ``gc_off=False``) and the interpreter's switch interval is ``switch_tick``
during the step (no other thread forces the loop out mid-tick) and ``switch_wait`` while it waits.
"""

from __future__ import annotations

import gc
import math
import signal
import sys
import threading
import time
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from origami_haptics.control._realtime import RealtimeReport, abs_sleeper, realtime
from origami_haptics.control.loopstats import HookStats, LoopMeter, LoopStats
from origami_haptics.errors import InputError

__all__ = ["PacedLoop", "LoopStats", "LoopMeter", "Hook", "HookStats", "HOOK_BUDGET", "RealtimeReport", "realtime",
           "DURATION"]

DURATION = "duration reached"
#: Default time budget of one hook call [s]: a tenth of the 1900 Hz period.
HOOK_BUDGET = 50e-6


class Hook(Protocol):
    """A per-tick extension of :class:`PacedLoop` (module docstring: what it may do, where and for how long).

    Attributes
    ----------
    name : str
    budget : float
        Time budget of one call [s] (:data:`HOOK_BUDGET` if absent).

    Parameters
    ----------
    *args, **kwargs
        A protocol is not instantiated; each hook documents its own constructor.
    """

    name: str

    def before(self, t: float) -> None:
        """Before the step, in the loop's thread (optional).

        Parameters
        ----------
        t : float
            Loop time [s].
        """

    def after(self, t: float) -> None:
        """After the step, in the loop's thread (optional).

        Parameters
        ----------
        t : float
            Loop time [s].
        """


@dataclass
class _HookRun:
    hook: object
    name: str
    budget: float
    before: Callable | None
    after: Callable | None
    calls: int = 0
    over: int = 0
    worst: float = 0.0

    def stats(self) -> HookStats:
        return HookStats(self.name, self.calls, self.over, self.worst, self.budget)




class PacedLoop:
    """``step(t, late)`` at a fixed rate with hooks around it (module docstring).

    Parameters
    ----------
    rate : float
        Loop rate [Hz].
    step : callable
        ``step(t, late)`` → None, or a reason (str) to stop; t is loop time [s], late how late the tick started [s].
    hooks : sequence of Hook
        Run in order before the step (``before``) and after it (``after``).
    safe : callable, optional
        ``safe(reason)`` on every way out (zero current); reason None for a normal end.
    clock : "wall" or "sim"
    fifo : bool
        Sleep to absolute deadlines (set it when :func:`realtime` granted SCHED_FIFO) instead of spinning.
    spin : float [s]
        Without ``fifo``, the last ``spin`` seconds before each deadline are busy-waited.
    max_missed : int, optional
        Consecutive overruns that stop the loop (None: never).
    switch_wait, switch_tick : float [s]
        The interpreter's switch interval while the loop waits and while it steps.
    handle_signals : bool
        Turn SIGTERM into :meth:`stop` while :meth:`run` runs (main thread only).
    meter : LoopMeter, optional
        Where the statistics go (others may read it live); default a new one.
    gc_off : bool
        Garbage collection off while the loop runs (no collection pause inside a tick). A loop that runs without end
        beside threads that build objects (the bridge's scenes, each a pipeline with reference cycles) keeps it on,
        or the cycles would never be freed.
    """

    def __init__(self, rate: float, step: Callable[[float, float], str | None], *, hooks: tuple | list = (),
                 safe: Callable[[str | None], None] | None = None, clock: str = "wall", fifo: bool = False,
                 spin: float = 1e-3, max_missed: int | None = None, switch_wait: float = 5e-4,
                 switch_tick: float = 5e-4, handle_signals: bool = False, meter: LoopMeter | None = None,
                 gc_off: bool = True) -> None:
        if not (isinstance(rate, (int, float)) and not isinstance(rate, bool) and math.isfinite(rate) and rate > 0):
            raise InputError(f"loop rate must be a finite number > 0 Hz, got {rate!r}")
        if clock not in ("wall", "sim"):
            raise InputError(f"clock must be 'wall' or 'sim', got {clock!r}")
        if not (math.isfinite(spin) and spin >= 0):
            raise InputError(f"spin must be a finite number ≥ 0 s, got {spin!r}")
        self.rate, self.period = float(rate), 1.0 / float(rate)
        self.step, self.safe, self.clock, self.fifo, self.spin = step, safe, clock, bool(fifo), float(spin)
        self.max_missed, self.switch_wait, self.switch_tick = max_missed, switch_wait, switch_tick
        self.handle_signals, self.gc_off = handle_signals, bool(gc_off)
        self.meter = meter if meter is not None else LoopMeter(self.rate)
        self._hooks = []
        for h in hooks:
            before, after = getattr(h, "before", None), getattr(h, "after", None)
            if before is None and after is None:
                raise InputError(f"hook {h!r} has neither before(t) nor after(t)")
            self._hooks.append(_HookRun(h, str(getattr(h, "name", type(h).__name__)),
                                        float(getattr(h, "budget", HOOK_BUDGET)), before, after))
        self._stop = threading.Event()
        self._stop_reason = "emergency stop"

    def stop(self, reason: str = "emergency stop") -> None:
        """End the loop at its next tick (any thread, or a signal handler); ``safe(reason)`` runs.

        Parameters
        ----------
        reason : str
        """
        self._stop_reason = reason
        self._stop.set()

    @property
    def stopping(self) -> bool:
        """Whether :meth:`stop` was called."""
        return self._stop.is_set()

    def _call(self, h: _HookRun, fn: Callable, t: float) -> None:
        c0 = time.perf_counter()
        fn(t)
        d = time.perf_counter() - c0
        h.calls += 1
        if d > h.budget:
            h.over += 1
        if d > h.worst:
            h.worst = d

    def run(self, duration: float | None = None) -> LoopStats:
        """Run for ``duration`` seconds (wall, or simulated with ``clock="sim"``; None: until stopped).

        Parameters
        ----------
        duration : float, optional
            Run time [s].

        Returns
        -------
        LoopStats
        """
        if duration is not None and not (isinstance(duration, (int, float)) and math.isfinite(duration)
                                         and duration > 0):
            raise InputError(f"duration must be a finite number > 0 s, got {duration}")
        T, sim, meter = self.period, self.clock == "sim", self.meter
        meter.reset()  # the statistics of this run
        if duration is not None:  # a finite run keeps every period: its percentiles are over the whole run
            n = int(math.ceil(duration / T)) + 16 + (0 if sim else int(0.1 * duration / T))
            if n > meter._periods.size:
                meter._periods, meter._compute = np.zeros(n), np.zeros(n)
        n_cap = math.inf if duration is None else int(math.ceil(duration / T)) + (1 if sim else 16 + int(0.1 * duration / T))
        sleep_until = abs_sleeper() if self.fifo and not sim else None
        befores = [(h, h.before) for h in self._hooks if h.before is not None]
        afters = [(h, h.after) for h in self._hooks if h.after is not None]
        call, step, clock, setsw = self._call, self.step, time.perf_counter, sys.setswitchinterval
        reason, k, missed = DURATION, 0, 0
        gc_was, switch_was, old_term = gc.isenabled(), sys.getswitchinterval(), None
        if self.handle_signals and threading.current_thread() is threading.main_thread():
            old_term = signal.signal(signal.SIGTERM, lambda *_: self.stop("terminated (SIGTERM: ohd stop or kill)"))
        start = clock()
        end = math.inf if duration is None or sim else start + duration
        deadline = start  # the start of the next tick
        failed = None
        try:
            if self.gc_off:
                gc.disable()
            while k < n_cap:
                if self._stop.is_set():
                    reason = self._stop_reason
                    break
                now = clock()
                if not sim and now < deadline:
                    setsw(self.switch_wait)
                    if sleep_until is not None:
                        sleep_until(deadline)
                    else:
                        if deadline - now > self.spin:
                            time.sleep(deadline - now - self.spin)
                        while clock() < deadline:
                            pass
                    now = clock()
                if now >= end:
                    break
                t = k * T if sim else now - start
                late = 0.0 if sim else now - deadline
                if sim:
                    meter.ticks += 1
                    meter.period_done(T)
                else:
                    meter.tick(now, late)
                for h, fn in befores:  # still under the wait's switch interval: a hook's system call hands the
                    call(h, fn, t)     # GIL to another thread only briefly
                setsw(self.switch_tick)
                r = step(t, late)
                for h, fn in afters:
                    call(h, fn, t)
                done = clock()
                meter.compute(done - now)
                k += 1
                if r is not None:
                    reason = r
                    # the loop was away from its clock for the whole of this last tick (a blocked source, a gap
                    # the rule caught): no next tick starts to measure it, so it counts as a gap here
                    if done - now > meter.max_gap:
                        meter.max_gap = done - now
                    break
                if sim:
                    if duration is not None and k * T >= duration - 1e-12:
                        break
                    continue
                deadline += T
                if done > deadline:  # ran into the next tick's slot: an overrun; re-anchor, do not catch up
                    meter.overrun(done - deadline)
                    deadline = done
                    missed += 1
                    if self.max_missed is not None and missed > self.max_missed:
                        reason = f"{missed} deadlines missed in a row"
                        break
                else:
                    missed = 0
        except KeyboardInterrupt:
            reason = "interrupted (Ctrl-C)"
        except BaseException as exc:
            failed = exc
            reason = f"error in the loop: {type(exc).__name__}: {exc}"
            raise
        finally:
            try:
                if self.safe is not None:  # every way out: zero current
                    self.safe(None if reason == DURATION and failed is None else reason)
            finally:
                setsw(switch_was)
                if gc_was:
                    gc.enable()
                if old_term is not None:
                    signal.signal(signal.SIGTERM, old_term)
        return meter.stats(reason, clock() - start, tuple(h.stats() for h in self._hooks))
