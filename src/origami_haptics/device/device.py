"""Device API: one interface for the simulated device and (later) the real hardware.

In the spirit of CHAI3D's generic haptic device and the Force Dimension SDK: ``open`` → ``home`` → ``enable`` →
loop (``read`` the pose, ``command_pose`` / ``command_wrench``) → ``disable`` → ``close``, usable as a context
manager that always ends with zero current. A :class:`Specifications` object is computed from the model, not typed
in.

Backends implement :class:`Backend`: write four motor currents, read four encoder counts, a watchdog that zeroes
the outputs when the program stops feeding it (the protocol is :class:`control.haptic.Backend`).
:class:`sim.backend.SimulatedBackend` drives :class:`sim.plant.SimulatedPlant`;
:class:`s826.S826Backend` drives the real device through a Sensoray 826 board; finger trackers (trakSTAR, replay of
a recorded file) are in :mod:`trackers`, homing and calibration files in :mod:`calibration`.

Soft start: for ``soft_start`` seconds after :meth:`Device.enable` the currents are scaled by a ramp from 0 to 1,
so whatever the first command is (a wall the finger already presses, a pose far from the present one), the force
comes in over that time instead of as a step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics.control.haptic import Backend, HapticPipeline
from origami_haptics.control.pipeline import PoseCommander, TaskBox
from origami_haptics.device.calibration import Calibration, model_fingerprint
from origami_haptics.errors import DeviceStateError, InputError
from origami_haptics.mechanism.statics import force_capability
from origami_haptics.sim.backend import SimulatedBackend

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["Backend", "SimulatedBackend", "Specifications", "Device", "DeviceStateError", "specifications",
           "make_backend"]


@dataclass(frozen=True)
class Specifications:
    """What the device can do, computed from the model at its neutral pose.

    Attributes
    ----------
    max_normal_force, max_shear_force : float [N]
        Largest +z force, and the smaller of the largest ±x, ±y forces (combined continuous limits less the motors'
        dry friction: the most the pipeline commands, :func:`control.tick.wrench_limits`).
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
    """:class:`Specifications` for ``model`` (see there for how each is computed).

    Parameters
    ----------
    model : DeviceModel
        The device model.
    box : TaskBox, optional
        The task box reported as workspace (default: :class:`PoseCommander`'s).

    Returns
    -------
    Specifications
        Forces [N], torque [N·m], workspace [m, rad], stiffness [N/m], loop rate [Hz].
    """
    from origami_haptics.mechanism.kinematics import jacobian_motor

    neutral = np.array(model.limits.neutral_pose)
    cap = force_capability(model, neutral, friction=True).row("combined")  # what the clip rule lets through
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


class Device(HapticPipeline):
    """The haptic device without a rendered world: lifecycle, pose from the encoders, pose and wrench commands.

    A :class:`control.haptic.HapticPipeline` with ``world=None`` (one owner of the tick for every user), the
    calibration's fixture pose and leg offsets for homing, and the old one-call :meth:`step` that returns the pose.

    Examples
    --------
    >>> import origami_haptics as oh
    >>> from origami_haptics.device.device import Device
    >>> from origami_haptics.sim.backend import SimulatedBackend
    >>> m = oh.default_model()
    >>> with Device(m, SimulatedBackend(m)) as dev:
    ...     dev.home()
    ...     dev.enable()
    ...     for _ in range(100):
    ...         dev.command_pose(m.limits.neutral_pose)
    ...         pose = dev.step()

    Parameters
    ----------
    model : DeviceModel
        The device model.
    backend : Backend
        E.g. :class:`SimulatedBackend` or ``s826.S826Backend`` (:func:`make_backend`).
    box : TaskBox, optional
        Allowed set (default: the paper's software box about the neutral pose).
    calibration : Calibration, optional
        Fixture pose and leg offsets for homing; must have been made with ``model``.
    soft_start : float
        Ramp-in time of the currents after :meth:`enable` [s].
    **kw : object
        Other keywords of :class:`control.haptic.HapticPipeline` (``world`` too, default None).
    """

    def __init__(self, model: "DeviceModel", backend: Backend, *, box: TaskBox | None = None,
                 calibration: Calibration | None = None, soft_start: float = 0.5, **kw: object) -> None:
        if not (isinstance(soft_start, (int, float)) and math.isfinite(soft_start) and soft_start >= 0):
            raise InputError(f"soft_start must be a finite number ≥ 0 s, got {soft_start!r}")
        if calibration is not None and calibration.model_fingerprint != model_fingerprint(model):
            from origami_haptics.device.calibration import CalibrationError

            raise CalibrationError(
                f"the calibration of device {calibration.device_id!r} was made with another model "
                f"({calibration.model_fingerprint}, this model {model_fingerprint(model)})")
        super().__init__(model, kw.pop("world", None), backend, box=box, soft_start=soft_start, **kw)
        self.calibration = calibration
        self.specifications = specifications(model, self.box)

    def home(self, pose: object | None = None, *, settle: float = 0.1, tolerance: int = 2) -> None:
        """Take the encoder zero in the homing fixture; see :meth:`control.haptic.HapticPipeline.home`.

        Parameters
        ----------
        pose : array_like, shape (4,), optional
            Fixture pose (x, y, z [m], θ [rad]); default the calibration's fixture pose, else the model's home pose.
        settle : float
            Time the encoders must stay still with zero current [s].
        tolerance : int
            Largest count change allowed while settling [encoder counts].
        """
        cal = self.calibration
        if pose is None and cal is not None:
            pose = cal.fixture_pose
        super().home(pose, leg_offsets=None if cal is None else cal.leg_offsets, settle=settle, tolerance=tolerance)

    def motor_angles_measured(self) -> np.ndarray:
        """Gearhead output angles from the encoders (since the homing zero).

        Returns
        -------
        numpy.ndarray, shape (4,)
            Motor (gearhead output) angles [rad].
        """
        self.read_pose()
        return self.last_angles.copy()

    def step(self, fingers: object | None = None, t: float | None = None, *, record: bool = False):  # noqa: ANN201
        """One tick (:meth:`control.haptic.HapticPipeline.step`).

        Parameters
        ----------
        fingers : array_like, shape (n_fingers, 7), optional
            World-frame finger poses (x, y, z [m], qw, qx, qy, qz), when a world is rendered.
        t : float, optional
            Pipeline time [s] (default: the last plus one period).
        record : bool
            Return the :class:`TickRecord` instead of the pose.

        Returns
        -------
        numpy.ndarray, shape (4,) or TickRecord
            The pose read at the tick's start (x, y, z [m], θ [rad]), or the record with ``record``.
        """
        rec = super().step(fingers, t, record=record)
        return rec if record else self.pose.copy()


from origami_haptics.device.backends import make_backend  # noqa: E402, F401 - the registry's, re-exported here
