"""The lifecycle of the haptic pipeline (open, warm up, home, enable, stop, close), written apart from the tick so
each file reads as one thing; :class:`~origami_haptics.control.haptic.HapticPipeline` inherits it.

The states go CLOSED → OPEN (zero current, kernels warm) → HOMED (encoder zero taken at rest, watchdog armed) →
ENABLED (commanding) and back to HOMED on a stop or a safety trip; every transition writes zero current first.
"""

from __future__ import annotations

from typing import Self

import numpy as np

from origami_haptics.control.pid import PID
from origami_haptics.control.safety import Rule
from origami_haptics.control.tick import PipelineState
from origami_haptics.errors import DeviceStateError, HomingError
from origami_haptics.mechanism.realtime import EncoderPose

__all__: list[str] = []  # a mixin of HapticPipeline; its methods are documented there


class _Lifecycle:
    """Lifecycle methods of :class:`~origami_haptics.control.haptic.HapticPipeline` (which owns the state)."""

    # -- lifecycle ---------------------------------------------------------------------------------------------

    def open(self) -> Self:
        """Open the backend with zero current, then run every kernel of the tick once (the first call compiles or
        loads it, which takes far longer than the watchdog's timeout; it must happen before the watchdog is armed).

        Returns
        -------
        HapticPipeline
        """
        self.backend.open()
        self.backend.write_currents(self._zero)
        self.state = PipelineState.OPEN
        self._warm_up()
        return self

    def _warm_up(self) -> None:
        from origami_haptics.mechanism.fourbar import motor_angles
        from origami_haptics.mechanism.kinematics import ik

        n = self.neutral
        psi = motor_angles(self.model, ik(self.model, n))
        for c in (self.commander, self._approach):
            c.motor_targets(n)
            c.projected = 0
        self.commander.feedforward_current(n, self._zero)
        PID(self.model, self.pid.gains).update(psi, psi)
        EncoderPose(self.model, psi, np.zeros(4), n).step(np.zeros(4, dtype=np.int64))
        self._load_current_at(n)
        self._warm_tick()
        if self._scene is not None:
            self._scene.warm_up()
        self.snapshot()  # the record the loop's hooks take (a live view, a bridge)
        warm = getattr(self.backend, "warm_up", None)
        if warm is not None:  # a backend's own per-tick kernels (the simulated plant's step, the DAC model)
            warm()

    def _warm_tick(self) -> None:
        """Run the tick's command path (:meth:`_command`: the command kernel, the fast projection and IK, the
        general projection, the feed-forward, the PID kernel) and the supervisor's check exactly as a tick calls
        them, each branch once, then put back every piece of state they wrote: warming leaves no trace."""
        saved = [a.copy() for a in (self._target, self._motor_target, self._ff, self._w_des, self._w_cmd, self._tau,
                                    self._cur)]
        pid_state = self.pid.state_copy()
        keep = (self.gain, self._enabled_ticks, self.feedforward, self._cmd_pose, self.commander.projected,
                self._approach.projected, self.pid.faults)
        n = self.neutral
        try:
            self.gain = 1.0
            self._enabled_ticks = 0
            angles = np.asarray(self.last_angles, dtype=float)
            if not np.all(np.isfinite(angles)):
                from origami_haptics.mechanism.fourbar import motor_angles
                from origami_haptics.mechanism.kinematics import ik

                angles = motor_angles(self.model, ik(self.model, n))
            self.last_angles[:] = angles
            for ff in (False, True):
                self.feedforward = ff
                for w, target in ((np.zeros(4), n), (np.array([0.3, -0.3, 1.0, 2e-3]), n),
                                  (np.zeros(4), n + np.array([0.006, 0.0, 0.0, 0.0]))):  # outside the box: the approach
                    self._w_des[:] = w
                    self._target[:] = target
                    self._cmd_pose = target.copy() if self.world is None else None
                    cur = self._command(0.0)
                    self.supervisor.check(0.0, angles, n, self._target, np.clip(cur, -1e-3, 1e-3), None, True,
                                          ramping=True)
                    self.supervisor.reset()
        finally:
            for a, b in zip((self._target, self._motor_target, self._ff, self._w_des, self._w_cmd, self._tau,
                             self._cur), saved):
                a[:] = b
            self.pid.restore(pid_state)
            (self.gain, self._enabled_ticks, self.feedforward, self._cmd_pose, self.commander.projected,
             self._approach.projected, self.pid.faults) = keep
            self.supervisor.reset()

    def home(self, pose: object | None = None, *, leg_offsets: object | None = None, settle: float = 0.1,
             tolerance: int = 2) -> None:
        """Take the encoder zero at rest in the fixture, then arm the backend's watchdog (kicked every tick from then).

        Parameters
        ----------
        pose : array_like (4,) [m, rad], optional (the fixture's pose; default the model's home pose)
        leg_offsets : array_like (4,) [rad], optional
        settle : float [s]
        tolerance : int [encoder counts]

        Raises
        ------
        HomingError
            A count changed by more than ``tolerance`` during ``settle`` seconds with zero current.
        """
        from origami_haptics.mechanism.fourbar import motor_angles
        from origami_haptics.mechanism.kinematics import ik

        if self.state not in (PipelineState.OPEN, PipelineState.HOMED):
            raise DeviceStateError(f"home() needs an open device, it is {self.state.value}")
        p = np.array(self.model.limits.home_pose if pose is None else pose, dtype=float)
        q = ik(self.model, p) + (0.0 if leg_offsets is None else np.asarray(leg_offsets, dtype=float))
        n = max(1, int(round(settle * self.rate)))
        lo = hi = c = None
        for _ in range(n):
            self.backend.write_currents(self._zero)
            self.backend.feed_watchdog()
            self.backend.tick()
            c = np.asarray(self.backend.read_counts()).copy()
            lo = c if lo is None else np.minimum(lo, c)
            hi = c if hi is None else np.maximum(hi, c)
        spread = hi - lo
        if np.any(spread > tolerance):
            leg = int(np.argmax(spread))
            raise HomingError(
                f"the device moved while homing: leg {leg + 1}'s encoder changed by {int(spread[leg])} counts in "
                f"{settle:g} s (tolerance {tolerance}); seat the tactor in the homing fixture and let go")
        self._zero_counts = c.astype(np.float64)
        self._encoder = EncoderPose(self.model, motor_angles(self.model, q), self._zero_counts, p)
        self.pose = p.copy()
        arm = getattr(self.backend, "arm", None)
        if arm is not None:
            arm()
        self.backend.feed_watchdog()
        self.state = PipelineState.HOMED

    def enable(self) -> None:
        """Start commanding: the backend checks its watchdog, the target starts at the measured pose, soft start."""
        if self.state != PipelineState.HOMED:
            raise DeviceStateError(f"enable() needs a homed device, it is {self.state.value}")
        self.backend.enable()
        self.read_pose()
        self.pid.reset()
        self.supervisor.reset()
        self.fault = None
        self._target[:] = self.pose  # rate limit from where the device IS (no start-up jump)
        self._enabled_ticks = 0
        self.state = PipelineState.ENABLED

    def stop(self, reason: str | None = None) -> None:
        """Zero current now (callable in any state); with ``reason`` the stop is recorded as a fault.

        Parameters
        ----------
        reason : str, optional
        """
        if reason is not None:
            self.fault = self.supervisor.trip(Rule.STOP, reason)
        if self.state == PipelineState.CLOSED:
            return
        self.backend.write_currents(self._zero)
        if self.state == PipelineState.ENABLED:
            self.state = PipelineState.HOMED

    disable = stop

    def close(self) -> None:
        """Zero current and close the backend."""
        try:
            if self.state != PipelineState.CLOSED:
                self.backend.write_currents(self._zero)
        finally:
            try:
                self.backend.close()
            finally:
                self.state = PipelineState.CLOSED

    def __enter__(self) -> Self:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        try:
            self.stop()
        finally:
            self.close()
