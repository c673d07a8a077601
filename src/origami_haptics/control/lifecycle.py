"""The lifecycle of the haptic pipeline (open, warm up, home, enable, stop, close), written apart from the tick so
each file reads as one thing; :class:`~origami_haptics.control.haptic.HapticPipeline` inherits it.

The states go CLOSED → OPEN (zero current, kernels warm) → HOMED (encoder zero taken at rest, watchdog armed) →
ENABLED (commanding) and back to HOMED on a stop or a safety trip; every transition writes zero current first.
"""

from __future__ import annotations

from typing import Self

import numpy as np

from origami_haptics.control import _tick_kernels as TK
from origami_haptics.control.safety import ORDER, Rule
from origami_haptics.control.tickdata import PARAM_DTYPE
from origami_haptics.control.tick import PipelineState
from origami_haptics.errors import DeviceStateError, HomingError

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

    def _tick_params(self) -> np.ndarray:
        """The compiled tick's constants (control._tick_kernels.PARAM_FIELDS), one record; the encoder zero is
        written at homing."""
        from origami_haptics.mechanism.compiled import compiled

        m, c = self.model, compiled(self.model)
        g = m.gearhead
        par = np.zeros(1, dtype=PARAM_DTYPE)
        for name, v in (("cpar", self._cpar), ("JT_scaled", self._JT_scaled), ("pid", self.pid.gains.packed(m)),
                        ("geometry", c.geometry), ("fourbar", c.fourbar), ("assembly_sign", c.assembly_sign),
                        ("rad_per_count", c.rad_per_count), ("box_opts", c.ik_opts(True, True)),
                        ("box_lo", self.box.low), ("box_hi", self.box.high), ("free_lo", -np.inf),
                        ("free_hi", np.inf), ("neutral", self.neutral), ("statics_opts", c.ik_opts(False, False)),
                        ("k_pad", self._k_pad), ("torque_scale", g.ratio * g.efficiency * m.motor.torque_constant),
                        ("current_limit", m.amplifier.current_limit), ("soft_start_ticks", self.soft_start_ticks),
                        ("feedforward", int(self._feedforward))):
            if np.shape(v) not in ((), par[0][name].shape):  # mechanism's packing changed: say so, not garble
                raise DeviceStateError(f"the tick's {name} holds {par[0][name].shape}, got {np.shape(v)}")
            par[0][name] = v
        return par

    def _warm_up(self) -> None:
        n = self.neutral
        for c in (self.commander, self._approach):  # the general path's kernels (the compiled tick's fallback)
            c.motor_targets(n)
            c.projected = 0
        self.commander.feedforward_current(n, self._zero)
        self._load_current_at(n)
        self._warm_tick()
        if self._scene is not None:
            self._scene.warm_up()
        self.snapshot()  # the record the loop's hooks take (a live view, a bridge)
        warm = getattr(self.backend, "warm_up", None)
        if warm is not None:  # a backend's own per-tick kernels (the simulated plant's step, the DAC model)
            warm()

    def _warm_tick(self) -> None:
        """Run the compiled tick (control._tick_kernels.tick) and its Python general path exactly as a tick calls
        them, on every branch a tick can take (enabled or not, direct pose or wrench, feed-forward on and off,
        inside and outside the task box; numba compiles every branch of a call at once), then put back every number they wrote: the whole
        record, the constants and the PID's fault count. Warming leaves no trace."""
        from origami_haptics.mechanism.fourbar import motor_angles
        from origami_haptics.mechanism.kinematics import ik

        d = self.data
        saved, par = d.copy_record(), self._par.copy()
        keep = (self.feedforward, self._cmd_pose, self.pid.faults, self.commander.projected, self._approach.projected)
        n = self.neutral
        psi = motor_angles(self.model, ik(self.model, n))
        try:
            self._par[0]["zero_angle"], self._par[0]["zero_counts"] = psi, 0.0
            counts = np.zeros(4, dtype=np.int64)
            sp, order = self.supervisor.params, ORDER
            for ff in (False, True):
                self.feedforward = ff
                for w, target, use_pose in ((np.zeros(4), n, False), (np.array([0.3, -0.3, 1.0, 2e-3]), n, False),
                                            (np.zeros(4), n + np.array([0.006, 0.0, 0.0, 0.0]), True)):  # the approach
                    for enabled in (True, False):
                        d.rec[...] = saved
                        d.pose, d.target, d.w_des, d.cmd_pose, d.gain = n, target, w, target, 1.0
                        d.enabled_ticks = 0
                        TK.tick(d.rec, self._par, sp, order, counts, 0.0, enabled, use_pose, False)
                        self._cmd_pose = target.copy() if use_pose else None
                        d.pose, d.psi, d.target, d.w_des = n, psi, target, w
                        self._command(0.0)
                        self.supervisor.check(0.0, d.psi, n, d.target, np.clip(d.current, -1e-3, 1e-3), None, True,
                                              ramping=True)
                        self.supervisor.reset()
            TK.sense_into(d.rec, self._par, counts)  # a pose read outside a tick (enable reads one)
        finally:
            d.restore_record(saved)
            self._par[...] = par
            (self.feedforward, self._cmd_pose, self.pid.faults, self.commander.projected,
             self._approach.projected) = keep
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
        self._par[0]["zero_angle"], self._par[0]["zero_counts"] = motor_angles(self.model, q), self._zero_counts
        self.pose[:] = p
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
