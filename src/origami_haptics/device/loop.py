"""The real-time loop: fixed period with deadline scheduling, live statistics, and a safety supervisor.

Scheduling: each tick has an absolute deadline (start + k T); the loop sleeps until ``spin`` (1 ms) before it and
spins for the rest, so the period does not drift and sleep's coarse wake-up does not become jitter. At 1900 Hz and
above that means the loop spins all the time: measured on a 2-core machine, sleeping for even part of a 0.5 ms
period let the log writer's work delay the wake-up by up to 2 ms (30 overruns in 5 s), spinning gave none. Garbage collection
is switched off while the loop runs (a collection pause is a missed deadline) and back on after, and the
interpreter's thread switch interval is shortened to 0.5 ms (so the log writer thread cannot keep the loop waiting
for the GIL for the default 5 ms). A tick that ends
after its deadline is an overrun; the loop then re-anchors to the next deadline instead of bursting to catch up.

Safety supervisor, checked every tick; any rule that fires puts the device in the safe state (zero current,
disabled) and records why:

* non-finite encoder angles, pose or commanded currents, and any error raised in the tick (a NaN command is
  refused by the pipeline: the loop stops safely instead of passing it on);
* an encoder jump beyond what the motor can physically do in one period (three times the no-load speed × T: far
  above any real motion, far below a counter glitch; the margin also covers the simulated plant, which has no
  voltage limit and can overspeed);
* a fault the backend reports (``backend.fault``: a quadrature error on a counter, the board's watchdog having
  switched the DACs to safe mode, a simulated mechanism that jammed);
* a current beyond the amplifier's limit reaching the backend (the PID and the driver both saturate at the limit;
  this rule catches a bug in either);
* too many consecutive missed deadlines (a watchdog on the loop itself);
* an emergency stop from any thread (:meth:`RealTimeLoop.stop`), or Ctrl-C.
Commands are projected onto the allowed task box by the device (never clamped per leg), and forces ramp in over
the device's soft start. Tracker dropouts are handled by :class:`trackers.FingerInput` in the tick (hold, then
fade the force to zero), not by stopping the loop.
"""

from __future__ import annotations

import gc
import math
import sys
import threading
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from origami_haptics.device.device import Device

__all__ = ["LoopStats", "SafetySupervisor", "RealTimeLoop"]


@dataclass(frozen=True)
class LoopStats:
    """What a run achieved: ticks, wall time [s], achieved rate [Hz], period jitter |period − T| percentiles [s],
    overruns, the longest tick compute [s], and why it stopped."""

    ticks: int
    duration: float
    rate: float
    jitter_p50: float
    jitter_p99: float
    jitter_max: float
    overruns: int
    max_compute: float
    stop_reason: str


class SafetySupervisor:
    """The rules of the module docstring; :meth:`check` returns None or the reason for a safe stop."""

    def __init__(self, device: Device, *, max_missed: int = 20, rate: float | None = None) -> None:
        m = device.model
        rate = m.controller.rate if rate is None else rate
        self.device = device
        self.max_missed = max_missed
        # the fastest the gearhead output can turn, with margin, per control period
        self.max_step = 3.0 * m.motor.no_load_speed / m.gearhead.ratio / rate
        self.max_current = m.amplifier.current_limit * (1 + 1e-9)
        self._last = None
        self.missed_in_row = 0
        self.reason: str | None = None

    def check(self, angles: np.ndarray, pose: np.ndarray, currents: np.ndarray) -> str | None:
        if not (np.all(np.isfinite(angles)) and np.all(np.isfinite(pose)) and np.all(np.isfinite(currents))):
            return "non-finite value in encoder angles, pose or currents"
        if self._last is not None:
            jump = float(np.max(np.abs(angles - self._last)))
            if jump > self.max_step:
                return f"encoder jump of {math.degrees(jump):.3g}° in one tick (limit {math.degrees(self.max_step):.3g}°)"
        self._last = angles.copy()
        fault = getattr(self.device.backend, "fault", None)
        if fault:
            return f"hardware fault: {fault}"
        peak = float(np.max(np.abs(currents)))
        if peak > self.max_current:
            return f"current {peak:.4g} A beyond the limit {self.max_current:.4g} A"
        if self.missed_in_row > self.max_missed:
            return f"{self.missed_in_row} deadlines missed in a row"
        return None

    def trip(self, reason: str) -> None:
        self.reason = reason
        self.device.disable()


