"""Actuator models: DC motor, gearhead, encoder, current amplifier with its DAC (docs/device-facts.md §3).

The kernels here (numba) are what the simulated plant and the controller call every tick; the Python functions
around them are for analysis and tests.

* DC motor: L di/dt = U − R i − k_e ω, J ω̇ = k_t i − τ_friction − τ_load, with k_e = k_t in SI units.
* Gearhead: ratio N, efficiency η by direction of power flow: τ_out = η N τ_m when the motor drives the load
  (τ_m ω ≥ 0), N τ_m / η when the load drives the motor (statics module docstring). τ_m is the net shaft torque,
  k_t i minus the motor's dry friction, which acts before the gear (:func:`gear_factor`).
* Encoder: 128 lines × 4 edges = 512 counts per motor turn; the controller sees floor-quantised angles.
* Amplifier: a voltage-controlled current source (0.1 A/V) fed by a ±5 V 16-bit DAC; the software limit clips the
  command (0.1 A). The winding's electrical time constant L/R = 3.6 µs is 145 times shorter than the 526 µs
  control period and the amplifier regulates the current, so the winding current is the amplifier's output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import expm

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel, Motor

__all__ = [
    "gear_output_torque",
    "gear_factor",
    "dac_current",
    "dac_currents",
    "encoder_counts",
    "counts_to_output_angle",
    "MotorStepResponse",
    "motor_voltage_step",
]

from origami_haptics._util.jit import jit as _jit  # noqa: E402
from origami_haptics.errors import InputError
from origami_haptics.mechanism.encoder import counts_to_output_angle, encoder_counts  # noqa: F401 - the encoder, re-exported


@_jit
def gear_factor(ratio: float, efficiency: float, tau_motor: float, omega: float) -> float:
    """τ_out / τ_motor of the gearhead: η N when motoring (τ_m ω ≥ 0, at rest too), N / η when backdriven.

    Parameters
    ----------
    ratio : float
        Gear ratio N (dimensionless).
    efficiency : float
        Gearhead efficiency η (dimensionless, 0 < η ≤ 1).
    tau_motor : float
        Net torque on the motor shaft [N·m]: the drive minus the motor's dry friction, which acts before the gear.
    omega : float
        Speed [rad/s]; only its sign (with that of ``tau_motor``) matters.

    Returns
    -------
    float
        τ_out / τ_motor (dimensionless).
    """
    if tau_motor * omega >= 0.0:  # motoring (or at rest): losses reduce the output
        return efficiency * ratio
    return ratio / efficiency  # backdriven: the load must overcome the losses too


@_jit
def gear_output_torque(ratio: float, efficiency: float, tau_motor: float, omega: float) -> float:
    """Torque [N·m] the gearhead puts on its output for motor torque ``tau_motor`` at output speed ``omega``.

    Parameters
    ----------
    ratio, efficiency, tau_motor, omega : float
        As for :func:`gear_factor`: N, η (dimensionless), the net motor torque [N·m] and the speed [rad/s].

    Returns
    -------
    float
        Output torque [N·m]: η N τ_m when motoring, N τ_m / η when backdriven.
    """
    return gear_factor(ratio, efficiency, tau_motor, omega) * tau_motor


@_jit
def dac_current(command: float, limit: float, transconductance: float, dac_range: float, dac_bits: int) -> float:
    """Current [A] the amplifier delivers for a commanded current: clipped to ±limit, turned into a DAC voltage,
    quantised to the DAC's 2^bits levels over ±range, and back through the transconductance. NaN gives 0.

    Parameters
    ----------
    command : float
        Commanded current [A].
    limit : float
        Software current limit [A].
    transconductance : float
        Amplifier gain [A/V].
    dac_range : float
        DAC output range ±``dac_range`` [V].
    dac_bits : int
        DAC resolution [bits].

    Returns
    -------
    float
        Delivered current [A], |current| ≤ ``limit``.
    """
    if not math.isfinite(command):
        return 0.0
    c = min(max(command, -limit), limit)
    lsb = 2.0 * dac_range / (2.0**dac_bits)
    volts = min(max(round(c / transconductance / lsb) * lsb, -dac_range), dac_range - lsb)
    # rounding may land one level past the limit: step back toward zero so |current| never exceeds it
    if volts * transconductance > limit:
        volts -= lsb
    elif volts * transconductance < -limit:
        volts += lsb
    return volts * transconductance


@_jit
def dac_currents(commands, out, limit, transconductance, dac_range, dac_bits) -> None:
    """:func:`dac_current` of each commanded current [A] in ``commands``, written into ``out`` (one compiled call
    for the four motors of a tick: the per-tick form of the simulated backend).

    Parameters
    ----------
    commands : numpy.ndarray, shape (n,)
        Commanded currents [A].
    out : numpy.ndarray, shape (n,)
        Receives the delivered currents [A].
    limit, transconductance, dac_range : float
        Software current limit [A], amplifier gain [A/V], DAC range ±[V].
    dac_bits : int
        DAC resolution [bits].
    """
    for i in range(commands.shape[0]):
        out[i] = dac_current(commands[i], limit, transconductance, dac_range, dac_bits)


@dataclass(frozen=True)
class MotorStepResponse:
    """Voltage-step response of the bare motor (no gearhead, no load).

    Attributes
    ----------
    t : numpy.ndarray, shape (n,)
        Times [s].
    current : numpy.ndarray, shape (n,)
        Winding current [A].
    speed : numpy.ndarray, shape (n,)
        Rotor speed [rad/s].
    """

    t: np.ndarray
    current: np.ndarray
    speed: np.ndarray


def _motor_matrices(motor: "Motor", inertia: float) -> tuple[np.ndarray, np.ndarray]:
    R, L, k = motor.resistance, motor.inductance, motor.torque_constant
    b = motor.viscous_friction
    A = np.array([[-R / L, -k / L], [k / inertia, -b / inertia]])
    B = np.array([1.0 / L, 0.0])
    return A, B


def motor_voltage_step(model: "DeviceModel", voltage: float, t: np.ndarray, *, load_inertia: float = 0.0,
                       locked: bool = False) -> MotorStepResponse:
    """Exact response of the linear motor (i, ω) to a voltage step, by the matrix exponential.

    Dry friction is left out (it makes the model nonlinear). With ``locked`` the rotor is held: the current
    rises to the stall current U/R with time constant L/R.

    Parameters
    ----------
    model : DeviceModel
        Device model; its ``motor`` (resistance [Ω], inductance [H], torque constant [N·m/A], rotor inertia
        [kg·m²], viscous friction [N·m·s/rad]) is used.
    voltage : float
        Step height [V].
    t : numpy.ndarray
        Times [s] (≥ 0).
    load_inertia : float
        Extra inertia on the motor shaft [kg·m²].
    locked : bool
        Hold the rotor (speed stays 0).

    Returns
    -------
    MotorStepResponse
        Current [A] and speed [rad/s] at the times ``t`` [s].
    """
    if not math.isfinite(voltage):
        raise InputError(f"voltage must be finite, got {voltage}")
    t = np.asarray(t, dtype=float)
    if np.any(t < 0) or not np.all(np.isfinite(t)):
        raise InputError("times must be finite and >= 0")
    m = model.motor
    if locked:
        tau = m.inductance / m.resistance
        i = voltage / m.resistance * (1 - np.exp(-t / tau))
        return MotorStepResponse(t=t, current=i, speed=np.zeros_like(t))
    A, B = _motor_matrices(m, m.rotor_inertia + load_inertia)
    # x(t) = A⁻¹ (e^{At} − I) B U for a step from rest
    Ainv = np.linalg.inv(A)
    xs = np.array([Ainv @ (expm(A * tk) - np.eye(2)) @ B * voltage for tk in t])
    return MotorStepResponse(t=t, current=xs[:, 0], speed=xs[:, 1])
