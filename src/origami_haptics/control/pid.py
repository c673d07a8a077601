"""The discrete PID per motor, on the gearhead output angle (docs/device-facts.md §3 gains), at the control rate
T = 1/rate:

* error e = ψ_target − ψ_measured (ψ_measured from the quantised encoder);
* derivative on the measurement (no kick on a target step), through a first-order low-pass of cut-off f_c:
  d_k = a d_{k−1} + (1 − a)(−(ψ_k − ψ_{k−1})/T), a = exp(−2π f_c T) (the exact discretisation of the pole);
* integral with anti-windup: integrated only while the output is not saturated in the error's direction, and
  clamped to ±integral_clamp;
* output τ = Kp e + Ki ∫e + Kd d [N·m at the gearhead output], turned into current τ / (N η k_t) plus any
  feed-forward current, saturated at the amplifier's current limit. Any non-finite input gives zero current and a
  fault flag, never a NaN output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics._util.jit import jit as _jit
from origami_haptics.errors import InputError

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["PIDGains", "PID", "pid_step"]

# PID parameter layout
_KP, _KI, _KD, _ICLAMP, _A, _T, _TORQUE_TO_CURRENT, _ILIM = range(8)

@dataclass(frozen=True)
class PIDGains:
    """PID settings in SI units; :meth:`from_model` takes the model's controller section.

    Attributes
    ----------
    kp : float
        Proportional gain [N·m/rad] (torque at the gearhead output per rad of error).
    ki : float
        Integral gain [N·m/(rad·s)].
    kd : float
        Derivative gain [N·m·s/rad].
    integral_clamp : float
        Anti-windup clamp of the error integral [rad·s].
    derivative_cutoff : float
        Cut-off of the first-order low-pass on the derivative [Hz]; below rate / 2.
    rate : float
        Control rate [Hz] (period T = 1 / rate [s]).
    """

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
                raise InputError(f"PID {name} must be finite, got {v!r}")
            if v < 0 or (name in ("rate", "derivative_cutoff") and v == 0):
                raise InputError(f"PID {name} must be {'> 0' if name in ('rate', 'derivative_cutoff') else '>= 0'}, got {v!r}")
        if self.derivative_cutoff >= self.rate / 2:
            raise InputError(
                f"derivative cut-off {self.derivative_cutoff:g} Hz must be below the Nyquist rate {self.rate / 2:g} Hz"
            )

    @classmethod
    def from_model(cls, model: "DeviceModel", **changes: float) -> "PIDGains":
        """The gains of ``model.controller``, with any field replaced.

        Parameters
        ----------
        model : DeviceModel
            The device model (its ``controller`` section).
        **changes : float
            Fields to override, in the units of the attributes (e.g. ``rate=400.0`` [Hz]).

        Returns
        -------
        PIDGains
        """
        c = model.controller
        base = dict(kp=c.kp, ki=c.ki, kd=c.kd, integral_clamp=c.integral_clamp, derivative_cutoff=c.derivative_cutoff,
                    rate=c.rate)
        base.update(changes)
        return cls(**base)

    def packed(self, model: "DeviceModel") -> np.ndarray:
        """The parameter vector :func:`pid_step` reads.

        Parameters
        ----------
        model : DeviceModel
            Gives the gearhead ratio and efficiency, the torque constant and the amplifier's current limit.

        Returns
        -------
        numpy.ndarray, shape (8,)
            kp, ki, kd, integral_clamp (units as the attributes), filter coefficient a = exp(−2π f_c T)
            (dimensionless), T [s], torque-to-current factor 1 / (N η k_t) [A/(N·m)], current limit [A].
        """
        g = model.gearhead
        return np.array([
            self.kp, self.ki, self.kd, self.integral_clamp,
            math.exp(-2 * math.pi * self.derivative_cutoff / self.rate), 1.0 / self.rate,
            1.0 / (g.ratio * g.efficiency * model.motor.torque_constant), model.amplifier.current_limit,
        ])


#: Size of the PID's state vector (:func:`pid_step`): integral (4), previous measurement (4), filtered derivative (4),
#: started flag (1).
STATE_SIZE = 13


@_jit
def pid_step(par, st, target, measured, feedforward, out) -> bool:
    """One PID tick for the four motors; writes the current command [A] into ``out``.

    Parameters
    ----------
    par : numpy.ndarray, shape (8,)
        Packed parameters (:meth:`PIDGains.packed`).
    st : numpy.ndarray, shape (STATE_SIZE,)
        State, updated in place: integral (4) [rad·s], previous measurement (4) [rad], filtered derivative (4)
        [rad/s], initialised flag (0 or 1).
    target, measured : numpy.ndarray, shape (4,)
        Target and measured gearhead output angles [rad].
    feedforward : numpy.ndarray, shape (4,)
        Feed-forward current added to the PID output [A].
    out : numpy.ndarray, shape (4,)
        Receives the current command [A], saturated at the current limit.

    Returns
    -------
    bool
        False (and zero current in ``out``) on any non-finite input, else True.
    """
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

    Parameters
    ----------
    model : DeviceModel
        The device model (gearhead, motor, amplifier; the controller section for the default gains).
    gains : PIDGains, optional
        Default: :meth:`PIDGains.from_model`.
    state : numpy.ndarray, shape (STATE_SIZE,), float64, optional
        The buffer that holds the state (zeroed here; default: a new one).
    """

    def __init__(self, model: "DeviceModel", gains: PIDGains | None = None, *, state: np.ndarray | None = None) -> None:
        self.model = model
        self.gains = gains or PIDGains.from_model(model)
        self._par = self.gains.packed(model)
        if state is not None and (state.shape != (STATE_SIZE,) or state.dtype != np.float64):
            raise InputError(f"PID state must be a float64 array of shape ({STATE_SIZE},), got {state.dtype} "
                             f"{state.shape}")
        # a caller's buffer (the pipeline's TickData field, which the compiled tick updates) or its own
        self._st = np.zeros(STATE_SIZE) if state is None else state
        self._st[:] = 0.0
        self.faults = 0

    def step_into(self, target: np.ndarray, measured: np.ndarray, feedforward: np.ndarray, out: np.ndarray) -> None:
        """The unchecked per-tick form of :meth:`update`: contiguous float64 arrays of 4 in, the current command [A]
        written into ``out``; a non-finite input gives zero current and counts in ``faults``.

        Parameters
        ----------
        target, measured : numpy.ndarray, shape (4,)
            Target and measured gearhead output angles [rad].
        feedforward : numpy.ndarray, shape (4,)
            Feed-forward current [A].
        out : numpy.ndarray, shape (4,)
            Receives the current command [A].
        """
        if not pid_step(self._par, self._st, target, measured, feedforward, out):
            self.faults += 1

    def state_copy(self) -> np.ndarray:
        """A copy of the controller's state (integral, previous measurement, filtered derivative, started flag),
        for :meth:`restore` (a warm-up that must leave no trace).

        Returns
        -------
        numpy.ndarray, shape (STATE_SIZE,)
        """
        return self._st.copy()

    def restore(self, state: np.ndarray) -> None:
        """Put back a state taken with :meth:`state_copy`.

        Parameters
        ----------
        state : numpy.ndarray, shape (STATE_SIZE,)
        """
        self._st[:] = state

    def reset(self) -> None:
        """Zero the integral, the derivative filter and the previous measurement."""
        self._st[:] = 0.0

    def update(self, target: object, measured: object, feedforward: object | None = None) -> np.ndarray:
        """Current command [A] for motor-angle ``target`` and ``measured`` [rad] (and a feed-forward current [A]).

        Parameters
        ----------
        target, measured : array_like, shape (4,)
            Target and measured gearhead output angles [rad].
        feedforward : array_like, shape (4,), optional
            Feed-forward current [A]; default zero.

        Returns
        -------
        numpy.ndarray, shape (4,)
            Current command [A], saturated at the amplifier's limit; zero (and ``faults`` counted) on non-finite input.
        """
        out = np.empty(4)
        t = np.asarray(target, dtype=float).reshape(4)
        mm = np.asarray(measured, dtype=float).reshape(4)
        ff = np.zeros(4) if feedforward is None else np.asarray(feedforward, dtype=float).reshape(4)
        if not pid_step(self._par, self._st, t, mm, ff, out):
            self.faults += 1
        return out

    @property
    def integral(self) -> np.ndarray:
        """Copy of the four error integrals [rad·s]."""
        return self._st[:4].copy()
