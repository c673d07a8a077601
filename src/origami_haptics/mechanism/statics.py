"""Statics: wrench on the finger ↔ leg torques ↔ gearhead output torques ↔ motor torques ↔ currents, and the
force capability of the device at a pose.

Wrench w = (Fx, Fy, Fz, Mz) is applied BY the device ON the finger, in the base frame [N, N, N, N·m].
By virtual work the leg torques that hold it are τ = Jᵀ w with J = dp/dq (power τ·q̇ = w·ṗ).

Gearhead efficiency η depends on the direction of power flow:

* ``"motoring"`` (motor drives the load, the case of pushing on a finger): τ_out = η N τ_motor, so a wanted output
  torque needs τ_motor = τ_out / (η N) -- losses cost current;
* ``"backdriving"`` (the finger drives the motor): τ_out = N τ_motor / η -- losses help hold the load.

A static hold does no work, so neither is exact; ``motoring`` is the default because it is the conservative
choice both for the current a wrench needs and for the wrench a current limit allows. The backdriving efficiency is
an **assumption**: maxon states η = 0.68 for the motor driving the load only; using the same η backwards is this
project's choice, not a data-sheet figure.
The four-bar is treated as lossless: τ_q = τ_ψ dψ/dq (docs/device-facts.md §2).

Dry friction (``friction=True``): the motor's dry friction τ_c (the no-load loss, :attr:`Motor.coulomb_friction`)
acts on the motor shaft, before the gearhead, so it passes through the gear with the motor torque: the output torque
is η N (k_t i − τ_c) when motoring and N (k_t i + τ_c) / η when backdriven (the friction opposes the motion, which
the load drives). At the output that is η N τ_c = 0.96 mN·m motoring (16 % of the 6.09 mN·m that 0.1 A gives) and
N τ_c / η = 2.07 mN·m backdriven (:func:`friction_output_torque`, the one owner, also used by the simulated plant).
A device pushing into a sensor arrives there moving, so the friction opposes the push: a friction-aware current
limit allows η N (k_t i_max − τ_c) at the output (motoring). The torque ratings of the gearhead are output torques
and do not change.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from origami_haptics.mechanism import _statics_kernels as SK
from origami_haptics._util.checks import as_vectors
from origami_haptics.mechanism._core import jacobian_rate_raw, pose_q, raise_fourbar_open
from origami_haptics.mechanism.fourbar import motor_angle_rate
from origami_haptics.errors import InputError

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = [
    "joint_torques",
    "output_torques",
    "motor_torques",
    "motor_currents",
    "wrench_from_currents",
    "ForceCapability",
    "force_capability",
    "LIMIT_NAMES",
    "friction_output_torque",
]

PowerFlow = Literal["motoring", "backdriving"]


# ---- q, J and dψ/dq are found once per public call and passed on (issue 11: no public function calls another) -


def _setup(model: "DeviceModel", pose: object, q: object | None, *, rate: bool = False):  # noqa: ANN202
    """Checked pose, its leg angles (IK only when not given) and J = dp/dq, each computed once; with ``rate`` also
    dψ/dq of the four-bar (J and the rate come from one kernel call)."""
    pose, q = pose_q(model, pose, q)
    J, r, flags = jacobian_rate_raw(model, pose, q)
    if flags & 1:
        raise np.linalg.LinAlgError("dp/dq does not exist at a parallel singularity (det A = 0)")
    if not rate:
        return pose, q, J
    if flags & 2:
        raise_fourbar_open(q, np.isnan(r), "leg angle q")
    return pose, q, J, r


def _leg_torques(J: np.ndarray, w: np.ndarray) -> np.ndarray:
    # τ = Jᵀ w as the row vector wᵀ J: matmul broadcasts over any batch and costs a third of einsum on one pose
    return np.matmul(w[..., None, :], J)[..., 0, :]


# ---------------------------------------------------------------------------------------------------------------


def _gear_factor(model: "DeviceModel", power_flow: PowerFlow) -> float:
    """τ_out / τ_motor of the gearhead for the given direction of power flow."""
    n, eta = model.gearhead.ratio, model.gearhead.efficiency
    if power_flow == "motoring":
        return n * eta
    if power_flow == "backdriving":
        return n / eta
    raise InputError(f"power_flow must be 'motoring' or 'backdriving', got {power_flow!r}")


def joint_torques(model: "DeviceModel", pose: object, wrench: object, q: object | None = None) -> np.ndarray:
    """Leg torques τ = Jᵀ w [N·m] that hold ``wrench`` at ``pose`` (virtual work).

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : array_like, shape (..., 4)
        (x, y, z, θ) [m, m, m, rad].
    wrench : array_like, shape (..., 4)
        (Fx, Fy, Fz, Mz) on the finger [N, N, N, N·m].
    q : array_like, shape (..., 4), optional
        Leg angles at ``pose`` [rad] if known (saves an IK).

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Leg torques [N·m], positive in the direction of increasing q.
    """
    pose, q, J = _setup(model, pose, q)
    w = as_vectors(wrench, "wrench")
    return _leg_torques(J, w)


def output_torques(model: "DeviceModel", pose: object, wrench: object, q: object | None = None) -> np.ndarray:
    """Gearhead output torques τ_ψ = τ_q / (dψ/dq) that hold ``wrench`` at ``pose``.

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : array_like, shape (..., 4)
        (x, y, z, θ) [m, m, m, rad].
    wrench : array_like, shape (..., 4)
        (Fx, Fy, Fz, Mz) on the finger [N, N, N, N·m].
    q : array_like, shape (..., 4), optional
        Leg angles at ``pose`` [rad] if known (saves an IK).

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Output torques [N·m].
    """
    pose, q, J, rate = _setup(model, pose, q, rate=True)
    return _leg_torques(J, as_vectors(wrench, "wrench")) / rate


def motor_torques(
    model: "DeviceModel", pose: object, wrench: object, *, power_flow: PowerFlow = "motoring", q: object | None = None
) -> np.ndarray:
    """Motor shaft torques that hold ``wrench`` at ``pose``: τ_ψ / (N η) when motoring, τ_ψ η / N when
    backdriving (module docstring).

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : array_like, shape (..., 4)
        (x, y, z, θ) [m, m, m, rad].
    wrench : array_like, shape (..., 4)
        (Fx, Fy, Fz, Mz) on the finger [N, N, N, N·m].
    power_flow : {"motoring", "backdriving"}
        Gearhead efficiency convention (module docstring).
    q : array_like, shape (..., 4), optional
        Leg angles at ``pose`` [rad] if known (saves an IK).

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Motor torques [N·m].
    """
    pose, q, J, rate = _setup(model, pose, q, rate=True)
    return _leg_torques(J, as_vectors(wrench, "wrench")) / (rate * _gear_factor(model, power_flow))


def motor_currents(
    model: "DeviceModel", pose: object, wrench: object, *, power_flow: PowerFlow = "motoring", q: object | None = None
) -> np.ndarray:
    """Motor currents that hold ``wrench`` at ``pose``: motor torque / torque constant.

    The currents are not clipped: a wrench the amplifier cannot produce gives currents beyond its limit
    (``model.amplifier.current_limit``, 0.1 A for the paper's device). Use
    :func:`origami_haptics.mechanism.currents.current_demand` for the same currents flagged against that limit.

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : array_like, shape (..., 4)
        (x, y, z, θ) [m, m, m, rad].
    wrench : array_like, shape (..., 4)
        (Fx, Fy, Fz, Mz) on the finger [N, N, N, N·m].
    power_flow : {"motoring", "backdriving"}
        Gearhead efficiency convention (module docstring).
    q : array_like, shape (..., 4), optional
        Leg angles at ``pose`` [rad] if known (saves an IK).

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Motor currents [A].
    """
    pose, q, J, rate = _setup(model, pose, q, rate=True)
    scale = _gear_factor(model, power_flow) * model.motor.torque_constant
    return _leg_torques(J, as_vectors(wrench, "wrench")) / (rate * scale)


def wrench_from_currents(
    model: "DeviceModel", pose: object, currents: object, *, power_flow: PowerFlow = "motoring", q: object | None = None
) -> np.ndarray:
    """Wrench on the finger produced by motor ``currents`` at ``pose``: w = J⁻ᵀ τ_q, the inverse of
    :func:`motor_currents` for the same ``power_flow``.

    Parameters
    ----------
    model : DeviceModel
        The device.
    pose : array_like, shape (..., 4)
        (x, y, z, θ) [m, m, m, rad].
    currents : array_like, shape (..., 4)
        Motor currents [A].
    power_flow : {"motoring", "backdriving"}
        Gearhead efficiency convention (module docstring).
    q : array_like, shape (..., 4), optional
        Leg angles at ``pose`` [rad] if known (saves an IK).

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        (Fx, Fy, Fz, Mz) [N, N, N, N·m].
    """
    pose, q, J, rate = _setup(model, pose, q, rate=True)
    i = as_vectors(currents, "currents")
    tau_q = i * model.motor.torque_constant * _gear_factor(model, power_flow) * rate
    return np.linalg.solve(np.swapaxes(J, -1, -2), tau_q[..., None])[..., 0]


#: The actuator limits of a force-capability analysis, in the order of :attr:`ForceCapability.limit_names`.
LIMIT_NAMES = (
    "amplifier current limit",
    "motor continuous current",
    "gearhead continuous torque",
    "gearhead intermittent torque",
)
#: The limits that hold in continuous operation; ``combined`` is the tightest of these per leg.
CONTINUOUS = (0, 1, 2)
DIRECTIONS = ("+x", "-x", "+y", "-y", "+z", "-z")


@dataclass(frozen=True)
class ForceCapability:
    """What the device can apply on the finger at one pose, per actuator limit.

    Every array has a first axis over ``limit_names`` (see :data:`LIMIT_NAMES`) plus, last, ``"combined"``: the
    tightest of the continuous limits leg by leg (amplifier current, motor continuous current, gearhead continuous
    torque), i.e. what the device can sustain.

    Attributes
    ----------
    pose : numpy.ndarray, shape (4,)
    limit_names : tuple of str
    leg_torque_limit : numpy.ndarray, shape (n_limits, 4)
        Largest leg torque [N·m] each limit allows.
    isotropic_force : numpy.ndarray, shape (n_limits,)
        Largest force [N] the device can apply in every direction (with Mz = 0): the radius of the largest ball
        inside the feasible force polytope, min_k τ_k / |J[:3, k]|.
    peak_force : numpy.ndarray, shape (n_limits,)
        Largest force [N] in the best direction (farthest vertex of the polytope).
    peak_direction : numpy.ndarray, shape (n_limits, 3)
        Unit vector of that direction.
    directional_force : numpy.ndarray, shape (n_limits, 6)
        Largest force [N] along +x, −x, +y, −y, +z, −z (``DIRECTIONS``), with the other components and Mz zero.
    torque : numpy.ndarray, shape (n_limits, 2)
        Largest torque [N·m] about +z and −z with zero force.
    binding_leg : numpy.ndarray of int, shape (n_limits, 6)
        For each direction, the leg (1-based) whose limit is reached first.
    """

    pose: np.ndarray
    limit_names: tuple[str, ...]
    leg_torque_limit: np.ndarray
    isotropic_force: np.ndarray
    peak_force: np.ndarray
    peak_direction: np.ndarray
    directional_force: np.ndarray
    torque: np.ndarray
    binding_leg: np.ndarray

    def to_dict(self) -> dict:
        """Every limit's capability in the paper's units, JSON-ready.

        Returns
        -------
        dict
            ``pose`` (mm, mm, mm, deg) and, per limit name, forces ``F+x`` … [N] and torques ``Mz+``, ``Mz-``
            [N·mm].
        """
        pose = [float(v * 1e3) for v in self.pose[:3]] + [float(np.degrees(self.pose[3]))]
        return {"pose_mm_deg": pose, **{name: {k: (v * 1e3 if k.startswith("Mz") else v)
                                               for k, v in self.row(name).items()} for name in self.limit_names}}

    def row(self, limit: str) -> dict[str, float]:
        """Capability under one limit.

        Parameters
        ----------
        limit : str
            One of :attr:`limit_names`.

        Returns
        -------
        dict
            Forces ``F+x`` … [N] and torques ``Mz+``, ``Mz-`` [N·m] (SI).
        """
        k = self.limit_names.index(limit)
        d = {f"F{n}": float(self.directional_force[k, j]) for j, n in enumerate(DIRECTIONS)}
        d.update(
            {
                "Mz+": float(self.torque[k, 0]),
                "Mz-": float(self.torque[k, 1]),
                "isotropic": float(self.isotropic_force[k]),
                "peak": float(self.peak_force[k]),
            }
        )
        return d


def leg_torque_limits(model: "DeviceModel", q: np.ndarray, power_flow: PowerFlow = "motoring", *,
                      friction: bool = False) -> np.ndarray:
    """Leg torque limits [N·m], shape (len(LIMIT_NAMES) + 1, ..., 4): each limit, then the combined one."""
    return leg_torque_limits_from_rate(model, motor_angle_rate(model, q), power_flow, friction=friction)


def friction_output_torque(model: "DeviceModel", power_flow: PowerFlow = "motoring") -> float:
    """Dry friction of the motor seen at the gearhead output: it acts on the motor shaft, before the gear, so it
    passes through it like the motor torque, η N τ_c when motoring and N τ_c / η when backdriven.

    Parameters
    ----------
    model : DeviceModel
    power_flow : {"motoring", "backdriving"}
        Direction of power flow through the gearhead (module docstring).

    Returns
    -------
    float
        The friction torque at the gearhead output [N·m].
    """
    return _gear_factor(model, power_flow) * model.motor.coulomb_friction


def leg_torque_limits_from_rate(model: "DeviceModel", rate: np.ndarray, power_flow: PowerFlow = "motoring", *,
                                friction: bool = False) -> np.ndarray:
    """:func:`leg_torque_limits` from the four-bar ratio dψ/dq (..., 4): τ_q,max = τ_ψ,max · |dψ/dq| where the
    output torque limit τ_ψ,max is N η k_t i_max for a current limit and the gearhead's rating for a torque one.
    With ``friction`` the current limits lose (motoring) or gain (backdriving) the dry friction reflected through
    the gear, :func:`friction_output_torque` (module docstring), never below zero."""
    rate = np.abs(rate)
    gear = _gear_factor(model, power_flow) * model.motor.torque_constant
    fr = 0.0
    if friction:
        fr = friction_output_torque(model, power_flow) * (-1.0 if power_flow == "motoring" else 1.0)
    out_limits = np.array(
        [
            max(gear * model.amplifier.current_limit + fr, 0.0),
            max(gear * model.motor.max_continuous_current + fr, 0.0),
            model.gearhead.max_continuous_torque,
            model.gearhead.max_intermittent_torque,
        ]
    )
    per = out_limits.reshape((-1,) + (1,) * rate.ndim) * rate
    combined = np.min(per[list(CONTINUOUS)], axis=0)
    return np.concatenate([per, combined[None]], axis=0)


def force_capability(
    model: "DeviceModel", pose: object, *, power_flow: PowerFlow = "motoring", q: object | None = None,
    friction: bool = False,
) -> ForceCapability:
    """Force and torque capability at one pose, within each actuator limit separately and combined.

    The feasible wrenches are {w : |(Jᵀ w)_k| ≤ τ_k for every leg k}; along a direction u the largest force is
    min_k τ_k / |J[:3, k] · u| (with Mz = 0), about z it is min_k τ_k / |J[3, k]|.

    Parameters
    ----------
    model : DeviceModel
    pose : array_like, shape (4,)
        (x, y, z, θ) [m, rad].
    power_flow : {"motoring", "backdriving"}
        Gearhead efficiency convention (module docstring).
    q : array_like, shape (4,), optional
        Leg angles at ``pose`` [rad], if the caller has them (saves the IK).
    friction : bool
        Take the dry friction the plant applies off (motoring) the current limits: the friction-aware capability.
        Default False: the frictionless figure.

    Returns
    -------
    ForceCapability
        Directional forces [N], torques [N·m], the isotropic force [N] and the binding leg, per actuator limit.
    """
    pose = as_vectors(pose, "pose").reshape(4)
    pose, q, J = _setup(model, pose, q)
    limits = leg_torque_limits(model, q, power_flow, friction=friction)  # (n_limits, 4)
    n = limits.shape[0]
    a = J[:3, :].T  # a[k] = J[:3, k]: leg k's torque per unit force
    directional, torque, iso = np.empty((n, 6)), np.empty((n, 2)), np.empty(n)
    SK.capability_into(np.ascontiguousarray(np.broadcast_to(J, (n, 4, 4))), limits, directional, torque, iso)
    dirs = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)
    with np.errstate(divide="ignore"):
        binding = np.argmin(limits[:, None, :] / np.abs(dirs @ a.T)[None, :, :], axis=-1) + 1
    peak, peak_dir = _farthest_vertex(a, limits)
    return ForceCapability(
        pose=pose,
        limit_names=LIMIT_NAMES + ("combined",),
        leg_torque_limit=limits,
        isotropic_force=iso,
        peak_force=peak,
        peak_direction=peak_dir,
        directional_force=directional,
        torque=torque,
        binding_leg=binding,
    )


_TRIPLES = np.array(list(itertools.combinations(range(4), 3)))  # (4, 3): which legs' limits meet at a vertex
_SIGNS = np.array(list(itertools.product((1.0, -1.0), repeat=3)))  # (8, 3)


def _farthest_vertex(a: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Farthest vertex from the origin of {F ∈ R³ : |a_k · F| ≤ τ_k, k = 1..4}, for each row of τ (n, 4).

    Every vertex lies where three slab faces meet: the 4 × 8 candidates a_i·F = ±τ_i (i in a triple) are solved
    in one batched call and kept if they satisfy the fourth slab too.
    """
    M = a[_TRIPLES]  # (4, 3, 3)
    det = np.linalg.det(M)
    usable = np.abs(det) > 1e-12 * np.prod(np.linalg.norm(M, axis=2), axis=1)
    M = M[usable]
    rhs = _SIGNS[None, None, :, :] * tau[:, _TRIPLES[usable]][:, :, None, :]  # (n, t, 8, 3)
    F = np.linalg.solve(M[None, :, None, :, :], rhs[..., None])[..., 0]  # (n, t, 8, 3)
    feasible = np.all(np.abs(F @ a.T) <= tau[:, None, None, :] * (1 + 1e-9), axis=-1)
    norm = np.where(feasible, np.linalg.norm(F, axis=-1), -1.0).reshape(tau.shape[0], -1)
    best = np.argmax(norm, axis=1)
    peak = np.maximum(norm[np.arange(tau.shape[0]), best], 0.0)
    Fb = F.reshape(tau.shape[0], -1, 3)[np.arange(tau.shape[0]), best]
    with np.errstate(invalid="ignore", divide="ignore"):
        direction = np.where(peak[:, None] > 0, Fb / peak[:, None], 0.0)
    return peak, direction
