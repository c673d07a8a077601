"""Real-time service from Linux for the paced loop (:mod:`control.loop`): SCHED_FIFO, a CPU of its own, locked
memory (:func:`realtime`), and a sleep to an absolute deadline on CLOCK_MONOTONIC (:func:`abs_sleeper`)."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
from dataclasses import dataclass
from typing import Callable

from origami_haptics.errors import InputError

__all__ = ["RealtimeReport", "realtime", "abs_sleeper"]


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


def abs_sleeper() -> Callable[[float], None] | None:
    """``sleep_until(t)`` on CLOCK_MONOTONIC (the clock of time.perf_counter on Linux) with TIMER_ABSTIME.

    Returns
    -------
    callable or None
        ``sleep_until(t)``, t [s] on time.perf_counter's clock; None where clock_nanosleep is not available.
    """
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
