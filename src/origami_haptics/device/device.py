"""Device API: one interface for the simulated device and (later) the real hardware.

In the spirit of CHAI3D's generic haptic device and the Force Dimension SDK: ``open`` → ``home`` → ``enable`` →
loop (``read`` the pose, ``command_pose`` / ``command_wrench``) → ``disable`` → ``close``, usable as a context
manager that always ends with zero current. A :class:`Specifications` object is computed from the model, not typed
in.

Backends implement :class:`Backend`: write four motor currents, read four encoder counts, a watchdog that zeroes
the outputs when the program stops feeding it. :class:`SimulatedBackend` drives :class:`plant.SimulatedPlant`;
:class:`s826.S826Backend` drives the real device through a Sensoray 826 board; finger trackers (trakSTAR, replay of
a recorded file) are in :mod:`trackers`, homing and calibration files in :mod:`calibration`.

Soft start: for ``soft_start`` seconds after :meth:`Device.enable` the currents are scaled by a ramp from 0 to 1,
so whatever the first command is (a wall the finger already presses, a pose far from the present one), the force
comes in over that time instead of as a step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from origami_haptics.mechanism.compiled import compiled
from origami_haptics.device.calibration import Calibration, HomingError, model_fingerprint
from origami_haptics._util.checks import as_vectors
from origami_haptics.control.pid import PID
from origami_haptics.control.pipeline import PoseCommander, TaskBox
from origami_haptics.mechanism import _kernels as K
from origami_haptics.errors import DeviceStateError, OrigamiHapticsError, TransmissionError  # noqa: F401
from origami_haptics.mechanism.kinematics import FKTracker
from origami_haptics.sim.plant import SimulatedPlant
from origami_haptics.mechanism.statics import force_capability

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

_ZERO4 = np.zeros(4)
_ZERO4.flags.writeable = False  # shared: no feed-forward

__all__ = ["Backend", "SimulatedBackend", "Specifications", "Device", "DeviceStateError", "specifications",
           "make_backend"]


class Backend(Protocol):
    """What the device needs from hardware: currents out, encoder counts in, a watchdog, a safe stop.

    ``fault`` is None or a description of a hardware fault the backend detected (a quadrature error, a watchdog
    that tripped); the safety supervisor stops on it. ``identity`` describes the hardware for logs.
    """

    name: str
    identity: str
    fault: str | None

    def open(self) -> None: ...
    def enable(self) -> None: ...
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

    Parameters
    ----------
    start_pose : array_like, optional
        Where the device is at power-up [m, rad] (default: the home pose).
    power_up_counts : array_like of int, optional
        What the counters read there (default 0): incremental encoders start from an arbitrary value, which is
        why the device must be homed.
    fingerpad_rest : array_like, optional
        Pose at which the finger's pad is unloaded [m, rad]; the finger goes in at :meth:`enable` (homing is
        done with an empty device) and stays until :meth:`close`.
    """

    name = "sim"

    def __init__(self, model: "DeviceModel", *, start_pose: object | None = None, fingerpad_rest: object | None = None,
                 watchdog_ticks: int = 20, power_up_counts: object | None = None) -> None:
        self.model = model
        self._start = start_pose
        self._pad = fingerpad_rest
        self.watchdog_ticks = watchdog_ticks
        self.plant: SimulatedPlant | None = None
        self._cur = np.zeros(4)
        self._offset = np.zeros(4, dtype=np.int64) if power_up_counts is None else np.asarray(power_up_counts, dtype=np.int64)
        if self._offset.shape != (4,):
            raise ValueError(f"power_up_counts must be four integers, got {power_up_counts!r}")
        self._since_feed = 0
        self.watchdog_trips = 0
        self.fault: str | None = None
        self.identity = f"simulated device ({model.name})"
        self.log: list[tuple[str, tuple]] = []  # calls, for tests and diagnostics

    def open(self) -> None:
        self.plant = SimulatedPlant(self.model, self._start, fingerpad_rest=self._pad)
        if self._pad is not None:
            self.plant.set_fingerpad(False)  # no finger in the device while it is homed
        self._cur[:] = 0.0
        self.fault = None
        self.log.append(("open", ()))

    def enable(self) -> None:
        if self.plant is None:
            raise DeviceStateError("backend is not open")
        if self._pad is not None:
            self.plant.set_fingerpad(True)
        self._since_feed = 0
        self.log.append(("enable", ()))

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
        return self.plant.encoder_counts() + self._offset

    def feed_watchdog(self) -> None:
        self._since_feed = 0

    def tick(self) -> None:
        if self.plant is None:
            raise DeviceStateError("backend is not open")
        self._since_feed += 1
        if self._since_feed > self.watchdog_ticks and np.any(self._cur != 0):
            self._cur[:] = 0.0  # what the 826's watchdog does to the DACs
            self.watchdog_trips += 1
        if not self.plant.step(self._cur):
            self.fault = "the simulated mechanism left the set where it can be assembled"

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
    from origami_haptics.mechanism.kinematics import jacobian_motor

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
    >>> from origami_haptics.device.device import Device, SimulatedBackend
    >>> m = oh.default_model()
    >>> with Device(m, SimulatedBackend(m)) as dev:
    ...     dev.home()
    ...     dev.enable()
    ...     for _ in range(100):
    ...         dev.command_pose(m.limits.neutral_pose)
    ...         pose = dev.step()
    """

    def __init__(self, model: "DeviceModel", backend: Backend, *, box: TaskBox | None = None,
                 calibration: Calibration | None = None, soft_start: float = 0.5) -> None:
        if not (math.isfinite(soft_start) and soft_start >= 0):
            raise ValueError(f"soft_start must be a finite number ≥ 0 s, got {soft_start!r}")
        if calibration is not None and calibration.model_fingerprint != model_fingerprint(model):
            from origami_haptics.device.calibration import CalibrationError

            raise CalibrationError(
                f"the calibration of device {calibration.device_id!r} was made with another model "
                f"({calibration.model_fingerprint}, this model {model_fingerprint(model)})")
        self.model = model
        self.backend = backend
        self.calibration = calibration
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
        sp = self.specifications
        self._wrench_limit = np.array([sp.max_shear_force, sp.max_shear_force, sp.max_normal_force, sp.max_torque])
        self.soft_start_ticks = int(round(soft_start * model.controller.rate))
        self._enabled_ticks = 0
        self._rad_per_count = 2 * math.pi / (model.encoder.counts_per_turn * model.gearhead.ratio)

        self._fbp = compiled(model).fourbar
        self._psi, self._q, self._pose_buf = np.empty(4), np.empty(4), np.empty(4)
        self.last_angles = np.full(4, np.nan)  # motor angles [rad] read at the last step

    # -- lifecycle ---------------------------------------------------------------------------------------------

    def open(self) -> "Device":
        self.backend.open()
        self.backend.write_currents(np.zeros(4))  # zero current first, always
        self.state = "open"
        return self

    def home(self, pose: object | None = None, *, settle: float = 0.1, tolerance: int = 2) -> None:
        """Set the encoder zero with the device held in the homing fixture (:mod:`calibration` describes it).

        Parameters
        ----------
        pose : array_like, optional
            The fixture pose [m, rad]; default the calibration's fixture pose, else the model's home pose.
        settle : float
            Seconds over which the counts are read, with zero current, to check that the device is at rest.
        tolerance : int
            Largest change of any count over ``settle`` that still counts as at rest.

        Raises
        ------
        HomingError
            A count moved by more than ``tolerance``: the device is not seated in the fixture.

        From here on the pose reported comes from the encoders through the four-bar and FK.
        """
        if self.state not in ("open", "homed"):
            raise DeviceStateError(f"home() needs an open device, it is {self.state}")
        from origami_haptics.mechanism.kinematics import ik
        from origami_haptics.mechanism.fourbar import motor_angles

        cal = self.calibration
        if pose is None:
            pose = cal.fixture_pose if cal is not None else self.model.limits.home_pose
        p = np.array(pose, dtype=float)
        q = ik(self.model, p) + (np.array(cal.leg_offsets) if cal is not None else 0.0)
        n = max(1, int(round(settle * self.model.controller.rate)))
        lo = hi = None
        for _ in range(n):
            self.backend.write_currents(np.zeros(4))
            self.backend.feed_watchdog()
            self.backend.tick()
            c = self.backend.read_counts().copy()
            lo = c if lo is None else np.minimum(lo, c)
            hi = c if hi is None else np.maximum(hi, c)
        spread = hi - lo
        if np.any(spread > tolerance):
            leg = int(np.argmax(spread))
            raise HomingError(
                f"the device moved while homing: leg {leg + 1}'s encoder changed by {int(spread[leg])} counts in "
                f"{settle:g} s (tolerance {tolerance}); seat the tactor in the homing fixture and let go")
        self._zero_counts = c.astype(np.float64)
        self._zero_angle = motor_angles(self.model, q)
        self._tracker = FKTracker(self.model, p)
        self.pose = p
        self._target = self._zero_angle.copy()
        self.state = "homed"

    def enable(self) -> None:
        """Start commanding; the forces ramp in over the soft-start time."""
        if self.state != "homed":
            raise DeviceStateError(f"enable() needs a homed device, it is {self.state}")
        self.backend.enable()
        self.pid.reset()
        self._enabled_ticks = 0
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
        counts = self.backend.read_counts() - self._zero_counts
        return self._zero_angle + counts * self._rad_per_count

    def read_pose(self) -> np.ndarray:
        """Tactor pose [m, rad] from the encoders: four-bar inverse, then FK tracked from the last pose."""
        if self._zero_counts is None:
            raise DeviceStateError("the device is not homed")
        return self._pose_from(self.backend.read_counts())

    def _pose_from(self, counts: np.ndarray) -> np.ndarray:
        # one fused kernel (counts → ψ → q → Newton from the last pose); the polynomial FK if Newton fails
        r = K.counts_to_pose(compiled(self.model).geometry, self._fbp, self._zero_angle, self._zero_counts,
                             self._rad_per_count, counts, self.pose, self._psi, self._q, self._pose_buf)
        if r < 0:
            raise TransmissionError(f"the encoders read motor angles {np.degrees(self._psi).round(2)}° at which a "
                                    "four-bar cannot be assembled (encoder fault or wrong calibration)")
        if r == 1:
            self.pose = self._pose_buf.copy()
        else:  # Newton failed: the tracker's fallback (polynomial FK nearest the last good pose)
            self._tracker.pose = self.pose
            self.pose = self._tracker.update(self._q)
        self.last_angles = self._psi.copy()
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
        lim = self._wrench_limit
        w = np.minimum(np.maximum(as_vectors(wrench, "wrench").reshape(4), -lim), lim)
        target = self.commander.pose_for_wrench(w)
        self._target = self.commander.motor_targets(target)
        self._ff = self.commander.feedforward_current(self.commander.project(target), w) if feedforward else _ZERO4

    def step(self) -> np.ndarray:
        """One control tick: read the encoders once (pose through FK, and the PID's measurement), PID → currents
        → backend, feed the watchdog, let the backend advance; returns the pose read at the start of the tick."""
        if self._zero_counts is None:
            raise DeviceStateError("the device is not homed")
        pose = self._pose_from(self.backend.read_counts())
        if self.state == "enabled":
            cur = self.pid.update(self._target, self.last_angles, self._ff)
            if self._enabled_ticks < self.soft_start_ticks:  # soft start: currents ramp 0 → 1
                self._enabled_ticks += 1
                cur = cur * (self._enabled_ticks / self.soft_start_ticks)
        else:
            cur = np.zeros(4)
        self.backend.write_currents(cur)
        self.backend.feed_watchdog()
        self.backend.tick()
        return pose


def make_backend(name: str, model: "DeviceModel", *, calibration: Calibration | None = None, **kw: object) -> Backend:
    """The backend called ``name`` ("sim" or "s826") for ``model``; the 826 takes its wiring signs and DAC trims
    from ``calibration``. Extra keywords go to the backend's constructor."""
    if name == "sim":
        return SimulatedBackend(model, **kw)
    if name == "s826":
        from origami_haptics.device.s826 import S826Backend

        if calibration is not None:
            kw.setdefault("current_signs", calibration.current_signs)
            kw.setdefault("encoder_signs", calibration.encoder_signs)
            kw.setdefault("dac_offsets", calibration.dac_offsets)
        return S826Backend(model, **kw)
    raise ValueError(f"unknown backend {name!r}: choose 'sim' (the simulated device) or 's826' (Sensoray 826)")
