"""``ohd run``'s loop: the one paced loop (:mod:`control.loop`) stepping the one haptic pipeline, with a finger
source, a log and records, and every way out ending at zero current.

Each tick: ``source(pipeline, t)`` (the finger poses, or None after commanding the pipeline directly), then
:meth:`control.haptic.HapticPipeline.step` at pipeline time t, which checks every safety rule on the candidate
currents before it writes (:mod:`control.safety`), then a log record. ``clock="wall"``: t is wall time since the
start and the run lasts ``duration`` seconds of wall time; the pipeline's gap rule (``SafetyLimits.max_gap``) then
trips when the loop is starved or blocked, on the first tick after the gap, before anything is written, and the
board's watchdog (20 ms) zeroes the outputs during the gap itself. ``clock="sim"``: t = k T, no sleeping (the
simulated device advances one period per tick): the demos' time base, for reproducible runs.

Pacing, statistics, real-time service and the ways out are :class:`control.loop.PacedLoop`'s (re-exported here:
:func:`realtime`, :class:`LoopStats`). Every exit of :meth:`RealTimeLoop.run` — duration reached, a safety trip,
:meth:`RealTimeLoop.stop` from any thread, SIGTERM (with ``handle_signals``), Ctrl-C, an exception anywhere, a
failing log writer — writes zero current before it returns or raises.
"""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from origami_haptics.control.loop import LoopMeter, LoopStats, PacedLoop, RealtimeReport, realtime
from origami_haptics.errors import InputError

__all__ = ["LoopStats", "RealTimeLoop", "RealtimeReport", "realtime"]


class RealTimeLoop:
    """Run ``source(pipeline, t)`` and ``pipeline.step`` at a fixed rate (see the module docstring).

    Parameters
    ----------
    pipeline : control.haptic.HapticPipeline
        Opened, homed and enabled (a :class:`device.Device` is one).
    source : callable
        ``source(pipeline, t)`` → finger poses (n, 7) or None (it may command the pipeline directly).
    rate : float, optional
        Loop rate [Hz] (default: the pipeline's).
    spin : float [s]
        Without FIFO, the last ``spin`` seconds before each deadline are busy-waited.
    logger : runlog.RunLogger, optional
        One record per tick (:attr:`LOG_COLUMNS`), written by another thread; a writer failure stops the run.
    clock : "wall" or "sim"
    max_missed : int
        Consecutive missed deadlines that stop the run (the gap rule usually trips first).
    fifo : bool
        Sleep to absolute deadlines instead of spinning (set it when :func:`realtime` granted SCHED_FIFO).
    handle_signals : bool
        Turn SIGTERM into :meth:`stop` while :meth:`run` runs (main thread only).
    on_record : callable, optional
        ``on_record(record)`` gets a :class:`control.haptic.TickRecord` every ``record_every`` ticks (a live view,
        a bridge): it runs in the loop, so it must only hand the record on (e.g. ``queue.put_nowait``).
    record_every : int
    hooks : sequence of control.loop.Hook
        More per-tick work around the step (a live view, a bridge), under the hook protocol of :mod:`control.loop`.
    meter : control.loop.LoopMeter, optional
        Where the loop's statistics go while it runs (a bridge streams them to its application).
    """

    #: Columns of the per-tick log record (SI units).
    LOG_COLUMNS = ["t_s", "x_m", "y_m", "z_m", "theta_rad", "i1_A", "i2_A", "i3_A", "i4_A", "compute_s"]

    def __init__(self, pipeline, source: Callable | None = None, *, rate: float | None = None, spin: float = 1e-3,  # noqa: ANN001
                 logger=None, clock: str = "wall", max_missed: int = 20, fifo: bool = False,  # noqa: ANN001
                 handle_signals: bool = False, on_record: Callable | None = None, record_every: int = 1,
                 hooks: tuple = (), meter: LoopMeter | None = None) -> None:
        r = pipeline.rate if rate is None else rate
        if not (isinstance(r, (int, float)) and math.isfinite(r) and r > 0):
            raise InputError(f"loop rate must be a finite number > 0 Hz, got {r}")
        if clock not in ("wall", "sim"):
            raise InputError(f"clock must be 'wall' or 'sim', got {clock!r}")
        self.pipeline = pipeline
        self.device = pipeline
        self.source = source or (lambda p, t: None)
        self.period = 1.0 / r
        self.spin = spin
        self.logger = logger
        self.clock = clock
        self.max_missed = max_missed
        self.fifo = fifo
        self.handle_signals = handle_signals
        self._loop: PacedLoop | None = None
        self._stop_early: str | None = None
        self.hooks = tuple(hooks)
        self.meter = meter
        self._row = np.zeros(len(self.LOG_COLUMNS))
        if isinstance(record_every, bool) or not isinstance(record_every, int) or record_every < 1:
            raise InputError(f"record_every must be an integer ≥ 1, got {record_every!r}")
        self.on_record, self.record_every = on_record, record_every

    def stop(self, reason: str = "emergency stop") -> None:
        """Emergency stop, callable from any thread (or a signal handler): the loop ends at its next tick at zero
        current.

        Parameters
        ----------
        reason : str
            The run's stop reason.
        """
        loop = self._loop
        if loop is None:
            self._stop_early = reason  # before run(): it stops at its first tick
        else:
            loop.stop(reason)

    def run(self, duration: float) -> LoopStats:
        """Run for ``duration`` seconds (wall time, or simulated time with ``clock="sim"``), until stopped or tripped;
        always ends at zero current.

        Parameters
        ----------
        duration : float
            Run time [s].

        Returns
        -------
        LoopStats
        """
        if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
            raise InputError(f"duration must be a finite number > 0 s, got {duration}")
        pipe, log, row, source, on_record, every = (self.pipeline, self.logger, self._row, self.source,
                                                     self.on_record, self.record_every)
        sim = self.clock == "sim"
        start = [0.0]
        count = [0]
        perf = time.perf_counter

        def step(t: float, late: float) -> str | None:
            t0 = perf()
            k = count[0]
            count[0] = k + 1
            try:
                fingers = source(pipe, t)
                # the step's time is read after the source: a source that blocked shows as a gap right here
                want = on_record is not None and k % every == 0
                rec = pipe.step(fingers, t if sim else perf() - start[0], record=want)
                if want:
                    on_record(rec)
            except Exception as exc:  # noqa: BLE001 - any failure in the tick ends in the safe state
                pipe.stop(f"error in the tick: {type(exc).__name__}: {exc}")
            if pipe.fault is not None:
                return pipe.fault
            if log is not None:
                if log.error is not None:
                    return f"the log writer failed: {log.error}"
                row[0] = t
                row[1:5] = pipe.pose
                row[5:9] = pipe.backend.currents
                row[9] = perf() - t0
                log.log(row)
            return None

        def safe(reason: str | None) -> None:
            # a duration that ends is no fault: nothing keeps kicking the watchdog after this, zero current now
            pipe.stop(None if reason is None or reason == pipe.fault else reason)

        loop = PacedLoop(1.0 / self.period, step, hooks=self.hooks, safe=safe, clock=self.clock, fifo=self.fifo,
                         spin=self.spin, max_missed=self.max_missed, handle_signals=self.handle_signals,
                         meter=self.meter)
        self._loop = loop
        if self._stop_early is not None:
            loop.stop(self._stop_early)
        start[0] = perf()
        return loop.run(duration)
