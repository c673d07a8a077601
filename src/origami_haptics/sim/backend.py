"""The simulated device as a pipeline backend, and the factory of a pipeline on it in simulated time.

:class:`SimulatedBackend` turns currents into motion of :class:`sim.plant.SimulatedPlant` and gives its encoder
counts. The currents pass through the same DAC model as the closed-loop runs (:func:`sim.actuators.dac_current`:
clipped to the amplifier's limit, quantised to the DAC's 16 bits), so the simulated device and the 826 apply the same
current for the same command. The simulated watchdog counts ticks: after :meth:`SimulatedBackend.arm`, a tick
without a kick in the last ``watchdog_ticks`` zeroes the outputs (what the 826's safe mode does) and reports a fault.
"""

from __future__ import annotations

import collections

from typing import TYPE_CHECKING

import numpy as np

from origami_haptics.errors import DeviceStateError, InputError
from origami_haptics.sim.actuators import dac_currents
from origami_haptics.sim.plant import SimulatedPlant

if TYPE_CHECKING:
    from origami_haptics.control.haptic import HapticPipeline
    from origami_haptics.model.params import DeviceModel

__all__ = ["SimulatedBackend", "simulated_pipeline"]

#: Calls kept in :attr:`SimulatedBackend.log` (a ring: the newest ones; it used to grow 228 B per tick).
LOG_CAPACITY = 4096


class SimulatedBackend:
    """The simulated device as a backend: currents go to the plant, counts come from its encoders.

    Parameters
    ----------
    model : DeviceModel
        Device model the plant is built from.
    start_pose : array_like, optional
        Where the device is at power-up [m, rad] (default: the home pose).
    fingerpad_rest : array_like, optional
        Pose at which the finger's pad is unloaded [m, rad]; after :meth:`enable` the finger goes in as soon as the
        tactor is within 0.2 mm of it (homing is done with an empty device) and stays until :meth:`close`.
    watchdog_ticks : int
        Ticks without a kick after which the armed watchdog zeroes the outputs (dimensionless count).
    power_up_counts : array_like of int, optional
        What the counters read at power-up [encoder counts] (default 0).
    substeps : int
        Plant integration steps per tick (dimensionless).
    """

    name = "sim"

    def __init__(self, model: "DeviceModel", *, start_pose: object | None = None, fingerpad_rest: object | None = None,
                 watchdog_ticks: int = 20, power_up_counts: object | None = None, substeps: int = 4) -> None:
        self.model = model
        self._start = start_pose
        self._pad = fingerpad_rest
        self._pad_rest = None if fingerpad_rest is None else np.asarray(fingerpad_rest, dtype=float)
        self._pad_pending = False
        self._substeps = substeps
        self.watchdog_ticks = watchdog_ticks
        self.plant: SimulatedPlant | None = None
        self._cur = np.zeros(4)
        self._offset = np.zeros(4, dtype=np.int64) if power_up_counts is None else np.asarray(power_up_counts, dtype=np.int64)
        if self._offset.shape != (4,):
            raise InputError(f"power_up_counts must be four integers, got {power_up_counts!r}")
        self._since_feed = 0
        self.armed = False
        self.watchdog_trips = 0
        self.fault: str | None = None
        self.identity = f"simulated device ({model.name})"
        # recent calls, for tests and diagnostics: lifecycle events in a small deque, the per-tick writes in a
        # preallocated ring (the hot path keeps nothing per tick); :attr:`log` merges them when read
        self._events: collections.deque = collections.deque(maxlen=LOG_CAPACITY)
        self._wring = np.zeros((LOG_CAPACITY, 4))
        self._wseq = np.full(LOG_CAPACITY, -1, dtype=np.int64)
        self._seq = 0
        amp, daq = model.amplifier, model.daq
        self._dac = (amp.current_limit, amp.transconductance, daq.dac_range, daq.dac_bits)
        self.count_fault = None  # tests: a callable(counts) -> counts that injects encoder faults

    def _event(self, entry: tuple) -> None:
        self._events.append((self._seq, entry))
        self._seq += 1

    @property
    def log(self) -> list:
        """The last :data:`LOG_CAPACITY` calls, oldest first: ("open", ()), ("write_currents", (i1, i2, i3, i4)), ..."""
        ev = [(q, e) for q, e in self._events]
        ok = self._wseq >= 0
        ev += [(int(q), ("write_currents", tuple(float(v) for v in self._wring[j])))
               for j, q in zip(np.nonzero(ok)[0], self._wseq[ok])]
        ev.sort(key=lambda x: x[0])
        return [e for _, e in ev[-LOG_CAPACITY:]]

    def open(self) -> None:
        """Power up: a new plant at the start pose (the finger out), currents zero, watchdog disarmed."""
        self.plant = SimulatedPlant(self.model, self._start, fingerpad_rest=self._pad, substeps=self._substeps)
        if self._pad is not None:
            self.plant.set_fingerpad(False)  # no finger in the device while it is homed
        self._cur[:] = 0.0
        self.fault = None
        self.armed = False
        self._event(("open", ()))

    def arm(self) -> None:
        """Arm the watchdog (after homing)."""
        self.armed = True
        self._since_feed = 0
        self._event(("arm", ()))

    def enable(self) -> None:
        """Enable: with a ``fingerpad_rest``, the finger goes in once the tactor is within 0.2 mm of that pose.

        Raises :class:`DeviceStateError` if the backend is not open."""
        if self.plant is None:
            raise DeviceStateError("backend is not open")
        # the finger goes on the tactor once the tactor is where the pad rests (the operator puts it there): a
        # pad engaged 7.5 mm away would pull with 12 N, far beyond what the motors hold
        self._pad_pending = self._pad is not None
        self._since_feed = 0
        self._event(("enable", ()))

    def close(self) -> None:
        """Zero the currents, drop the plant and disarm the watchdog."""
        self._cur[:] = 0.0
        self._event(("close", ()))
        self.plant = None
        self.armed = False

    def write_currents(self, currents: np.ndarray) -> None:
        """Set the four motor currents through the DAC model (clipped and quantised as the 826 would).

        Parameters
        ----------
        currents : array_like, shape (4,)
            Commanded motor currents [A].
        """
        if len(currents) != 4:
            raise InputError(f"four currents expected, got {len(currents)}")
        lim, tc, rng, bits = self._dac
        dac_currents(np.asarray(currents, dtype=float).reshape(4), self._cur, lim, tc, rng, bits)
        j = self._seq % LOG_CAPACITY
        self._wring[j] = self._cur
        self._wseq[j] = self._seq
        self._seq += 1

    def read_counts(self) -> np.ndarray:
        """The four encoder counters (plant counts plus the power-up offset).

        Returns
        -------
        numpy.ndarray of int64, shape (4,)
            Encoder counts (dimensionless).
        """
        if self.plant is None:
            raise DeviceStateError("backend is not open")
        c = self.plant.encoder_counts() + self._offset
        return c if self.count_fault is None else self.count_fault(c)

    def warm_up(self) -> None:
        """Run the per-tick kernels (DAC model, encoder counts, the plant's substeps with and without the finger on
        the pad) once on a copy of the plant, so that the first tick of a loop compiles or loads nothing; the
        backend's own state is untouched."""
        import copy

        if self.plant is None:
            raise DeviceStateError("backend is not open")
        plant = copy.deepcopy(self.plant)
        cur = np.zeros(4)
        lim, tc, rng, bits = self._dac
        dac_currents(np.zeros(4), cur, lim, tc, rng, bits)
        for pad in ((False, True) if self._pad is not None else (False,)):
            if self._pad is not None:
                plant.set_fingerpad(pad)
            plant.step(cur)
            plant.encoder_counts()

    def feed_watchdog(self) -> None:
        """Kick the watchdog (restart its tick count)."""
        self._since_feed = 0

    def tick(self) -> None:
        """Advance the plant by one control tick with the held currents; trip the armed watchdog if it starved
        (more than ``watchdog_ticks`` ticks without a kick), put the finger in when the tactor reaches its rest pose,
        and set :attr:`fault` on a failure."""
        if self.plant is None:
            raise DeviceStateError("backend is not open")
        self._since_feed += 1
        if self.armed and self._since_feed > self.watchdog_ticks and np.any(self._cur != 0):
            self._cur[:] = 0.0  # what the 826's watchdog does to the DACs
            self.watchdog_trips += 1
            self.fault = "the simulated watchdog tripped (outputs zeroed)"
        if self._pad_pending and np.max(np.abs(self.plant.pose[:3] - self._pad_rest[:3])) < 2e-4:
            self.plant.set_fingerpad(True)
            self._pad_pending = False
        if not self.plant.step(self._cur):
            self.fault = "the simulated mechanism left the set where it can be assembled"

    @property
    def currents(self) -> np.ndarray:
        """The currents applied now (after the DAC model, zero after a watchdog trip), shape (4,) [A]."""
        return self._cur.copy()


