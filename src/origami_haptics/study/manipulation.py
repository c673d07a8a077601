"""The manipulation task: the pick and release of the paper's second demo (Fig. 7) with a target, run by the
simulated participant's grasp controller through the one haptic pipeline.

The scene (facts of the paper's demo): a block on a ground plane; the index fingertip (fed back through the device,
its pad facing the block's +y face) and the thumb (no feedback, the −y face) grip it 8 mm off its centre of mass in
x, so it turns in the grasp when lifted and puts torsion on the fingertip. The grasp controller (spec.Grasp) closes
the fingers, squeezes until the normal force it FEELS at the device (the simulated fingerpad's wrench, after the
condition's mask) reaches its target grip, lifts the block to the target height, holds it, lowers it and lets go;
while it holds, it keeps the felt grip at the target. Without normal-force feedback it squeezes to its largest
depth and waits before lifting, as a person who cannot feel the grip does by sight.

Per trial (:class:`ManipulationMetrics`): completion time (block at 90 % of the target height), peak and mean grip
force (the rendered force on the index finger, world frame, while lifted), slips (onsets of sliding contact of the
index finger while lifted), drop (block fell back below a quarter of the target height before the lowering), height
and orientation error at the end of the hold.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from origami_haptics.control.tick import CONTACT_SLIP
from origami_haptics.study.spec import Grasp, Manipulation
from origami_haptics.study.ticks import Guard, TickLog

__all__ = ["MANIPULATION_METRICS", "ManipulationMetrics", "manipulation_world", "run_manipulation_trial",
           "GRASP_OFFSET"]

#: x offset of the grasp from the block's centre of mass [m] (the paper's demo: the block turns in the grasp).
GRASP_OFFSET = 0.008
_R_FINGER = 0.008  # fingertip radius [m] (the pipeline's default)

#: Manipulation metrics: column, label with the report's unit, factor from SI.
MANIPULATION_METRICS = (("completion_time", "completion time [s]", 1.0), ("peak_grip", "peak grip force [N]", 1.0),
                        ("mean_grip", "mean grip force [N]", 1.0), ("slips", "slips per trial", 1.0),
                        ("dropped", "drops per trial", 1.0), ("orientation_error", "orientation error [deg]",
                                                              180.0 / math.pi))



@dataclass(frozen=True)
class ManipulationMetrics:
    """One manipulation trial (module docstring). Times [s], forces [N], height error [m], angle [rad]; NaN where
    the trial never got there (completion time of a block never lifted).

    Attributes
    ----------
    completion_time : float [s]
        From the trial's start to the block at 90 % of the target height.
    peak_grip, mean_grip : float [N]
        Of the rendered force on the index finger while lifted.
    slips : int
        Onsets of sliding contact of the index finger while lifted.
    dropped : bool
    height_error : float [m]
    orientation_error : float [rad]
        Both at the end of the hold; the latter the block's twist about the world y axis.
    """

    completion_time: float
    peak_grip: float
    mean_grip: float
    slips: int
    dropped: bool
    height_error: float
    orientation_error: float

    def to_dict(self) -> dict:
        """Field → value (SI units as the attributes).

        Returns
        -------
        dict
        """
        return asdict(self)


def manipulation_world(task: Manipulation):  # noqa: ANN201 - (World, RigidBody)
    """The ground and the block of ``task`` (a new world per trial, so every trial starts from rest).

    Parameters
    ----------
    task : spec.Manipulation
        Block mass and size, friction and stiffness.

    Returns
    -------
    (haptics.bodies.World, haptics.bodies.RigidBody)
        The world and its block, resting on the ground plane (z = 0) at the origin.
    """
    from origami_haptics.haptics.bodies import RigidBody, World
    from origami_haptics.haptics.rendering import Box, Material, Plane

    mat = Material(stiffness=task.stiffness, static_friction=task.friction, dynamic_friction=0.9 * task.friction)
    half = np.array(task.block_size) / 2.0
    ground = Plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), material=mat, name="ground")
    block = RigidBody(Box((0.0, 0.0, half[2]), tuple(half), material=mat, name="block"), mass=task.block_mass)
    return World((ground,), (block,)), block


def _finger_quaternions() -> tuple[np.ndarray, np.ndarray]:
    from origami_haptics._util.rotations import matrix_to_quat

    # index: pad toward −y (the device's z axis is world +y, its y axis world +z); thumb mirrored
    R_index = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    R_thumb = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    return tuple(matrix_to_quat(np.stack([R_index, R_thumb])))  # type: ignore[return-value]


def run_manipulation_trial(pipe: object, block: object, task: Manipulation, grasp: Grasp, mask: tuple,
                           guard: Guard, log: TickLog) -> ManipulationMetrics:
    """Run one trial of the grasp controller on ``pipe`` (built on ``manipulation_world(task)``, the condition's
    mask applied by the pipeline) and return its metrics; every tick is logged in ``log``.

    Parameters
    ----------
    pipe : control.haptic.HapticPipeline
        Enabled, on a simulated backend (the felt wrench is its fingerpad's).
    block : haptics.bodies.RigidBody
    task : Manipulation
    grasp : Grasp
    mask : tuple of 4 bools
        The condition's (Fx, Fy, Fz, Mz): the controller uses the felt normal force only if Fz reaches the device.
    guard : Guard
    log : TickLog

    Returns
    -------
    ManipulationMetrics
    """
    from origami_haptics.haptics.rendering import twist_about

    dt = pipe.period
    hy = task.block_size[1] / 2.0
    y_touch, z0 = hy + _R_FINGER, task.block_size[2] / 2.0
    y_open = y_touch + 0.02
    q_index, q_thumb = _finger_quaternions()
    fingers = np.zeros((2, 7))
    fingers[0, 3:], fingers[1, 3:] = q_index, q_thumb
    feel_normal = bool(mask[2])
    block_z0 = float(block.state[2])
    y_axis = np.array([0.0, 1.0, 0.0])
    phase, t_phase, d, z, y = "approach", 0.0, 0.0, z0, y_open
    grips: list[float] = []
    peak, slips, was_slip, lifted_max = 0.0, 0, False, 0.0
    t_done, dropped, h_err, o_err = math.nan, False, math.nan, math.nan
    t_trial = 0.0
    while t_trial < task.timeout:
        t_trial += dt
        t_phase += dt
        pad = pipe.backend.plant.fingerpad_wrench()
        felt = float(pad[2]) if feel_normal else 0.0
        if phase == "approach":
            u = min(1.0, t_phase / 0.8)
            y = y_open + (y_touch - y_open) * u * u * (3 - 2 * u)
            if u >= 1.0:
                phase, t_phase = "squeeze", 0.0
        elif phase == "squeeze":
            d = min(grasp.max_squeeze, d + 0.004 * dt)  # 4 mm/s into the block
            reached = felt >= grasp.target_grip if feel_normal else d >= grasp.max_squeeze and t_phase > grasp.wait
            if reached:
                phase, t_phase = "lift", 0.0
        elif phase in ("lift", "hold"):
            if feel_normal:  # keep the felt grip at the target: 2 mm/s per newton of error
                d = min(grasp.max_squeeze, max(0.0, d + 0.002 * (grasp.target_grip - felt) * dt))
            if phase == "lift":
                u = min(1.0, t_phase / 1.2)
                z = z0 + task.target_height * u * u * (3 - 2 * u)
                if u >= 1.0:
                    phase, t_phase = "hold", 0.0
            elif t_phase >= task.hold:
                h_err = abs(float(block.state[2]) - block_z0 - task.target_height)
                o_err = abs(twist_about(block.rotation, y_axis))
                phase, t_phase = "lower", 0.0
        elif phase == "lower":
            u = min(1.0, t_phase / 1.0)
            z = z0 + task.target_height * (1.0 - u * u * (3 - 2 * u))
            if u >= 1.0:
                phase, t_phase = "release", 0.0
        elif phase == "release":
            u = min(1.0, t_phase / 0.5)
            d = d * (1.0 - u)
            y = y_touch + (y_open - y_touch) * u
            if u >= 1.0:
                break
        yy = y - d if phase != "approach" else y
        fingers[0, :3] = (GRASP_OFFSET, yy, z)
        fingers[1, :3] = (GRASP_OFFSET, -yy, z)
        fresh = guard.fresh(pipe.t + dt)
        rec = pipe.step(fingers if fresh else np.full((2, 7), np.nan))
        log.add(rec, pipe.backend.plant.fingerpad_wrench())  # first: the record of a tick that stops the run is kept
        guard.check(rec)
        lift = float(block.state[2]) - block_z0
        if phase in ("lift", "hold"):
            lifted_max = max(lifted_max, lift)
            if math.isnan(t_done) and lift >= 0.9 * task.target_height:
                t_done = t_trial
            if lifted_max > 0.5 * task.target_height and lift < 0.25 * task.target_height:
                dropped = True
            if lift > 0.1 * task.target_height:
                g = float(np.linalg.norm(rec.finger_wrench[0, :3]))
                grips.append(g)
                peak = max(peak, g)
                slip = int(rec.contact[0]) == CONTACT_SLIP
                slips += int(slip and not was_slip)
                was_slip = slip
    return ManipulationMetrics(t_done, peak if grips else math.nan, float(np.mean(grips)) if grips else math.nan,
                               slips, dropped, h_err, o_err)
