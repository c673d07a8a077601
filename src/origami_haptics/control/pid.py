"""Control: the discrete PID per motor, the command pipeline (pose or wrench target → motor-angle targets), and
closed-loop runs of controller + simulated plant.

PID (per motor, on the gearhead output angle, DEVICE_FACTS §3 gains) at the control rate T = 1/rate:

* error e = ψ_target − ψ_measured (ψ_measured from the quantised encoder);
* derivative on the measurement (no kick on a target step), through a first-order low-pass of cut-off f_c:
  d_k = a d_{k−1} + (1 − a)(−(ψ_k − ψ_{k−1})/T), a = exp(−2π f_c T) (the exact discretisation of the pole);
* integral with anti-windup: integrated only while the output is not saturated in the error's direction, and
  clamped to ±integral_clamp;
* output τ = Kp e + Ki ∫e + Kd d [N·m at the gearhead output], turned into current τ / (N η k_t) plus any
  feed-forward current, saturated at the amplifier's current limit. Any non-finite input gives zero current and a
  fault flag, never a NaN output.

Command pipeline: a pose target outside the allowed set is projected onto it in task space (clip to the task box,
then, if still unreachable, the farthest reachable point on the segment from the neutral pose), never clamped leg
by leg; then IK and the four-bar give motor-angle targets. A wrench target becomes a pose target through the skin
model (the authors' method: displacement = wrench / skin stiffness from the neutral pose), optionally with a Jᵀ
feed-forward current.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba as nb
import numpy as np

from origami_haptics.mechanism import _kernels as K
from origami_haptics._util.checks import as_vectors
from origami_haptics.sim.actuators import dac_current
from origami_haptics.sim.plant import _PM, SimulatedPlant, plant_substeps

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = [
    "PIDGains", "PID", "pid_step", "TaskBox", "PoseCommander", "closed_loop", "ClosedLoopResult", "step_response",
    "tracking_response",
]

_jit = nb.njit(cache=True, nogil=True, error_model="numpy")

# PID parameter layout
_KP, _KI, _KD, _ICLAMP, _A, _T, _TORQUE_TO_CURRENT, _ILIM = range(8)


@dataclass(frozen=True)
class PIDGains:
    """PID settings in SI units; :meth:`from_model` takes the model's controller section."""

    kp: float
    ki: float
    kd: float
    integral_clamp: float
    derivative_cutoff: float
    rate: float

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd", "integral_clamp", "derivative_cutoff", "rate"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"PID {name} must be finite, got {v!r}")
            if v < 0 or (name in ("rate", "derivative_cutoff") and v == 0):
                raise ValueError(f"PID {name} must be {'> 0' if name in ('rate', 'derivative_cutoff') else '>= 0'}, got {v!r}")
        if self.derivative_cutoff >= self.rate / 2:
            raise ValueError(
                f"derivative cut-off {self.derivative_cutoff:g} Hz must be below the Nyquist rate {self.rate / 2:g} Hz"
            )

    @classmethod
    def from_model(cls, model: "DeviceModel", **changes: float) -> "PIDGains":
        c = model.controller
        base = dict(kp=c.kp, ki=c.ki, kd=c.kd, integral_clamp=c.integral_clamp, derivative_cutoff=c.derivative_cutoff,
                    rate=c.rate)
        base.update(changes)
        return cls(**base)

    def packed(self, model: "DeviceModel") -> np.ndarray:
        g = model.gearhead
        return np.array([
            self.kp, self.ki, self.kd, self.integral_clamp,
            math.exp(-2 * math.pi * self.derivative_cutoff / self.rate), 1.0 / self.rate,
            1.0 / (g.ratio * g.efficiency * model.motor.torque_constant), model.amplifier.current_limit,
        ])


