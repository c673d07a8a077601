"""How the simulated device follows its command: the energy the finger gets at the pad, and the stability margins of
the position loop that turns the commanded wrench into the pad's.

* :func:`finger_work`: work done on the finger by the commanded wrench (the virtual port, which the passivity
  controller keeps ≤ 0 over closed cycles) and by the wrench the simulated pad really delivers (which lags it).
* :func:`position_loop_margins`: gain and phase margins of each leg's PID loop (python-control), linearised at the
  neutral pose with the fingerpad in contact, in discrete time at the loop rate (zero-order hold, the PID's
  filtered derivative), and the stability of the whole closed 4-leg loop. The Jᵀ feed-forward of the demos is
  computed from the commanded wrench, which comes from the tracked finger, not from the device's state: it adds no
  feedback path and does not move these margins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics.haptics.rendering import twist_about

if TYPE_CHECKING:
    from origami_haptics.experiments.demos import DemoResult
    from origami_haptics.model.params import DeviceModel

__all__ = ["finger_work", "LoopMargins", "position_loop_margins"]


def finger_work(result: "DemoResult", device_rotation: np.ndarray | None = None) -> dict[str, float]:
    """Work [J] done ON the fed-back finger along its tracked motion, with each tick's wrench held over the tick
    (zero-order hold): Σ_k R_k F_k · (x_{k+1} − x_k) + M_k Δφ_k, R_k the device frame in the world (the finger's
    rotation times ``device_rotation``, the frames' ``fingertip_from_device``; default identity) and Δφ_k the
    finger's twist about the device's z axis over the tick.

    ``"virtual"`` is the wrench the pipeline commands (the rendering port after its passivity controller and the
    clip rule), ``"pad"`` the wrench the simulated fingerpad really delivers. Over closed cycles the first is ≤ 0
    (passive at the virtual port); the second need not be: the device's force lags the command, so a finger that
    presses and withdraws gets more back on the way out than it put in on the way in.

    Parameters
    ----------
    result : DemoResult
        A run (its ``finger_poses`` give the rotations).
    device_rotation : numpy.ndarray, shape (3, 3), optional
        The device frame in the fingertip frame (dimensionless).

    Returns
    -------
    dict
        ``"virtual"`` and ``"pad"`` [J].
    """
    from origami_haptics._util.rotations import quat_to_matrix

    Rf = quat_to_matrix(result.finger_poses[:, 0, 3:]) @ (np.eye(3) if device_rotation is None else device_rotation)
    dx = np.diff(result.finger, axis=0)
    dphi = np.array([twist_about(Rf[k + 1] @ Rf[k].T, Rf[k][:, 2]) for k in range(dx.shape[0])])
    out = {}
    for key, w in (("virtual", result.desired), ("pad", result.achieved)):
        f_world = np.einsum("kij,kj->ki", Rf[:-1], w[:-1, :3])
        out[key] = float(np.sum(f_world * dx) + np.sum(w[:-1, 3] * dphi))
    return out


@dataclass(frozen=True)
class LoopMargins:
    """Stability margins of the linearised position loop, per leg (see :func:`position_loop_margins`).

    Attributes
    ----------
    gain_margin_db : numpy.ndarray, shape (4,)
        Gain margin [dB] (inf if the phase never reaches −180° below the Nyquist frequency).
    phase_margin_deg : numpy.ndarray, shape (4,)
        Phase margin [°].
    crossover_hz : numpy.ndarray, shape (4,)
        Gain crossover frequency [Hz].
    spectral_radius : float
        Largest |eigenvalue| of the closed 4-leg loop's discrete state matrix (dimensionless; < 1: stable; the
        slowest mode is the integrator's, K_i being small).
    coupled_gain_margin_db : float
        The factor [dB] on all three PID gains at which the coupled 4-leg loop loses stability (its spectral radius
        reaches 1), found by bisection: below the per-leg margins, as the legs share the plate and the pad.
    """

    gain_margin_db: np.ndarray
    phase_margin_deg: np.ndarray
    crossover_hz: np.ndarray
    spectral_radius: float
    coupled_gain_margin_db: float

    def to_dict(self) -> dict:
        """The margins, JSON-ready.

        Returns
        -------
        dict
            ``gain_margin_dB``, ``phase_margin_deg``, ``crossover_Hz`` (per leg) and ``spectral_radius``.
        """
        return {"gain_margin_dB": [float(v) for v in self.gain_margin_db],
                "phase_margin_deg": [float(v) for v in self.phase_margin_deg],
                "crossover_Hz": [float(v) for v in self.crossover_hz], "spectral_radius": float(self.spectral_radius),
                "coupled_gain_margin_dB": float(self.coupled_gain_margin_db)}


def _leg_matrices(model: "DeviceModel", pad: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass, damping and stiffness matrices on the gearhead output angles at the neutral pose [SI]."""
    import origami_haptics as oh

    pose = np.array(model.limits.neutral_pose)
    q = oh.ik(model, pose)
    Jp = oh.jacobian_motor(model, pose, q)
    rate = oh.motor_angle_rate(model, q)
    mech, fp = model.mechanism, model.fingerpad
    M = np.diag(model.gearhead.ratio**2 * model.motor.rotor_inertia + mech.leg_inertia / rate**2)
    M = M + Jp.T @ np.diag([mech.plate_mass] * 3 + [mech.plate_inertia]) @ Jp
    C = np.diag(np.full(4, model.gearhead.ratio**2 * model.motor.viscous_friction))
    K = np.zeros((4, 4))
    if pad:
        K = Jp.T @ np.diag([fp.stiffness] * 3 + [fp.torsional_stiffness]) @ Jp
        C = C + Jp.T @ np.diag([fp.damping] * 3 + [fp.torsional_damping]) @ Jp
    return M, C, K


def _pid_tf(model: "DeviceModel"):  # noqa: ANN202 - control.TransferFunction
    """The PID as :func:`control.pid.pid_step` runs it, output torque per rad of error, in z: K_p + K_i T/(z − 1)
    + K_d (1 − a)(z − 1)/(T (z − a)), a = exp(−2π f_c T) (the derivative acts on the measurement; for the loop
    gain the sign is the same)."""
    import control as ct

    c = model.controller
    T = 1.0 / c.rate
    a = math.exp(-2 * math.pi * c.derivative_cutoff * T)
    return (ct.tf([c.kp], [1.0], T) + ct.tf([c.ki * T], [1.0, -1.0], T)
            + ct.tf([c.kd * (1 - a) / T, -c.kd * (1 - a) / T], [1.0, -a], T))


def position_loop_margins(model: "DeviceModel", *, pad: bool = True) -> LoopMargins:
    """Gain and phase margins of each leg's position loop and the stability of the whole, linearised at the
    neutral pose (dry friction, the encoder's quantisation and the current limit left out).

    Each leg: output inertia M_jj (rotor N² J + leg + plate mapped), the pad's stiffness and damping mapped onto
    it (Jψᵀ K Jψ)_jj, discretised with a zero-order hold at the loop rate, in series with the PID as it runs
    (python-control's ``stability_margins``). The whole: the coupled 4-leg state space with the same PID on each
    leg, and the common gain factor at which it loses stability.

    Parameters
    ----------
    model : DeviceModel
    pad : bool
        With the fingerpad in contact (default) or free.

    Returns
    -------
    LoopMargins
    """
    import control as ct

    T = 1.0 / model.controller.rate
    M, C, K = _leg_matrices(model, pad)
    pid = _pid_tf(model)
    gm, pm, wc = np.empty(4), np.empty(4), np.empty(4)
    for j in range(4):
        G = ct.c2d(ct.tf([1.0], [M[j, j], C[j, j], K[j, j]]), T, method="zoh")
        g, p, _, _, w_gc, _ = ct.stability_margins(pid * G)
        gm[j] = 20 * math.log10(g) if math.isfinite(g) else math.inf
        pm[j], wc[j] = p, w_gc / (2 * math.pi)
    lo, hi = 1.0, 100.0  # gain factors: stable at lo (checked), unstable at hi
    rho = _spectral_radius(model, M, C, K)
    if rho >= 1.0:
        lo = hi = 1.0
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        if _spectral_radius(model, M, C, K, mid) < 1.0:
            lo = mid
        else:
            hi = mid
    return LoopMargins(gm, pm, wc, rho, 20 * math.log10(lo))


def _spectral_radius(model: "DeviceModel", M: np.ndarray, C: np.ndarray, K: np.ndarray, scale: float = 1.0) -> float:
    """Largest |eigenvalue| of the closed loop: the ZOH-discretised plant (M, C, K on the legs' output angles)
    with the PID on each leg, its three gains times ``scale``."""
    from scipy.signal import cont2discrete

    c = model.controller
    T = 1.0 / c.rate
    a = math.exp(-2 * math.pi * c.derivative_cutoff * T)
    m = M.shape[0]
    Mi = np.linalg.inv(M)
    Z = np.zeros((m, m))
    A = np.block([[Z, np.eye(m)], [-Mi @ K, -Mi @ C]])
    B = np.vstack([Z, Mi])
    Ad, Bd, *_ = cont2discrete((A, B, np.eye(2 * m), np.zeros((2 * m, m))), T, method="zoh")
    # state: plant x (2m), integral I (m), filtered derivative d (m), previous measurement y_prev (m); target 0.
    # τ_k = −Kp y_k + Ki I_k + Kd d_k with d_k = a d_{k−1} − (1 − a)(y_k − y_{k−1})/T (pid_step's order)
    E = np.eye(m)
    Cy = np.hstack([E, Z])
    Dx, Dd, Dy = -(1 - a) / T * Cy, a * E, (1 - a) / T * E
    kp, ki, kd = c.kp * scale, c.ki * scale, c.kd * scale
    tau_x = -kp * Cy + kd * Dx
    x, i, d, y = slice(0, 2 * m), slice(2 * m, 3 * m), slice(3 * m, 4 * m), slice(4 * m, 5 * m)
    Acl = np.zeros((5 * m, 5 * m))
    Acl[x, x] = Ad + Bd @ tau_x
    Acl[x, i] = Bd @ (ki * E)
    Acl[x, d] = Bd @ (kd * Dd)
    Acl[x, y] = Bd @ (kd * Dy)
    Acl[i, x] = -T * Cy  # I_{k+1} = I_k + T e_k, e = −y
    Acl[i, i] = E
    Acl[d, x], Acl[d, d], Acl[d, y] = Dx, Dd, Dy  # the state keeps d_k
    Acl[y, x] = Cy  # y_prev ← y_k
    return float(np.max(np.abs(np.linalg.eigvals(Acl))))
