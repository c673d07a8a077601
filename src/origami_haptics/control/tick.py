"""The types of the haptic pipeline's contract (:mod:`origami_haptics.control.haptic` re-exports them): the backend
protocol, the lifecycle states, the per-tick record, and the one clip rule."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from enum import Enum
from typing import TYPE_CHECKING, Protocol

import numpy as np
from origami_haptics.errors import InputError

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["Backend", "TickRecord", "PipelineState", "wrench_limits", "holding_torques", "CONTACT_FREE", "CONTACT_STICK", "CONTACT_SLIP"]

CONTACT_FREE, CONTACT_STICK, CONTACT_SLIP = 0, 1, 2


class Backend(Protocol):
    """What the pipeline writes to and reads from (``sim.SimulatedBackend``, ``device.s826.S826Backend``).

    ``read_counts`` gives the four encoder counts (int64); ``write_currents`` takes four currents [A] and the backend
    applies them (quantised by its DAC); ``currents`` are the ones applied. ``feed_watchdog`` kicks the hardware
    watchdog, ``arm`` arms it (after homing), ``tick`` lets the backend advance one period (the simulation) or checks
    the hardware's status. ``fault`` is None or a description of a fault the backend detected.

    Parameters
    ----------
    *args, **kwargs
        A protocol is not instantiated; each backend documents its own constructor.
    """

    name: str
    identity: str
    fault: str | None

    def open(self) -> None:
        """Open the hardware (or the simulation) with zero current."""
        ...

    def arm(self) -> None:
        """Arm the watchdog (after homing)."""
        ...

    def enable(self) -> None:
        """Check the watchdog before the pipeline starts commanding."""
        ...

    def close(self) -> None:
        """Zero current and release the hardware."""
        ...

    def write_currents(self, currents: np.ndarray) -> None:
        """Apply four motor currents (quantised by the DAC).

        Parameters
        ----------
        currents : numpy.ndarray, shape (4,)
            Motor currents [A].
        """
        ...

    def read_counts(self) -> np.ndarray:
        """The four encoder counts.

        Returns
        -------
        numpy.ndarray, shape (4,), int64
            Encoder counts (dimensionless).
        """
        ...

    def feed_watchdog(self) -> None:
        """Kick the hardware watchdog."""
        ...

    def tick(self) -> None:
        """Advance one period (the simulation) or check the hardware's status."""
        ...

    @property
    def currents(self) -> np.ndarray:
        """The four currents applied [A]."""
        ...
        ...


class PipelineState(str, Enum):
    """Lifecycle: closed → open → homed (watchdog armed) → enabled; a safety trip or :meth:`stop` → homed."""

    CLOSED = "closed"
    OPEN = "open"
    HOMED = "homed"
    ENABLED = "enabled"


@dataclass(frozen=True)
class TickRecord:
    """One tick, SI units, all arrays copies (safe to hand to another thread); see the contract in the module doc.

    Attributes
    ----------
    t : float
        Pipeline time [s].
    finger, proxy : numpy.ndarray, shape (n_fingers, 3)
        World-frame finger centres and their god-object proxies [m] (NaN: not in the world; (0, 3) with no world).
    wrench_desired, wrench_command : numpy.ndarray, shape (4,)
        Rendered wrench on the finger and the one commanded after the clip and heartbeat gain (Fx, Fy, Fz [N],
        Mz [N·m]), device frame.
    pose_target, pose_measured : numpy.ndarray, shape (4,)
        Rate-limited pose target and pose from the encoders (x, y, z [m], θ [rad]).
    wrench_achieved : numpy.ndarray, shape (4,)
        Skin-model estimate of the wrench on the finger from the measured pose [N, N, N, N·m]: the pad's spring
        k (pose − neutral) (torsion k_θ) while the tactor is above its neutral height (pressed into the pad), and zero
        at or below it (the pad only pushes, and holds no shear or torsion without a normal load; Fingerpad's
        skin.unilateral). So a device in its homing fixture, or retracted at the home pose, reads zero, not the
        −15 N a two-sided spring would give 10 mm below neutral.
    currents : numpy.ndarray, shape (4,)
        Currents the backend applied [A].
    contact : numpy.ndarray, shape (n_fingers,), int
        ``CONTACT_FREE``, ``CONTACT_STICK`` or ``CONTACT_SLIP`` per finger.
    bodies : numpy.ndarray, shape (n_bodies, 7)
        Dynamic body poses (x, y, z [m], qw, qx, qy, qz).
    fault : str or None
        The latched fault, if any.
    torsion_slip : numpy.ndarray, shape (n_fingers,), bool
        Whether each finger's torsional proxy slips (the shear state is in ``contact``).
    finger_wrench : numpy.ndarray, shape (n_fingers, 6)
        Wrench ON each finger, world frame: force [N], torque [N·m] (about the contact normal, as a vector).
    """

    t: float
    finger: np.ndarray
    proxy: np.ndarray
    wrench_desired: np.ndarray
    wrench_command: np.ndarray
    pose_target: np.ndarray
    pose_measured: np.ndarray
    wrench_achieved: np.ndarray
    currents: np.ndarray
    contact: np.ndarray
    bodies: np.ndarray
    fault: str | None
    torsion_slip: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    finger_wrench: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))

    @classmethod
    def of(cls, *values: object) -> "TickRecord":
        """The record of ``values`` in the order of the fields: the same object as ``TickRecord(*values)``, made
        without the frozen dataclass's one ``object.__setattr__`` per field (the pipeline makes one every tick).

        Parameters
        ----------
        *values : object
            One value per field, all fourteen, in the order of the class's attributes.

        Returns
        -------
        TickRecord
            The record (frozen as any other).
        """
        if len(values) != len(_TICK_FIELDS):
            raise InputError(f"a TickRecord has {len(_TICK_FIELDS)} fields, got {len(values)} values")
        rec = object.__new__(cls)
        rec.__dict__.update(zip(_TICK_FIELDS, values))
        return rec

    def to_dict(self) -> dict:
        """Plain lists and numbers (for JSON).

        Returns
        -------
        dict
            Field name → list, float or str (units as the attributes).
        """
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()}