@_jit
def pid_step(par, st, target, measured, feedforward, out) -> bool:
    """One PID tick for the four motors. ``st`` = (integral (4), previous measurement (4), filtered derivative (4),
    initialised flag); writes the current command [A] into ``out``; returns False (and zero current) on any
    non-finite input."""
    for i in range(4):
        if not (math.isfinite(target[i]) and math.isfinite(measured[i]) and math.isfinite(feedforward[i])):
            for j in range(4):
                out[j] = 0.0
            return False
    T = par[_T]
    for i in range(4):
        e = target[i] - measured[i]
        if st[12] == 0.0:
            st[4 + i] = measured[i]
        raw = -(measured[i] - st[4 + i]) / T
        st[8 + i] = par[_A] * st[8 + i] + (1.0 - par[_A]) * raw
        st[4 + i] = measured[i]
        tau = par[_KP] * e + par[_KI] * st[i] + par[_KD] * st[8 + i]
        cur = tau * par[_TORQUE_TO_CURRENT] + feedforward[i]
        lim = par[_ILIM]
        sat = cur > lim or cur < -lim
        # anti-windup: do not integrate further into saturation
        if not (sat and e * cur > 0.0):
            st[i] = min(max(st[i] + e * T, -par[_ICLAMP]), par[_ICLAMP])
        out[i] = min(max(cur, -lim), lim)
    st[12] = 1.0
    return True


class PID:
    """Four discrete PID controllers on the gearhead output angles (see the module docstring).

    Examples
    --------
    >>> import numpy as np, origami_haptics as oh
    >>> from origami_haptics.control.pid import PID, PIDGains
    >>> m = oh.default_model()
    >>> pid = PID(m)
    >>> i = pid.update(np.full(4, 0.01), np.zeros(4))    # current command [A], saturated at 0.1 A
    """

    def __init__(self, model: "DeviceModel", gains: PIDGains | None = None) -> None:
        self.model = model
        self.gains = gains or PIDGains.from_model(model)
        self._par = self.gains.packed(model)
        self._st = np.zeros(13)
        self.faults = 0

    def reset(self) -> None:
        self._st[:] = 0.0

    def update(self, target: object, measured: object, feedforward: object | None = None) -> np.ndarray:
        """Current command [A] for motor-angle ``target`` and ``measured`` [rad] (and a feed-forward current [A])."""
        out = np.empty(4)
        t = np.asarray(target, dtype=float).reshape(4)
        mm = np.asarray(measured, dtype=float).reshape(4)
        ff = np.zeros(4) if feedforward is None else np.asarray(feedforward, dtype=float).reshape(4)
        if not pid_step(self._par, self._st, t, mm, ff, out):
            self.faults += 1
        return out

    @property
    def integral(self) -> np.ndarray:
        return self._st[:4].copy()


# ----------------------------------------------------------------------------------------------- command pipeline


@dataclass(frozen=True)
class TaskBox:
    """An axis-aligned allowed set in task space [m, rad], centred on a pose."""

    low: tuple[float, float, float, float]
    high: tuple[float, float, float, float]

    @classmethod
    def around(cls, centre: object, half: object) -> "TaskBox":
        c = np.asarray(centre, dtype=float)
        h = np.asarray(half, dtype=float)
        return cls(tuple(c - h), tuple(c + h))

    def clip(self, pose: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(pose, self.low), self.high)


