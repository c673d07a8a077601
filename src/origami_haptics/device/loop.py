"""The real-time loop around the one haptic pipeline: fixed period, absolute deadlines, statistics, and every way out
ending at zero current.

Each tick: ``source(pipeline, t)`` (the finger poses, or None after commanding the pipeline directly), then
:meth:`control.haptic.HapticPipeline.step` at pipeline time t, which checks every safety rule on the candidate
currents before it writes (:mod:`control.safety`), then a log record. ``clock="wall"``: t is wall time since the
start and the run lasts ``duration`` seconds of wall time; the pipeline's gap rule (``SafetyLimits.max_gap``) then
trips when the loop is starved or blocked, on the first tick after the gap, before anything is written, and the
board's watchdog (20 ms) zeroes the outputs during the gap itself. ``clock="sim"``: t = k T, no sleeping (the
simulated device advances one period per tick): the demos' time base, for reproducible runs.

Scheduling (wall clock): under SCHED_FIFO (:func:`realtime`) the loop sleeps to each absolute deadline with
``clock_nanosleep(TIMER_ABSTIME)`` (spinning would use up the kernel's real-time budget); without it, it sleeps to
``spin`` before the deadline and spins the rest (sleep's wake-up latency under the normal scheduler is the jitter).
Garbage collection is off while the loop runs and the interpreter's switch interval is shortened to 0.5 ms, so a
normal-priority thread holding the GIL keeps the loop waiting at most that long.

Every exit of :meth:`RealTimeLoop.run` — duration reached, a safety trip, :meth:`RealTimeLoop.stop` from any thread,
SIGTERM (with ``handle_signals``), Ctrl-C, an exception anywhere, a failing log writer — writes zero current before
it returns or raises.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import math
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
from origami_haptics.errors import InputError

__all__ = ["LoopStats", "RealTimeLoop", "RealtimeReport", "realtime"]

DURATION = "duration reached"


@dataclass(frozen=True)
class LoopStats:
    """What a run achieved: ticks, duration [s] (wall time), achieved rate [Hz], period jitter |period − T|
    percentiles [s], overruns, the longest gap between two ticks [s], the longest tick compute [s], why it stopped.

    Attributes
    ----------
    ticks : int
        Ticks run.
    duration : float
        Wall time of the run [s].
    rate : float
        Achieved rate [Hz].
    jitter_p50, jitter_p99, jitter_max : float
        Median, 99th percentile and largest period jitter |period − T| [s].
    overruns : int
        Ticks that ended after their deadline.
    max_compute : float
        Longest tick compute (source, step, log) [s].
    stop_reason : str
        Why the run ended (``"duration reached"``, a safety trip, a stop...).
    max_gap : float
        Longest time between two ticks [s].
    """

    ticks: int
    duration: float
    rate: float
    jitter_p50: float
    jitter_p99: float
    jitter_max: float
    overruns: int
    max_compute: float
    stop_reason: str
    max_gap: float = 0.0

    def to_dict(self) -> dict:
        """The fields as a plain dict (for JSON).

        Returns
        -------
        dict
            Field name → value (units as the attributes).
        """
        return dict(self.__dict__)


@dataclass(frozen=True)
class RealtimeReport:
    """What :func:`realtime` obtained: SCHED_FIFO and its priority (0 if refused), the CPU the process is pinned
    to (None if not), whether memory is locked, and the reasons for anything refused.

    Attributes
    ----------
    fifo : bool
        SCHED_FIFO granted.
    priority : int
        Its priority (1-99; 0 if refused).
    cpu : int or None
        The CPU the process is pinned to.
    memory_locked : bool
        ``mlockall`` succeeded.
    notes : tuple of str
        The reasons for anything refused.
    """

    fifo: bool
    priority: int
    cpu: int | None
    memory_locked: bool
    notes: tuple

    def to_dict(self) -> dict:
        """The fields as a plain dict (for JSON).

        Returns
        -------
        dict
        """
        return {"fifo": self.fifo, "priority": self.priority, "cpu": self.cpu, "memory_locked": self.memory_locked,
                "notes": list(self.notes)}


def realtime(priority: int | None = 80, cpu: int | None = -1, lock_memory: bool = True) -> RealtimeReport:
    """Ask Linux for real-time service for this process and say what was granted.

    Parameters
    ----------
    priority : int or None
        SCHED_FIFO priority 1-99 (None: stay on the normal scheduler).
    cpu : int or None
        Pin the process to this CPU (−1: the last one; None: do not pin).
    lock_memory : bool
        ``mlockall(MCL_CURRENT | MCL_FUTURE)``: no page fault in the loop.

    Returns
    -------
    RealtimeReport
        What was granted, and why anything was refused.
    """
    notes = []
    fifo, prio, pinned, locked = False, 0, None, False
    if priority is not None:
        if isinstance(priority, bool) or not isinstance(priority, int) or not 1 <= priority <= 99:
            raise InputError(f"SCHED_FIFO priority must be an integer 1..99, got {priority!r}")
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            fifo, prio = True, priority
        except (OSError, AttributeError) as exc:
            notes.append(f"SCHED_FIFO refused ({getattr(exc, 'strerror', None) or exc}; needs CAP_SYS_NICE or an "
                         "rtprio limit, e.g. in /etc/security/limits.conf)")
    if cpu is not None and hasattr(os, "sched_setaffinity"):
        cpus = sorted(os.sched_getaffinity(0))
        c = cpus[-1] if cpu == -1 else cpu
        try:
            os.sched_setaffinity(0, {c})
            pinned = c
        except OSError as exc:
            notes.append(f"pinning to CPU {c} refused ({exc.strerror})")
    if lock_memory:
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
            if libc.mlockall(3) == 0:  # MCL_CURRENT | MCL_FUTURE
                locked = True
            else:
                notes.append(f"mlockall refused ({os.strerror(ctypes.get_errno())}; raise the memlock limit)")
        except (OSError, AttributeError) as exc:
            notes.append(f"mlockall unavailable ({exc})")
    return RealtimeReport(fifo, prio, pinned, locked, tuple(notes))


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def _abs_sleeper() -> Callable[[float], None] | None:
    """``sleep_until(t)`` on CLOCK_MONOTONIC (the clock of time.perf_counter on Linux) with TIMER_ABSTIME, or None."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
        fn = libc.clock_nanosleep
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec), ctypes.c_void_p]
    ts = _Timespec()
    ref = ctypes.byref(ts)

    def sleep_until(t: float) -> None:
        sec = int(t)
        ts.tv_sec, ts.tv_nsec = sec, int((t - sec) * 1e9)
        fn(1, 1, ref, None)  # CLOCK_MONOTONIC, TIMER_ABSTIME (the GIL is released during the call)

    return sleep_until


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
    """

    #: Columns of the per-tick log record (SI units).
    LOG_COLUMNS = ["t_s", "x_m", "y_m", "z_m", "theta_rad", "i1_A", "i2_A", "i3_A", "i4_A", "compute_s"]

    def __init__(self, pipeline, source: Callable | None = None, *, rate: float | None = None, spin: float = 1e-3,  # noqa: ANN001
                 logger=None, clock: str = "wall", max_missed: int = 20, fifo: bool = False,  # noqa: ANN001
                 handle_signals: bool = False, on_record: Callable | None = None, record_every: int = 1) -> None:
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
        self._stop = threading.Event()
        self._stop_reason = "emergency stop"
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
        self._stop_reason = reason
        self._stop.set()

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
        T = self.period
        n_cap = int(math.ceil(duration / T)) + (1 if self.clock == "sim" else int(0.1 * duration / T) + 16)
        periods, compute = np.zeros(n_cap), np.zeros(n_cap)
        pipe, log, row = self.pipeline, self.logger, self._row
        sim = self.clock == "sim"
        sleep_until = _abs_sleeper() if self.fifo else None
        reason = DURATION
        overruns = missed = k = 0
        gc_was = gc.isenabled()
        switch_was = sys.getswitchinterval()
        old_term = None
        if self.handle_signals and threading.current_thread() is threading.main_thread():
            old_term = signal.signal(signal.SIGTERM, lambda *_: self.stop("terminated (SIGTERM: ohd stop or kill)"))
        start = time.perf_counter()
        try:
            gc.disable()
            # a normal-priority thread (the log writer) holding the GIL keeps the loop waiting up to this long
            sys.setswitchinterval(5e-4)
            deadline = start + T
            last = start
            end = start + duration
            while k < n_cap:
                if self._stop.is_set():
                    reason = self._stop_reason
                    break
                t0 = time.perf_counter()
                if not sim and t0 >= end:
                    break
                t = k * T if sim else t0 - start
                try:
                    fingers = self.source(pipe, t)
                    # the step's time is read after the source: a source that blocked shows as a gap right here
                    want = self.on_record is not None and k % self.record_every == 0
                    rec = pipe.step(fingers, t if sim else time.perf_counter() - start, record=want)
                    if want:
                        self.on_record(rec)
                except Exception as exc:  # noqa: BLE001 - any failure in the tick ends in the safe state
                    pipe.stop(f"error in the tick: {type(exc).__name__}: {exc}")
                t1 = time.perf_counter()
                compute[k] = t1 - t0
                if pipe.fault is not None:
                    reason = pipe.fault
                    periods[k] = t1 - last
                    k += 1
                    break
                if log is not None:
                    if log.error is not None:
                        reason = f"the log writer failed: {log.error}"
                        periods[k] = t1 - last
                        k += 1
                        break
                    row[0] = t
                    row[1:5] = pipe.pose
                    row[5:9] = pipe.backend.currents
                    row[9] = t1 - t0
                    log.log(row)
                if sim:
                    periods[k] = T
                    k += 1
                    if k * T >= duration - 1e-12:
                        break
                    continue
                if t1 > deadline:
                    overruns += 1
                    missed += 1
                    deadline = t1 + T  # re-anchor: no burst of catch-up ticks
                    if missed > self.max_missed:
                        reason = f"{missed} deadlines missed in a row"
                        periods[k] = t1 - last
                        k += 1
                        break
                else:
                    missed = 0
                    if sleep_until is not None:
                        sleep_until(deadline)
                    else:
                        slack = deadline - time.perf_counter() - self.spin
                        if slack > 0:
                            time.sleep(slack)
                        while time.perf_counter() < deadline:
                            pass
                    deadline += T
                now = time.perf_counter()
                periods[k] = now - last
                last = now
                k += 1
        except KeyboardInterrupt:
            reason = "interrupted (Ctrl-C)"
        except BaseException as exc:
            pipe.stop(f"error in the loop: {type(exc).__name__}: {exc}")
            raise
        finally:
            # every way out: zero current (a duration that ends is no exception: nothing keeps kicking after this)
            pipe.stop(None if reason == DURATION or reason == pipe.fault else reason)
            sys.setswitchinterval(switch_was)
            if gc_was:
                gc.enable()
            if old_term is not None:
                signal.signal(signal.SIGTERM, old_term)
        wall = time.perf_counter() - start
        jit = np.abs(periods[:k] - T) if k else np.zeros(1)
        return LoopStats(
            ticks=k, duration=wall, rate=k / wall if wall > 0 else 0.0,
            jitter_p50=float(np.percentile(jit, 50)), jitter_p99=float(np.percentile(jit, 99)),
            jitter_max=float(np.max(jit)), overruns=overruns, max_compute=float(np.max(compute[:k])) if k else 0.0,
            stop_reason=reason, max_gap=float(np.max(periods[:k])) if k else 0.0,
        )
