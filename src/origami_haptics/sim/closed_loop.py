"""Closed-loop runs of the PID (:mod:`origami_haptics.control.pid`) and the simulated plant, in one compiled loop."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics._util.checks import as_vectors
from origami_haptics._util.jit import jit as _jit, jit_batch as _jit_batch
from origami_haptics.control.pid import _A, _ILIM, _TORQUE_TO_CURRENT, STATE_SIZE, PIDGains, pid_step
from origami_haptics.control.pipeline import PoseCommander
from origami_haptics.mechanism.encoder import counts_to_output_angle, encoder_counts
from origami_haptics.sim.actuators import dac_current
from origami_haptics.sim.plant import _PM, _POSE, SimulatedPlant, fingerpad_wrench_into, plant_substeps
from origami_haptics.errors import InputError

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["closed_loop", "ClosedLoopResult", "step_response", "tracking_response"]


@_jit_batch
def _closed_loop(pp, fbp, gp, par, state, zero, targets, ff, n_sub, dt, cpt, ratio, transc, drange, dbits,
                 pose_log, meas_log, cur_log, motor_log, pad_log):
    n = targets.shape[0]
    wpad = np.zeros(4)
    pst = np.zeros(STATE_SIZE)
    meas = np.empty(4)
    cmd = np.empty(4)
    cur = np.empty(4)
    for k in range(n):
        for i in range(4):
            meas[i] = counts_to_output_angle(encoder_counts((state[_PM + i] - zero[i]) * ratio, cpt), cpt, ratio) + zero[i]
        pid_step(par, pst, targets[k], meas, ff[k], cmd)
        for i in range(4):
            cur[i] = dac_current(cmd[i], par[_ILIM], transc, drange, dbits)
        if not plant_substeps(pp, fbp, gp, state, cur, n_sub, dt):
            return k
        for i in range(4):
            pose_log[k, i] = state[_POSE + i]
            meas_log[k, i] = meas[i]
            cur_log[k, i] = cur[i]
            motor_log[k, i] = state[_PM + i]
        fingerpad_wrench_into(pp, fbp, gp, state, wpad)  # the wrench the finger feels (logging moves no anchor)
        for i in range(4):
            pad_log[k, i] = wpad[i]
    return n


@dataclass(frozen=True)
class ClosedLoopResult:
    """A closed-loop run, one row per control tick (motor angles are at the gearhead output).

    Attributes
    ----------
    t : numpy.ndarray, shape (n,)
        Time [s].
    target, measured : numpy.ndarray, shape (n, 4)
        Motor-angle targets and encoder readings [rad].
    current : numpy.ndarray, shape (n, 4)
        Applied motor currents [A].
    motor : numpy.ndarray, shape (n, 4)
        True motor angles [rad].
    pose : numpy.ndarray, shape (n, 4)
        Tactor poses (x, y, z [m], θ [rad]); NaN after a fault.
    completed : bool
        All ticks ran (no fault of the plant).
    fingerpad_wrench : numpy.ndarray, shape (n, 4), optional
        Wrench the fingerpad receives (fx, fy, fz [N], τz [N·m]), on the finger in the base frame; zero without a
        finger.
    """

    t: np.ndarray
    target: np.ndarray
    measured: np.ndarray
    current: np.ndarray
    motor: np.ndarray
    pose: np.ndarray
    completed: bool
    fingerpad_wrench: np.ndarray | None = None

    def plot(self, pose_target: np.ndarray | None = None):  # noqa: ANN201 - matplotlib figure
        """Figure of the run (see :func:`sim.plots.plot_closed_loop`).

        Parameters
        ----------
        pose_target : numpy.ndarray, shape (4,), optional
            Pose target drawn as dashed lines (x, y, z [m], θ [rad]).

        Returns
        -------
        matplotlib.figure.Figure
            Pose, tracking error and currents against time.
        """
        from origami_haptics.sim.plots import plot_closed_loop

        return plot_closed_loop(self, pose_target)

    def to_dict(self) -> dict:
        """The run's summary in the paper's units, JSON-ready (the time series stay in the arrays).

        Returns
        -------
        dict
            ``ticks``, ``duration_s``, ``completed``, the final tactor pose (mm, mm, mm, deg), the largest tracking
            error of any motor [deg] and the largest current magnitude [mA].
        """
        final = self.pose[-1]
        return {"ticks": int(self.t.size), "duration_s": float(self.t[-1]) if self.t.size else 0.0,
                "completed": bool(self.completed),
                "final_pose_mm_deg": [float(v * 1e3) for v in final[:3]] + [float(np.degrees(final[3]))],
                "max_tracking_error_deg": float(np.degrees(np.nanmax(np.abs(self.target - self.measured)))),
                "max_current_mA": float(np.nanmax(np.abs(self.current)) * 1e3)}


def closed_loop(
    model: "DeviceModel",
    plant: SimulatedPlant,
    motor_targets: np.ndarray,
    *,
    gains: PIDGains | None = None,
    feedforward: np.ndarray | None = None,
    torque_to_current: float | None = None,
    unfiltered_derivative: bool = False,
) -> ClosedLoopResult:
    """Run PID + plant for ``len(motor_targets)`` control ticks (compiled loop) and return the logs.

    Parameters
    ----------
    model : DeviceModel
        Device model (controller rate [Hz], encoder, gearhead, amplifier and DAC).
    plant : SimulatedPlant
        Plant to run, from its present state (advanced in place).
    motor_targets : numpy.ndarray, shape (n, 4)
        Motor-angle targets per tick [rad].
    gains : PIDGains, optional
        PID gains (default the model's); their rate [Hz] must be the model's control rate.
    feedforward : numpy.ndarray, shape (n, 4), optional
        Feed-forward currents [A] (e.g. Jᵀ-mapped wrench).
    torque_to_current : float, optional
        Override of the PID's torque → current factor [A/(N·m)]; default the project's 1/(N η k_t). The authors'
        program uses 1/(57 k_t) (docs/device-facts.md §3 tq.authors_eta), see
        :func:`origami_haptics.experiments.bandwidth.authors_torque_to_current`.
    unfiltered_derivative : bool
        Use the raw backward difference of the measured angle as the derivative (no low-pass).

    Returns
    -------
    ClosedLoopResult
        The logs; rows after a plant fault are NaN and ``completed`` is False.
    """
    tg = np.ascontiguousarray(as_vectors(motor_targets, "motor_targets").reshape(-1, 4))
    n = tg.shape[0]
    ff = np.zeros((n, 4)) if feedforward is None else np.ascontiguousarray(as_vectors(feedforward, "feedforward").reshape(n, 4))
    gains = gains or PIDGains.from_model(model)
    if abs(gains.rate - model.controller.rate) > 1e-9 * model.controller.rate:
        raise InputError(f"gains.rate {gains.rate} Hz must match the plant's control rate {model.controller.rate} Hz")
    logs = [np.full((n, 4), np.nan) for _ in range(5)]
    par = gains.packed(model)
    if torque_to_current is not None:
        if not (math.isfinite(torque_to_current) and torque_to_current > 0):
            raise InputError(f"torque_to_current must be a finite number > 0 A/(N·m), got {torque_to_current!r}")
        par[_TORQUE_TO_CURRENT] = torque_to_current
    if unfiltered_derivative:
        par[_A] = 0.0
    done = _closed_loop(
        plant.pp, plant.fbp, plant.gp, par, plant.state, plant.zero_angle, tg, ff,
        plant.substeps, plant.dt, model.encoder.counts_per_turn, model.gearhead.ratio,
        model.amplifier.transconductance, model.daq.dac_range, model.daq.dac_bits, *logs,
    )
    plant.faulted |= done < n
    t = np.arange(n) / model.controller.rate
    return ClosedLoopResult(t=t, target=tg, measured=logs[1], current=logs[2], motor=logs[3], pose=logs[0],
                            completed=bool(done == n), fingerpad_wrench=logs[4])


def tracking_response(model: "DeviceModel", poses: object, *, gains: PIDGains | None = None,
                      fingerpad_rest: object | None = None) -> ClosedLoopResult:
    """Closed-loop response to a pose trajectory (n, 4) sampled at the control rate, from rest at its first pose;
    targets outside the allowed set are projected (see :class:`PoseCommander`).

    Parameters
    ----------
    model : DeviceModel
        Device model.
    poses : array_like, shape (n, 4)
        Pose trajectory (x, y, z [m], θ [rad]), one row per control tick.
    gains : PIDGains, optional
        PID gains (default the model's).
    fingerpad_rest : array_like, shape (4,), optional
        Pose at which the finger's pad is unloaded [m, rad]; None: no finger.

    Returns
    -------
    ClosedLoopResult
        The run.
    """
    p = as_vectors(poses, "poses").reshape(-1, 4)
    cmd = PoseCommander(model)
    psi = cmd.motor_targets(p)
    plant = SimulatedPlant(model, cmd.project(p[0]), fingerpad_rest=fingerpad_rest)
    return closed_loop(model, plant, psi, gains=gains)


def step_response(model: "DeviceModel", step: object, duration: float = 0.5, *, start: object | None = None,
                  gains: PIDGains | None = None, fingerpad: bool = False) -> tuple[ClosedLoopResult, np.ndarray]:
    """Closed-loop response to a pose step [m, rad] from ``start`` (default: the neutral pose).

    Parameters
    ----------
    model : DeviceModel
        Device model.
    step : array_like, shape (4,)
        Pose step (dx, dy, dz [m], dθ [rad]).
    duration : float
        Length of the run [s].
    start : array_like, shape (4,), optional
        Start pose (x, y, z [m], θ [rad]).
    gains : PIDGains, optional
        PID gains (default the model's).
    fingerpad : bool
        Put the finger's pad on the tactor, resting at ``start``.

    Returns
    -------
    ClosedLoopResult
        The run.
    numpy.ndarray, shape (4,)
        The pose target (x, y, z [m], θ [rad]).
    """
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be a finite number > 0 s, got {duration}")
    p0 = np.array(model.limits.neutral_pose if start is None else start, dtype=float)
    target = p0 + as_vectors(step, "step").reshape(4)
    cmd = PoseCommander(model)
    psi = cmd.motor_targets(target)
    plant = SimulatedPlant(model, p0, fingerpad_rest=p0 if fingerpad else None)
    n = int(round(duration * model.controller.rate))
    return closed_loop(model, plant, np.tile(psi, (n, 1)), gains=gains), target