class PoseCommander:
    """Pose (or wrench) targets → motor-angle targets, projected onto the allowed set in task space.

    Parameters
    ----------
    model : DeviceModel
    box : TaskBox, optional
        Allowed set; default: the paper's 7 × 9 × 7 mm software box (paper Section VI) and ±30° about the neutral pose.
    """

    def __init__(self, model: "DeviceModel", box: TaskBox | None = None) -> None:
        self.model = model
        self.neutral = np.array(model.limits.neutral_pose)
        self.box = box or TaskBox.around(self.neutral, [0.0035, 0.0045, 0.0035, math.radians(30)])
        self.projected = 0
        from origami_haptics.mechanism.kinematics import _ik_opts
        from origami_haptics.mechanism.fourbar import _packed as _fourbar_packed

        # what the one-pose fast path needs, packed once
        self._lo, self._hi = np.array(self.box.low, dtype=float), np.array(self.box.high, dtype=float)
        self._opts = _ik_opts(model, True, True)
        self._fbp = _fourbar_packed(model)
        self._psi = np.empty(4)

    def project(self, pose: object) -> np.ndarray:
        """The allowed pose nearest ``pose`` along the way from the neutral pose (consistent for all legs).

        Works on one pose (4,) or a batch (..., 4): clip to the task box, then, where still unreachable, bisect on
        the segment from the neutral pose (the reachable set is star-shaped about it) for the farthest reachable
        point.
        """
        from origami_haptics.mechanism.kinematics import solve_ik

        p = self.box.clip(as_vectors(pose, "pose"))
        ok = solve_ik(self.model, p).reachable
        if np.all(ok):
            return p
        bad = ~ok
        seg = p[bad] - self.neutral
        lo = np.zeros(seg.shape[0])
        hi = np.ones(seg.shape[0])
        for _ in range(40):
            mid = (lo + hi) / 2
            reach = solve_ik(self.model, self.neutral + mid[:, None] * seg).reachable
            lo = np.where(reach, mid, lo)
            hi = np.where(reach, hi, mid)
        out = p.copy()
        out[bad] = self.neutral + lo[:, None] * seg
        return out

    def motor_targets(self, pose: object) -> np.ndarray:
        """Motor-angle targets [rad] for a pose target [m, rad] (projected first if needed)."""
        from origami_haptics.mechanism.kinematics import ik
        from origami_haptics.mechanism.fourbar import motor_angles

        p = as_vectors(pose, "pose")
        if p.shape == (4,):  # the real-time case: one fused kernel, same result as the batch path below
            r = K.motor_targets_one(self.model.geometry.packed, self._fbp, self._opts, self._lo, self._hi,
                                    self.neutral, p, self._psi)
            if r >= 0:
                self.projected += r
                return self._psi.copy()
        pp = self.project(p)
        self.projected += int(np.count_nonzero(np.any(pp != p, axis=-1)))
        return motor_angles(self.model, ik(self.model, pp))

    def feedforward_current(self, pose: object, wrench: object) -> np.ndarray:
        """Jᵀ feed-forward [A]: the motor currents that hold ``wrench`` (on the finger) at ``pose``, through the
        four-bar, the gearhead (motoring efficiency) and k_t; clipped to the amplifier's limit."""
        from origami_haptics.mechanism.statics import motor_currents

        i = motor_currents(self.model, pose, wrench)
        lim = self.model.amplifier.current_limit
        return np.clip(i, -lim, lim)

    def pose_for_wrench(self, wrench: object) -> np.ndarray:
        """The authors' skin model: tactor displacement = wrench / skin stiffness, from the neutral pose.

        The wrench is the one ON the finger (DESIGN.md): to push the finger along +z the tactor moves +z into it.
        """
        w = as_vectors(wrench, "wrench").reshape(4)
        fp = self.model.fingerpad
        d = np.array([w[0] / fp.stiffness, w[1] / fp.stiffness, w[2] / fp.stiffness, w[3] / fp.torsional_stiffness])
        return self.neutral + d


# ----------------------------------------------------------------------------------------------- closed loop


@_jit
def _closed_loop(pp, fbp, gp, par, state, zero, targets, ff, n_sub, dt, cpt, ratio, transc, drange, dbits,
                 pose_log, meas_log, cur_log, motor_log):
    n = targets.shape[0]
    pst = np.zeros(13)
    meas = np.empty(4)
    cmd = np.empty(4)
    cur = np.empty(4)
    for k in range(n):
        for i in range(4):
            counts = math.floor((state[_PM + i] - zero[i]) * ratio / (2.0 * math.pi) * cpt)
            meas[i] = counts * 2.0 * math.pi / (cpt * ratio) + zero[i]
        pid_step(par, pst, targets[k], meas, ff[k], cmd)
        for i in range(4):
            cur[i] = dac_current(cmd[i], par[_ILIM], transc, drange, dbits)
        if not plant_substeps(pp, fbp, gp, state, cur, n_sub, dt):
            return k
        for i in range(4):
            pose_log[k, i] = state[16 + i]
            meas_log[k, i] = meas[i]
            cur_log[k, i] = cur[i]
            motor_log[k, i] = state[_PM + i]
    return n