_TICK_FIELDS = tuple(f.name for f in fields(TickRecord))


def wrench_limits(model: "DeviceModel") -> np.ndarray:
    """The one clip rule, first half: largest |Fx|, |Fy|, |Fz|, |Mz| [N, N·m] the device can apply at its neutral pose
    (combined continuous limits less the motors' own dry friction, each component alone, the smaller of the two
    directions), from the model's friction-aware force capability: the measured device's figures (paper Table II:
    +z 1.39 N) are of this kind, and a command the motors cannot hold against their friction saturates the PID.

    Parameters
    ----------
    model : DeviceModel
        The device model.

    Returns
    -------
    numpy.ndarray, shape (4,)
        Limits of |Fx|, |Fy|, |Fz| [N] and |Mz| [N·m].
    """
    from origami_haptics.mechanism.statics import force_capability

    cap = force_capability(model, np.array(model.limits.neutral_pose), friction=True).row("combined")
    return np.array([min(cap["F+x"], cap["F-x"]), min(cap["F+y"], cap["F-y"]), min(cap["F+z"], cap["F-z"]),
                     min(cap["Mz+"], cap["Mz-"])])



def holding_torques(model: "DeviceModel") -> tuple[np.ndarray, np.ndarray]:
    """The second half of the clip rule: the linear map from a wrench to the leg torques that hold it at the neutral
    pose (τ = Jᵀ w, virtual work) and the legs' combined continuous torque limits there.

    The per-component limits of :func:`wrench_limits` are the axis intercepts of the capability polytope
    {w : |(Jᵀ w)_k| ≤ τ_k}; a wrench inside every intercept can still be outside it (1.5 N of normal force takes
    90 % of every motor's current on the paper's device, so little torsion is left). The pipeline scales such a
    wrench back onto the polytope along its own direction.

    Parameters
    ----------
    model : DeviceModel
        The device model.

    Returns
    -------
    JT : numpy.ndarray, shape (4, 4)
        Leg torques [N·m] per unit wrench component (N, N, N, N·m) at the neutral pose.
    tau_max : numpy.ndarray, shape (4,)
        Combined continuous leg-torque limits [N·m] at the neutral pose.
    """
    from origami_haptics.mechanism.statics import force_capability, joint_torques

    n = np.array(model.limits.neutral_pose)
    JT = np.stack([joint_torques(model, n, e) for e in np.eye(4)], axis=1)
    return np.ascontiguousarray(JT), force_capability(model, n, friction=True).leg_torque_limit[-1].copy()


def _gains(model: "DeviceModel", rate: float):  # noqa: ANN202
    from origami_haptics.control.pid import PIDGains

    return PIDGains.from_model(model, rate=rate)


def _as_world(world: object):  # noqa: ANN202
    """A haptics World for a Scene (its objects grounded), the World itself, or None."""
    if world is None:
        return None
    from origami_haptics.haptics.bodies import World
    from origami_haptics.haptics.rendering import Scene

    if isinstance(world, World):
        return world
    if isinstance(world, Scene):
        return World(world.objects)
    raise InputError(f"world must be a haptics Scene or bodies.World (or None), got {type(world).__name__}")
