"""Device API: one interface for the simulated device and (later) the real hardware.

In the spirit of CHAI3D's generic haptic device and the Force Dimension SDK: ``open`` → ``home`` → ``enable`` →
loop (``read`` the pose, ``command_pose`` / ``command_wrench``) → ``disable`` → ``close``, usable as a context
manager that always ends with zero current. A :class:`Specifications` object is computed from the model, not typed
in.

Backends implement :class:`Backend`: write four motor currents, read four encoder counts, a watchdog that zeroes
the outputs when the program stops feeding it. :class:`SimulatedBackend` drives :class:`plant.SimulatedPlant`;
the Sensoray 826 and trakSTAR drivers are still to come (issue 6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from .control import PID, PoseCommander, TaskBox
from .errors import OrigamiHapticsError
from .kinematics import FKTracker
from .plant import SimulatedPlant
from .statics import force_capability
from .transmission import leg_angles

if TYPE_CHECKING:
    from .model import DeviceModel

__all__ = ["Backend", "SimulatedBackend", "Specifications", "Device", "DeviceStateError", "specifications"]


class DeviceStateError(OrigamiHapticsError, RuntimeError):
    """A call in the wrong state (e.g. a command before ``enable``)."""


class Backend(Protocol):
    """What the device needs from hardware: currents out, encoder counts in, a watchdog, a safe stop."""

    def open(self) -> None: ...
    def close(self) -> None: ...
    def write_currents(self, currents: np.ndarray) -> None: ...
    def read_counts(self) -> np.ndarray: ...
    def feed_watchdog(self) -> None: ...
    def tick(self) -> None: ...


class SimulatedBackend:
    """The simulated device as a backend: currents go to the plant, counts come from its encoders.

    ``tick()`` advances the plant by one control period with the last currents written (hardware advances by
    itself; the simulation advances when the loop says a period has passed). The watchdog zeroes the currents if
    it is not fed within ``watchdog_ticks`` ticks.
    """

    def __init__(self, model: "DeviceModel", *, start_pose: object | None = None, fingerpad_rest: object | None = None,
                 watchdog_ticks: int = 20) -> None:
        self.model = model
        self._start = start_pose
        self._pad = fingerpad_rest
        self.watchdog_ticks = watchdog_ticks
        self.plant: SimulatedPlant | None = None
        self._cur = np.zeros(4)
        self._since_feed = 0
        self.watchdog_trips = 0
        self.log: list[tuple[str, tuple]] = []  # calls, for tests and diagnostics

    def open(self) -> None:
        self.plant = SimulatedPlant(self.model, self._start, fingerpad_rest=self._pad)
        self._cur[:] = 0.0
        self.log.append(("open", ()))

    def close(self) -> None:
        self._cur[:] = 0.0
        self.log.append(("close", ()))
        self.plant = None

    def write_currents(self, currents: np.ndarray) -> None:
        c = np.asarray(currents, dtype=float)
        if c.shape != (4,):
            raise ValueError(f"four currents expected, got shape {c.shape}")
        self._cur[:] = np.where(np.isfinite(c), c, 0.0)
        self.log.append(("write_currents", tuple(self._cur)))

    def read_counts(self) -> np.ndarray:
        if self.plant is None:
            raise DeviceStateError("backend is not open")
        return self.plant.encoder_counts()

    def feed_watchdog(self) -> None:
        self._since_feed = 0

    def tick(self) -> None:
        if self.plant is None:
            raise DeviceStateError("backend is not open")
        self._since_feed += 1
        if self._since_feed > self.watchdog_ticks and np.any(self._cur != 0):
            self._cur[:] = 0.0  # what the 826's watchdog does to the DACs
            self.watchdog_trips += 1
        self.plant.step(self._cur)

    @property
    def currents(self) -> np.ndarray:
        return self._cur.copy()


@dataclass(frozen=True)
class Specifications:
    """What the device can do, computed from the model at its neutral pose.

    Attributes
    ----------
    max_normal_force, max_shear_force : float [N]
        Largest +z force, and the smaller of the largest ±x, ±y forces (combined continuous limits).
    max_torque : float [N·m]
    workspace_low, workspace_high : tuple [m, rad]
        The task box that commands are projected into.
    max_stable_stiffness : float [N/m]
        An upper estimate of the virtual-wall stiffness the loop can render passively: the sampled-data bound
        K ≤ 2 b / T (Colgate & Schenkel 1997) with b the damping the PID's derivative gain gives at the tactor
        along z and T the loop period. It ignores the current limit, which bounds real walls far lower.
    loop_rate : float [Hz]
    """

    max_normal_force: float
    max_shear_force: float
    max_torque: float
    workspace_low: tuple
    workspace_high: tuple
    max_stable_stiffness: float
    loop_rate: float


def specifications(model: "DeviceModel", box: TaskBox | None = None) -> Specifications:
    """:class:`Specifications` for ``model`` (see there for how each is computed)."""
    from .kinematics import jacobian_motor

    neutral = np.array(model.limits.neutral_pose)
    cap = force_capability(model, neutral).row("combined")
    box = box or PoseCommander(model).box
    # derivative gain Kd on each motor angle acts on the tactor as damping Jψ⁻ᵀ Kd Jψ⁻¹; along z:
    Jpsi = jacobian_motor(model, neutral)
    Jinv = np.linalg.inv(Jpsi)
    b_z = float((Jinv.T @ (model.controller.kd * np.eye(4)) @ Jinv)[2, 2])
    T = 1.0 / model.controller.rate
    return Specifications(
        max_normal_force=cap["F+z"],
        max_shear_force=min(cap["F+x"], cap["F-x"], cap["F+y"], cap["F-y"]),
        max_torque=min(cap["Mz+"], cap["Mz-"]),
        workspace_low=tuple(box.low),
        workspace_high=tuple(box.high),
        max_stable_stiffness=2 * b_z / T,
        loop_rate=model.controller.rate,
    )


class Device:
    """The haptic device: lifecycle, pose from encoders through FK, pose and wrench commands through the PID.

    Examples
    --------
    >>> import origami_haptics as oh
    >>> from origami_haptics.hardware import Device, SimulatedBackend
    >>> m = oh.default_model()
    >>> with Device(m, SimulatedBackend(m)) as dev:
    ...     dev.home()
    ...     dev.enable()
    ...     for _ in range(100):
    ...         dev.command_pose(m.limits.neutral_pose)
    ...         pose = dev.step()
    """

    def __init__(self, model: "DeviceModel", backend: Backend, *, box: TaskBox | None = None) -> None:
        self.model = model
        self.backend = backend
        self.commander = PoseCommander(model, box)
        self.pid = PID(model)
        self.state = "closed"
        self._zero_counts: np.ndarray | None = None
        self._zero_angle = None
        self._target = None
        self._ff = np.zeros(4)
        self._tracker: FKTracker | None = None
        self.pose = np.array(model.limits.home_pose)
        self.specifications = specifications(model, self.commander.box)

    # -- lifecycle ---------------------------------------------------------------------------------------------

    def open(self) -> "Device":
        self.backend.open()
        self.backend.write_currents(np.zeros(4))  # zero current first, always
        self.state = "open"
        return self

    def home(self, pose: object | None = None) -> None:
        """Set the encoder zero: the device is at ``pose`` (default: the model's home pose, its hard stop / fixture).

        From here on the pose reported comes from the encoders through the four-bar and FK.
        """
        if self.state not in ("open", "homed"):
            raise DeviceStateError(f"home() needs an open device, it is {self.state}")
        from .kinematics import ik
        from .transmission import motor_angles

        p = np.array(self.model.limits.home_pose if pose is None else pose, dtype=float)
        self._zero_counts = self.backend.read_counts().copy()
        self._zero_angle = motor_angles(self.model, ik(self.model, p))
        self._tracker = FKTracker(self.model, p)
        self.pose = p
        self._target = self._zero_angle.copy()
        self.state = "homed"

    def enable(self) -> None:
        if self.state != "homed":
            raise DeviceStateError(f"enable() needs a homed device, it is {self.state}")
        self.pid.reset()
        self.state = "enabled"

    def disable(self) -> None:
        self.backend.write_currents(np.zeros(4))
        if self.state == "enabled":
            self.state = "homed"

    def close(self) -> None:
        try:
            self.backend.write_currents(np.zeros(4))
        finally:
            self.backend.close()
            self.state = "closed"

    def __enter__(self) -> "Device":
        return self.open()

    def __exit__(self, *exc) -> None:  # noqa: ANN002
        self.disable()
        self.close()

    # -- loop --------------------------------------------------------------------------------------------------

    def motor_angles_measured(self) -> np.ndarray:
        """Gearhead output angles [rad] from the encoders (since the homing zero)."""
        if self._zero_counts is None:
            raise DeviceStateError("the device is not homed")
        n = self.model.gearhead.ratio
        cpt = self.model.encoder.counts_per_turn
        counts = self.backend.read_counts() - self._zero_counts
        return self._zero_angle + counts * 2 * math.pi / (cpt * n)

    def read_pose(self) -> np.ndarray:
        """Tactor pose [m, rad] from the encoders: four-bar inverse, then FK tracked from the last pose."""
        psi = self.motor_angles_measured()
        q = leg_angles(self.model, psi)
        self.pose = self._tracker.update(q)
        return self.pose.copy()

    def command_pose(self, pose: object) -> None:
        """Pose target [m, rad]; projected onto the allowed set in task space."""
        if self.state != "enabled":
            raise DeviceStateError(f"commands need an enabled device, it is {self.state}")
        self._target = self.commander.motor_targets(pose)
        self._ff = np.zeros(4)

    def command_wrench(self, wrench: object, *, feedforward: bool = False) -> None:
        """Wrench on the finger [N, N, N, N·m], clipped to the specifications, through the skin model."""
        if self.state != "enabled":
            raise DeviceStateError(f"commands need an enabled device, it is {self.state}")
        s = self.specifications
        lim = np.array([s.max_shear_force, s.max_shear_force, s.max_normal_force, s.max_torque])
        w = np.clip(np.asarray(wrench, dtype=float), -lim, lim)
        target = self.commander.pose_for_wrench(w)
        self._target = self.commander.motor_targets(target)
        self._ff = self.commander.feedforward_current(self.commander.project(target), w) if feedforward else np.zeros(4)

    def step(self) -> np.ndarray:
        """One control tick: PID on the encoder angles → currents → backend; returns the measured pose."""
        meas = self.motor_angles_measured()
        if self.state == "enabled":
            cur = self.pid.update(self._target, meas, self._ff)
        else:
            cur = np.zeros(4)
        self.backend.write_currents(cur)
        self.backend.feed_watchdog()
        self.backend.tick()
        return self.read_pose()