def simulated_pipeline(model: "DeviceModel", world: object = None, *, start_pose: object | None = None,
                       fingerpad: bool = True, substeps: int = 4, **kw: object) -> "HapticPipeline":
    """A :class:`control.haptic.HapticPipeline` on a :class:`SimulatedBackend`, homed and enabled at ``start_pose``
    (default the neutral pose) with the finger's pad resting there (``fingerpad``), in simulated time: each
    :meth:`~control.haptic.HapticPipeline.step` advances the plant by one period, no wall clock involved.

    Parameters
    ----------
    model : DeviceModel
        Device model.
    world : haptics.bodies.World or haptics.rendering.Scene or None
        What is rendered; None: direct pose / wrench commands.
    start_pose : array_like, shape (4,), optional
        Power-up and homing pose (x, y, z [m], θ [rad]); default the model's neutral pose.
    fingerpad : bool
        Put the finger's pad on the tactor, resting at ``start_pose``.
    substeps : int
        Plant integration steps per tick (dimensionless).
    **kw
        Keywords of :class:`control.haptic.HapticPipeline` (frames, box, safety, feedforward, soft_start, hold,
        fade, max_speed, rate, ...).

    Returns
    -------
    control.haptic.HapticPipeline
        The pipeline, opened, homed and enabled.
    """
    from origami_haptics.control.haptic import HapticPipeline

    p0 = np.array(model.limits.neutral_pose if start_pose is None else start_pose, dtype=float)
    if p0.shape != (4,) or not np.all(np.isfinite(p0)):
        raise InputError(f"start_pose must be four finite numbers [m, rad], got {start_pose!r}")
    be = SimulatedBackend(model, start_pose=p0, fingerpad_rest=p0 if fingerpad else None, substeps=substeps)
    pipe = HapticPipeline(model, world, be, **kw)
    pipe.open()
    pipe.home(p0, settle=1.0 / pipe.rate)
    pipe.enable()
    return pipe