@dataclass(frozen=True)
class ClosedLoopResult:
    """A closed-loop run: per control tick, time [s], motor-angle targets and encoder readings [rad], currents [A],
    true motor angles [rad] and tactor poses [m, rad]."""

    t: np.ndarray
    target: np.ndarray
    measured: np.ndarray
    current: np.ndarray
    motor: np.ndarray
    pose: np.ndarray
    completed: bool

    def plot(self, pose_target: np.ndarray | None = None):  # noqa: ANN201 - matplotlib figure
        from origami_haptics.experiments.plots import plot_closed_loop

        return plot_closed_loop(self, pose_target)


def closed_loop(
    model: "DeviceModel",
    plant: SimulatedPlant,
    motor_targets: np.ndarray,
    *,
    gains: PIDGains | None = None,
    feedforward: np.ndarray | None = None,
) -> ClosedLoopResult:
    """Run PID + plant for ``len(motor_targets)`` control ticks (compiled loop) and return the logs.

    Parameters
    ----------
    motor_targets : numpy.ndarray, shape (n, 4)
        Motor-angle targets per tick [rad].
    feedforward : numpy.ndarray, shape (n, 4), optional
        Feed-forward currents [A] (e.g. Jᵀ-mapped wrench).
    """
    tg = np.ascontiguousarray(as_vectors(motor_targets, "motor_targets").reshape(-1, 4))
    n = tg.shape[0]
    ff = np.zeros((n, 4)) if feedforward is None else np.ascontiguousarray(as_vectors(feedforward, "feedforward").reshape(n, 4))
    gains = gains or PIDGains.from_model(model)
    if abs(gains.rate - model.controller.rate) > 1e-9 * model.controller.rate:
        raise ValueError(f"gains.rate {gains.rate} Hz must match the plant's control rate {model.controller.rate} Hz")
    logs = [np.full((n, 4), np.nan) for _ in range(4)]
    done = _closed_loop(
        plant.pp, plant.fbp, plant.gp, gains.packed(model), plant.state, plant.zero_angle, tg, ff,
        plant.substeps, plant.dt, model.encoder.counts_per_turn, model.gearhead.ratio,
        model.amplifier.transconductance, model.daq.dac_range, model.daq.dac_bits, *logs,
    )
    plant.faulted |= done < n
    t = np.arange(n) / model.controller.rate
    return ClosedLoopResult(t=t, target=tg, measured=logs[1], current=logs[2], motor=logs[3], pose=logs[0],
                            completed=bool(done == n))


def tracking_response(model: "DeviceModel", poses: object, *, gains: PIDGains | None = None,
                      fingerpad_rest: object | None = None) -> ClosedLoopResult:
    """Closed-loop response to a pose trajectory (n, 4) sampled at the control rate, from rest at its first pose;
    targets outside the allowed set are projected (see :class:`PoseCommander`)."""
    p = as_vectors(poses, "poses").reshape(-1, 4)
    cmd = PoseCommander(model)
    psi = cmd.motor_targets(p)
    plant = SimulatedPlant(model, cmd.project(p[0]), fingerpad_rest=fingerpad_rest)
    return closed_loop(model, plant, psi, gains=gains)


def step_response(model: "DeviceModel", step: object, duration: float = 0.5, *, start: object | None = None,
                  gains: PIDGains | None = None, fingerpad: bool = False) -> tuple[ClosedLoopResult, np.ndarray]:
    """Closed-loop response to a pose step [m, rad] from ``start`` (default: the neutral pose).

    Returns the run and the pose target.
    """
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a finite number > 0 s, got {duration}")
    p0 = np.array(model.limits.neutral_pose if start is None else start, dtype=float)
    target = p0 + as_vectors(step, "step").reshape(4)
    cmd = PoseCommander(model)
    psi = cmd.motor_targets(target)
    plant = SimulatedPlant(model, p0, fingerpad_rest=p0 if fingerpad else None)
    n = int(round(duration * model.controller.rate))
    return closed_loop(model, plant, np.tile(psi, (n, 1)), gains=gains), target
