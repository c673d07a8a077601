"""The haptic tick's general path in Python: the stages of the one compiled call
(:func:`origami_haptics.control._tick_kernels.tick`) as checked functions, for the rare tick the compiled call hands
back (a four-bar that does not close on the fast projection, a feed-forward pose the IK cannot reach, an exception
while rendering) and for the warm-up; :class:`~origami_haptics.control.haptic.HapticPipeline` inherits it.
"""

from __future__ import annotations

import numpy as np

from origami_haptics.control import _kernels as CK
from origami_haptics.control.safety import Rule

__all__: list[str] = []  # a mixin of HapticPipeline; its methods are documented there


class _GeneralPath:
    """The general path of :class:`~origami_haptics.control.haptic.HapticPipeline` (which owns the state)."""

    def _finish_general(self, t: float, enabled: bool, fault: str | None, error: Exception | None) -> None:
        """The rest of a tick the compiled call handed back (a four-bar that does not close on the fast projection,
        a feed-forward pose the IK cannot reach) or that rendering failed, through the checked functions."""
        cur = self._cur
        try:
            if error is not None:
                raise error
            if enabled:
                self._command_rest()
        except (ValueError, FloatingPointError, ArithmeticError) as exc:
            self.supervisor.trip(Rule.ERROR, f"error in the tick: {type(exc).__name__}: {exc}")
            cur[:] = 0.0
        if not enabled:
            cur[:] = 0.0
            return
        reason = self.supervisor.check(t, self.last_angles, self.pose, self._target, cur, fault,
                                       self.data.sense >= 0, ramping=self._enabled_ticks < self.soft_start_ticks)
        if reason is not None:
            cur[:] = 0.0
            self._tripped(reason)

    def _command(self, t: float) -> np.ndarray:
        """Clip → skin model (or the direct pose) → rate limit → projection, IK, four-bar → PID → soft start through
        the checked Python functions (the compiled tick's general path; the warm-up runs it too)."""
        use_pose = self.world is None and self._cmd_pose is not None
        d = self.data
        d.inside = CK.command_target(self._w_des, self._cpar, self._JT_scaled, self.gain,
                                     self._cmd_pose if use_pose else self._zero, use_pose, self._w_cmd, self._target,
                                     self._tau)
        d.motor_status = (self.commander if d.inside else self._approach).fast.into(self._target, self._motor_target)
        return self._command_rest()

    def _command_rest(self) -> np.ndarray:
        d, tg = self.data, self._target
        c = self.commander if d.inside else self._approach
        if d.motor_status < 0:  # a four-bar cannot close on the fast path: the general one (projection by bisection)
            self._motor_target[:] = c.motor_targets(tg)
        else:
            d.projected += d.motor_status
        if self.feedforward:
            self._ff[:] = self.commander.feedforward_current(tg, self._w_cmd)
        cur = self._cur
        self.pid.step_into(self._motor_target, self.last_angles, self._ff, cur)
        if self._enabled_ticks < self.soft_start_ticks:
            self._enabled_ticks += 1
            cur *= self._enabled_ticks / self.soft_start_ticks
        return cur