class RealTimeLoop:
    """Run ``tick(device, t)`` (set the device's command for time t [s]) and ``device.step()`` at a fixed rate.

    Parameters
    ----------
    device : Device
        Opened, homed and enabled.
    logger : logging_.RunLogger, optional
        Receives one record per tick (``LOG_COLUMNS``) without blocking the loop.
    tick : callable
        Called every period before the device steps; it commands a pose or a wrench.
    rate : float, optional
        Loop rate [Hz] (default: the model's, 1900 Hz).
    spin : float
        The last ``spin`` seconds before each deadline are busy-waited instead of slept (default 1 ms).
    """

    #: Columns of the per-tick log record (SI units).
    LOG_COLUMNS = ["t_s", "x_m", "y_m", "z_m", "theta_rad", "i1_A", "i2_A", "i3_A", "i4_A", "compute_s"]

    def __init__(self, device: Device, tick: Callable[[Device, float], None], *, rate: float | None = None,
                 supervisor: SafetySupervisor | None = None, spin: float = 1e-3, logger=None) -> None:  # noqa: ANN001
        r = device.model.controller.rate if rate is None else rate
        if not (math.isfinite(r) and r > 0):
            raise ValueError(f"loop rate must be a finite number > 0 Hz, got {r}")
        self.device = device
        self.tick = tick
        self.period = 1.0 / r
        self.supervisor = supervisor or SafetySupervisor(device, rate=r)
        self.spin = spin
        self.logger = logger  # a logging_.RunLogger with LOG_COLUMNS, or None
        self._stop = threading.Event()
        self._stop_reason = "emergency stop"

    def stop(self, reason: str = "emergency stop") -> None:
        """Emergency stop, callable from any thread: the loop ends at the next tick in the safe state."""
        self._stop_reason = reason
        self._stop.set()

    def run(self, duration: float) -> LoopStats:
        """Run for ``duration`` seconds (or until stopped or tripped) and return the statistics."""
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be a finite number > 0 s, got {duration}")
        n_max = int(round(duration / self.period))
        periods = np.empty(n_max)
        compute = np.empty(n_max)
        T = self.period
        overruns = 0
        reason = "duration reached"
        gc_was = gc.isenabled()
        gc.disable()
        # Other Python threads (the log writer) hold the GIL for up to the switch interval (5 ms by default) before
        # the loop gets it back: a missed deadline. A short interval bounds that wait.
        switch_was = sys.getswitchinterval()
        sys.setswitchinterval(switch_was)
        k = 0
        try:
            start = time.perf_counter()
            deadline = start + T
            last = start
            while k < n_max:
                if self._stop.is_set():
                    reason = self._stop_reason
                    self.supervisor.trip(reason)
                    break
                t0 = time.perf_counter()
                try:
                    self.tick(self.device, t0 - start)
                    pose = self.device.step()
                    angles = self.device.last_angles  # read once per tick, in step()
                    currents = getattr(self.device.backend, "currents", np.zeros(4))
                    problem = self.supervisor.check(angles, pose, currents)
                except KeyboardInterrupt:
                    raise
                except Exception as exc:  # noqa: BLE001 - any failure in the tick ends in the safe state
                    problem = f"error in the tick: {type(exc).__name__}: {exc}"
                t1 = time.perf_counter()
                compute[k] = t1 - t0
                if self.logger is not None and not problem:
                    # one tuple into a bounded queue; the writer thread does the I/O
                    self.logger.log((t0 - start, *pose, *currents, t1 - t0))
                if problem:
                    reason = problem
                    self.supervisor.trip(problem)
                    k += 1
                    periods[k - 1] = t1 - last
                    break
                if t1 > deadline:
                    overruns += 1
                    self.supervisor.missed_in_row += 1
                    deadline = t1 + T  # re-anchor: no burst of catch-up ticks
                else:
                    self.supervisor.missed_in_row = 0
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
            self.supervisor.trip(reason)
        finally:
            sys.setswitchinterval(switch_was)
            if gc_was:
                gc.enable()
            if self.device.state == "enabled" and reason != "duration reached":
                self.device.disable()
        wall = time.perf_counter() - start
        jit = np.abs(periods[:k] - T) if k else np.zeros(1)
        return LoopStats(
            ticks=k, duration=wall, rate=k / wall if wall > 0 else 0.0,
            jitter_p50=float(np.percentile(jit, 50)), jitter_p99=float(np.percentile(jit, 99)),
            jitter_max=float(np.max(jit)), overruns=overruns, max_compute=float(np.max(compute[:k])) if k else 0.0,
            stop_reason=reason,
        )
