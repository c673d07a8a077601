"""The simulated device: four motors with gearheads and encoders driving the origami mechanism, loaded by a
fingerpad, integrated at a fine fixed step.

Coordinates are the gearhead output angles. Per leg, the motor side carries the reflected rotor inertia N² J_rotor,
the net motor torque through the gearhead (the dry friction acts on the motor shaft, before the gear: η N (k_t i −
τ_c sgn ω) motoring, N (k_t i − τ_c sgn ω) / η backdriven; :func:`actuators.gear_factor`, as the statics'
:func:`~origami_haptics.mechanism.statics.friction_output_torque`) and the viscous N² b. The mechanism side: legs'
inertia (J_leg / (dψ/dq)²) and the plate's mass and inertia mapped through dp/dψ (Jψᵀ M_plate Jψ), gravity on the
plate and the fingerpad, whose wrench reaches the legs as Jψᵀ w. The fingerpad is unilateral and friction-limited
(:func:`pad_wrench`; assumptions in :class:`origami_haptics.model.params.Fingerpad`): it pushes but never pulls,
and shear and torsion exist only under normal load, inside the soft-finger limit surface. With
``series_stiffness`` = 0 the two sides are one rigid body per leg; otherwise a spring-damper joins them (the
origami's flexibility, which the paper blames for its resonance peaks).

Integrator: semi-implicit (symplectic) Euler at ``substeps`` per control tick. It is first-order but keeps the
energy of the undamped oscillator bounded (no spurious gain, which matters for the passivity test), and the step
(131 µs at 1900 Hz × 4) is about 10 times shorter than the fastest closed-loop pole of the rigid model (86 Hz with
the paper's gains); with a series spring the caller must give enough substeps for it (checked: ω_n Δt ≤ 0.3). Dry
friction is an impulse through the mass matrix that may stop a joint but never reverse it (it removes kinetic
energy). The plate's velocity-product (Coriolis) terms are left out: its mapped inertia is about 1 % of the rotors'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics.errors import DeviceStateError, InputError
from origami_haptics.haptics.contact import disc_torsion_arm, limit_surface_return
from origami_haptics.mechanism.compiled import compiled
from origami_haptics.mechanism.encoder import encoder_counts_into
from origami_haptics.mechanism import _chain_kernels as K, _fourbar_kernels as FB, _jacobian_kernels as JK
from origami_haptics.sim.actuators import gear_factor

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["pack_plant", "PlantState", "SimulatedPlant", "plant_substeps", "pad_wrench", "fingerpad_wrench_into"]

from origami_haptics._util.jit import jit as _jit  # noqa: E402

# the packed parameters' and the state's layout, and pack_plant (sim/_plant_layout.py)
from origami_haptics.sim._plant_layout import (  # noqa: E402
    _ANC, _BL, _BOND, _BV, _CF, _CFR, _CS, _ETA, _FON, _G, _IP, _JLEG, _JROT, _KF, _KFR, _KS, _KT, _MP, _MU, _N,
    _NPP, _PL, _PM, _POSE, _Q, _RAD, _REST, _TC, _WL, _WM, NSTATE, pack_plant,
)


@_jit
def pad_wrench(pp, pose, pdot, anchor, out) -> bool:
    """Wrench ON the finger [N, N, N, N·m] from the fingerpad (model docs: :class:`model.params.Fingerpad`).

    Unilateral normal force F_n = max(0, k δ + c δ̇), δ = z − z_rest the tactor's travel into the pad. Tangential
    springs k (p − anchor) (+ damping) and k_θ (θ − anchor_θ) act only while F_n > 0 and, for a frictional pad,
    stay inside the elliptical limit surface (|F_t|/(μ F_n))² + (M_z/M_max)² ≤ 1, M_max = (2/3) μ a F_n (the
    renderer's uniform disc, :mod:`origami_haptics.haptics.contact`); on the boundary ``anchor`` slides (updated in
    place) along the surface's normal (maximum dissipation). Out of contact the anchor of a frictional pad follows the tactor
    (a new touch-down sticks where it lands); a bonded pad's anchor stays at the rest pose.

    Parameters
    ----------
    pp : numpy.ndarray
        Packed plant parameters (:func:`pack_plant`).
    pose, pdot : numpy.ndarray, shape (4,)
        Tactor pose (x, y, z [m], θ [rad]) and velocity [m/s, rad/s].
    anchor, out : numpy.ndarray, shape (3,) and (4,)
        The pad's anchor (x, y [m], θ [rad]), updated in place; receives the wrench (fx, fy, fz [N], τz [N·m]).

    Returns
    -------
    bool
        True in contact."""
    for i in range(4):
        out[i] = 0.0
    bonded = pp[_BOND] != 0.0
    delta = pose[2] - pp[_REST + 2]
    fn = pp[_KF] * delta + pp[_CF] * pdot[2]
    if delta <= 0.0 or fn <= 0.0:
        if not bonded:
            anchor[0], anchor[1], anchor[2] = pose[0], pose[1], pose[3]
        return False
    out[2] = fn
    fx = pp[_KF] * (pose[0] - anchor[0]) + pp[_CF] * pdot[0]
    fy = pp[_KF] * (pose[1] - anchor[1]) + pp[_CF] * pdot[1]
    mz = pp[_KFR] * K.wrap(pose[3] - anchor[2]) + pp[_CFR] * pdot[3]
    if not bonded:
        ft_max = pp[_MU] * fn
        m_max = pp[_MU] * disc_torsion_arm(pp[_RAD]) * fn
        s2 = (fx * fx + fy * fy) / (ft_max * ft_max) + mz * mz / (m_max * m_max)
        if s2 > 1.0:
            # slip along the limit surface's normal (maximum dissipation, :func:`limit_surface_return`) and move the
            # anchor so the springs carry exactly that; the work of the slip is dissipated
            sc, sth = limit_surface_return(math.sqrt(fx * fx + fy * fy), mz, ft_max, m_max, pp[_KF], pp[_KFR])
            fx, fy, mz = fx * sc, fy * sc, mz * sth
            anchor[0] = pose[0] - fx / pp[_KF]
            anchor[1] = pose[1] - fy / pp[_KF]
            anchor[2] = pose[3] - mz / pp[_KFR]
    out[0], out[1], out[3] = fx, fy, mz
    return True


@_jit
def _mechanism(pp, fbp, gp, st, Jpsi, Ml, tau_load, rate) -> bool:
    """Leg angles and pose from the link-side motor angles (tracked by Newton), dp/dψ, the mechanism's mass
    matrix on the ψ coordinates and the load torques (fingerpad, gravity). False if the mechanism cannot be
    assembled there (a four-bar or the FK fails)."""
    for i in range(4):
        q, ok = FB.fb_leg(fbp, st[_PL + i])
        if not ok:
            return False
        st[_Q + i] = q
        _, r, ok2 = FB.fb_motor(fbp, q)
        if not ok2:
            return False
        rate[i] = r
    pose = st[_POSE : _POSE + 4]
    qv = st[_Q : _Q + 4]
    if not K.newton(gp, pose, qv, 6, 1e-13):
        if K.residual(gp, pose, qv) > 1e-9:
            return False
    if JK.jacobian_one(gp, pose, qv, Jpsi) == 0.0:
        return False
    for j in range(4):
        for i in range(4):
            Jpsi[i, j] /= rate[j]  # dp/dψ_j = (dp/dq_j) / (dψ_j/dq_j)
    # mass matrix: legs (diagonal) + plate Jψᵀ diag(m, m, m, I) Jψ
    mp, ip = pp[_MP], pp[_IP]
    for i in range(4):
        for j in range(4):
            s = mp * (Jpsi[0, i] * Jpsi[0, j] + Jpsi[1, i] * Jpsi[1, j] + Jpsi[2, i] * Jpsi[2, j]) + ip * Jpsi[3, i] * Jpsi[3, j]
            Ml[i, j] = s
        Ml[i, i] += pp[_JLEG] / (rate[i] * rate[i])
    # wrench on the device: gravity on the plate, and the fingerpad pushing back on the tactor
    w = np.zeros(4)
    w[2] = -mp * pp[_G]
    if pp[_FON] != 0.0:
        pdot = np.zeros(4)
        for i in range(4):
            for j in range(4):
                pdot[i] += Jpsi[i, j] * st[_WL + j]
        wf = np.empty(4)
        pad_wrench(pp, pose, pdot, st[_ANC : _ANC + 3], wf)
        for i in range(4):
            w[i] -= wf[i]  # the pad pushes back on the tactor
    for j in range(4):
        s = 0.0
        for i in range(4):
            s += Jpsi[i, j] * w[i]
        tau_load[j] = s
    return True


@_jit
def plant_substeps(pp, fbp, gp, st, current, n_sub, dt) -> bool:
    """Advance the plant state ``st`` by ``n_sub`` steps of ``dt`` [s] with motor currents ``current`` [A] held.

    Parameters
    ----------
    pp, fbp, gp : numpy.ndarray
        Packed plant (:func:`pack_plant`), four-bar and geometry parameters (SI units).
    st : numpy.ndarray, shape (27,)
        Plant state [rad, rad/s, m] (layout in this module's ``_PM`` ... ``_ANC``); advanced in place.
    current : numpy.ndarray, shape (4,)
        Motor currents [A].
    n_sub, dt : int, float
        Number of steps (dimensionless) and step length [s].

    Returns
    -------
    bool
        False (the state left at the last good step) if the mechanism leaves the set where it can be assembled."""
    N, eta, kt = pp[_N], pp[_ETA], pp[_KT]
    jm = N * N * pp[_JROT]
    tc = pp[_TC]  # dry friction on the motor shaft, before the gear
    bv_out = N * N * pp[_BV]
    rigid = pp[_KS] == 0.0
    Jpsi = np.empty((4, 4))
    Ml = np.empty((4, 4))
    tau_load = np.empty(4)
    rate = np.empty(4)
    rhs = np.empty(4)
    acc = np.empty(4)
    Msc = np.empty((4, 5))
    Mtot = np.empty((4, 4))
    wfree = np.empty(4)
    fr = np.empty(4)
    dwf = np.empty(4)
    for _ in range(n_sub):
        if rigid:
            for i in range(4):
                st[_PL + i] = st[_PM + i]
                st[_WL + i] = st[_WM + i]
        if not _mechanism(pp, fbp, gp, st, Jpsi, Ml, tau_load, rate):
            return False
        if rigid:
            for i in range(4):
                w = st[_WM + i]
                rhs[i] = gear_factor(N, eta, kt * current[i] - tc * np.sign(w), w) * kt * current[i] - bv_out * w + tau_load[i]
                for j in range(4):
                    Mtot[i, j] = Ml[i, j]
                Mtot[i, i] += jm
            if not K.solve4(Mtot, rhs, acc, Msc):
                return False
            # dry friction as an impulse through the same mass matrix, opposing each joint's motion; a joint it
            # would reverse stops instead (first order, the impulse removes dt Σ τ_c |ω_i| of kinetic energy)
            for i in range(4):
                w_free = st[_WM + i] + dt * acc[i]
                wfree[i] = w_free
                fr[i] = gear_factor(N, eta, kt * current[i] - tc * np.sign(w_free), w_free) * tc * np.sign(w_free)
            if not K.solve4(Mtot, fr, dwf, Msc):
                return False
            for i in range(4):
                w_new = wfree[i] - dt * dwf[i]
                if w_new * wfree[i] <= 0.0:
                    w_new = 0.0
                st[_WM + i] = w_new
                st[_PM + i] += dt * w_new
        else:
            ks, cs, half_play = pp[_KS], pp[_CS], 0.5 * pp[_BL]
            for i in range(4):
                d = st[_PM + i] - st[_PL + i]
                # backlash: the spring only acts past half the play either way (a dead zone)
                if d > half_play:
                    d -= half_play
                elif d < -half_play:
                    d += half_play
                else:
                    d = 0.0
                spring = ks * d + cs * (st[_WM + i] - st[_WL + i]) * (d != 0.0 or half_play == 0.0)
                rhs[i] = spring + tau_load[i]
                w = st[_WM + i]
                tm = gear_factor(N, eta, kt * current[i] - tc * np.sign(w), w) * kt * current[i] - bv_out * w - spring
                w_free = w + dt * tm / jm
                dw = dt * gear_factor(N, eta, kt * current[i] - tc * np.sign(w_free), w_free) * tc / jm
                if abs(w_free) <= dw:
                    w_new = 0.0
                else:
                    w_new = w_free - dw * (1.0 if w_free > 0.0 else -1.0)
                st[_WM + i] = w_new
                st[_PM + i] += dt * w_new
            if not K.solve4(Ml, rhs, acc, Msc):
                return False
            for i in range(4):
                st[_WL + i] += dt * acc[i]
                st[_PL + i] += dt * st[_WL + i]
    if rigid:
        for i in range(4):
            st[_PL + i] = st[_PM + i]
            st[_WL + i] = st[_WM + i]
    return True


@_jit
def jacobian_rate(pp, fbp, gp, st) -> np.ndarray:
    """Tactor velocity ṗ = (dp/dψ) ω_link [m/s, rad/s] at the state ``st`` (NaN if it cannot be assembled)."""
    Jpsi = np.empty((4, 4))
    Ml = np.empty((4, 4))
    tau_load = np.empty(4)
    rate = np.empty(4)
    work = st.copy()
    pdot = np.full(4, np.nan)
    if not _mechanism(pp, fbp, gp, work, Jpsi, Ml, tau_load, rate):
        return pdot
    for i in range(4):
        pdot[i] = 0.0
        for j in range(4):
            pdot[i] += Jpsi[i, j] * work[_WL + j]
    return pdot


@_jit
def fingerpad_wrench_into(pp, fbp, gp, st, out) -> None:
    """``out`` = the wrench the fingerpad receives at the state ``st`` (zero without a finger), as :func:`pad_wrench`
    at the tactor's pose and velocity, on copies: the anchor does not move. One compiled call
    (:meth:`SimulatedPlant.fingerpad_wrench`: a study logs it every tick; the closed loop's log).

    Parameters
    ----------
    pp, fbp, gp : numpy.ndarray
        Packed plant (:func:`pack_plant`), four-bar and geometry parameters (SI units).
    st : numpy.ndarray, shape (27,)
        Plant state (layout in :mod:`origami_haptics.sim._plant_layout`), not changed.
    out : numpy.ndarray, shape (4,)
        Receives (fx, fy, fz [N], τz [N·m]) on the finger."""
    for i in range(4):
        out[i] = 0.0
    if pp[_FON] == 0.0:
        return
    pose = st[_POSE : _POSE + 4].copy()
    anchor = st[_ANC : _ANC + 3].copy()
    pad_wrench(pp, pose, jacobian_rate(pp, fbp, gp, st), anchor, out)


@_jit
def _energy(pp, fbp, gp, st) -> float:
    Jpsi = np.empty((4, 4))
    Ml = np.empty((4, 4))
    tau_load = np.empty(4)
    rate = np.empty(4)
    work = st.copy()
    if not _mechanism(pp, fbp, gp, work, Jpsi, Ml, tau_load, rate):
        return np.nan
    jm = pp[_N] ** 2 * pp[_JROT]
    e = 0.0
    for i in range(4):
        e += 0.5 * jm * st[_WM + i] ** 2
        for j in range(4):
            e += 0.5 * st[_WL + i] * Ml[i, j] * st[_WL + j]
        if pp[_KS] != 0.0:
            d = abs(st[_PM + i] - st[_PL + i])
            d = max(d - 0.5 * pp[_BL], 0.0)
            e += 0.5 * pp[_KS] * d * d
    pose = work[_POSE : _POSE + 4]
    e += pp[_MP] * pp[_G] * pose[2]
    if pp[_FON] != 0.0:
        delta = pose[2] - pp[_REST + 2]
        if delta > 0.0:  # only a compressed pad stores energy; its tangential springs hang on the anchor
            e += 0.5 * pp[_KF] * delta * delta
            e += 0.5 * pp[_KF] * ((pose[0] - work[_ANC]) ** 2 + (pose[1] - work[_ANC + 1]) ** 2)
            e += 0.5 * pp[_KFR] * K.wrap(pose[3] - work[_ANC + 2]) ** 2
    return e


@dataclass(frozen=True)
class PlantState:
    """A snapshot of the plant (angles at the gearhead output).

    Attributes
    ----------
    motor_angle, motor_speed, link_angle, link_speed : numpy.ndarray, shape (4,)
        Motor- and link-side angles [rad] and speeds [rad/s] (the two sides equal without a series spring).
    leg_angles, pose : numpy.ndarray, shape (4,)
        Leg angles [rad]; tactor pose (x, y, z [m], θ [rad])."""

    motor_angle: np.ndarray
    motor_speed: np.ndarray
    link_angle: np.ndarray
    link_speed: np.ndarray
    leg_angles: np.ndarray
    pose: np.ndarray


class SimulatedPlant:
    """The device's mechanics and actuators, stepped by a controller.

    Parameters
    ----------
    model : DeviceModel
    pose : array_like, shape (4,)
        Initial pose at rest [m, rad] (default: the home pose, where the encoders are zeroed).
    fingerpad_rest : array_like, optional
        Pose at which the fingerpad is unloaded [m, rad]; None (default) = no finger in the device.
    substeps : int
        Integration steps per control tick (dimensionless).
    backlash : bool
        Model the gearhead's play as a dead zone in the series spring (needs ``mechanism.series_stiffness`` > 0).
    """

    def __init__(self, model: "DeviceModel", pose: object | None = None, *, fingerpad_rest: object | None = None,
                 substeps: int = 4, backlash: bool = False) -> None:
        from origami_haptics.mechanism.kinematics import ik
        from origami_haptics.mechanism.fourbar import motor_angles

        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise InputError(f"substeps must be a positive integer, got {substeps!r}")
        self.model = model
        self.substeps = substeps
        self.dt = 1.0 / model.controller.rate / substeps
        p0 = np.array(model.limits.home_pose if pose is None else pose, dtype=float)
        q0 = ik(model, p0)
        psi0 = motor_angles(model, q0)
        self.pp = pack_plant(model, None if fingerpad_rest is None else np.asarray(fingerpad_rest, dtype=float), backlash)
        self.fbp = FB.pack_fourbar(model.fourbar)
        self.gp = compiled(model).geometry
        self._check_stiffness()
        self.state = np.zeros(NSTATE)
        self.state[_PM : _PM + 4] = psi0
        self.state[_PL : _PL + 4] = psi0
        self.state[_POSE : _POSE + 4] = p0
        self.state[_Q : _Q + 4] = q0
        rest = p0 if fingerpad_rest is None else np.asarray(fingerpad_rest, dtype=float)
        self.state[_ANC : _ANC + 3] = (rest[0], rest[1], rest[3])  # the pad's anchor starts at its rest pose
        # encoders are zeroed at the start pose (the authors' convention); zero_angle is what they read as 0
        self.zero_angle = psi0.copy()
        self.faulted = False

    def _check_stiffness(self) -> None:
        ks = self.model.mechanism.series_stiffness
        if ks > 0:
            # the link side is light: its natural frequency sets the step
            jl = self.model.mechanism.leg_inertia / 4.0 + 1e-9
            wn = math.sqrt(ks / jl)
            if wn * self.dt > 0.3:
                need = int(math.ceil(wn / self.model.controller.rate / 0.3))
                raise InputError(f"series stiffness {ks:g} N·m/rad needs at least {need} substeps per tick for a "
                                 f"stable integration (ω_n Δt ≤ 0.3), got {self.substeps}")

    def step(self, current: np.ndarray) -> bool:
        """One control tick with motor currents held.

        Parameters
        ----------
        current : array_like, shape (4,)
            Motor currents [A].

        Returns
        -------
        bool
            False if the mechanism jammed (left the set where it can be assembled)."""
        ok = plant_substeps(self.pp, self.fbp, self.gp, self.state, np.asarray(current, dtype=float), self.substeps, self.dt)
        self.faulted |= not ok
        return ok

    def set_fingerpad(self, on: bool) -> None:
        """Put the finger in (``on`` True) or take it out; needs a ``fingerpad_rest`` given at construction.

        Parameters
        ----------
        on : bool"""
        if on and self.pp[_KF] == 0.0:
            raise DeviceStateError("this plant was made without a fingerpad (fingerpad_rest)")
        self.pp[_FON] = 1.0 if on else 0.0

    def encoder_counts(self) -> np.ndarray:
        """Quadrature counts of the four motors since the zero.

        Returns
        -------
        numpy.ndarray of int64, shape (4,)
            Encoder counts (dimensionless)."""
        out, m = np.empty(4, dtype=np.int64), self.model
        encoder_counts_into(self.state[_PM : _PM + 4], self.zero_angle, m.gearhead.ratio, m.encoder.counts_per_turn, out)
        return out

    def snapshot(self) -> PlantState:
        """A copy of the present state.

        Returns
        -------
        PlantState"""
        s = self.state
        return PlantState(
            motor_angle=s[_PM : _PM + 4].copy(), motor_speed=s[_WM : _WM + 4].copy(),
            link_angle=s[_PL : _PL + 4].copy(), link_speed=s[_WL : _WL + 4].copy(),
            leg_angles=s[_Q : _Q + 4].copy(), pose=s[_POSE : _POSE + 4].copy(),
        )

    @property
    def pose(self) -> np.ndarray:
        """True tactor pose [m, rad] (what an ideal external tracker sees)."""
        return self.state[_POSE : _POSE + 4].copy()

    def fingerpad_wrench(self) -> np.ndarray:
        """Wrench the fingerpad receives now; does not move the anchor.

        Returns
        -------
        numpy.ndarray, shape (4,)
            (fx, fy, fz [N], τz [N·m]); zero without a finger."""
        out = np.empty(4)
        fingerpad_wrench_into(self.pp, self.fbp, self.gp, self.state, out)
        return out

    def energy(self) -> float:
        """Mechanical energy: kinetic + series springs + fingerpad + gravity (for passivity checks).

        Returns
        -------
        float
            Energy [J] (NaN if the mechanism cannot be assembled)."""
        return float(_energy(self.pp, self.fbp, self.gp, self.state))
