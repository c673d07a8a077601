"""The paper's VR demonstrations, run through the whole stack on the simulated device.

Pick and release (paper Fig. 7): index finger (fed back) and thumb (no feedback) pick a block up from the ground;
gripped off its centre of mass it turns in the grasp, putting torsion on the fingertip, is held, lowered and let go.

Surface (paper Fig. 6): a grounded block (500 N/m, static friction 2.0, dynamic 1.8, docs/device-facts.md §6); a scripted
finger touches it, slides back and forth mostly along y (1–4 s), lifts, touches again and twists clockwise then
counter-clockwise (6–10 s).

Every tick: rendering (god-object proxy, friction cone, torsion) gives the wrench ON the finger in world
coordinates → the frames give it in the device frame → it is clipped to what the device can apply at the neutral
pose (the model's force capability, never more) → the authors' skin model turns it into a tactor pose target →
projection onto the allowed box, IK, four-bar → PID at the model's loop rate → simulated plant with the finger's pad
resting against the tactor. The achieved wrench is the fingerpad's reaction to where the tactor really is.

The finger in these scripts moves independently of the device (an open-loop user), so the rendering is computed
for the whole script first and the controller and plant then run over it in the compiled loop; the result is the
same as interleaving them tick by tick.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics.control.pipeline import PoseCommander
from origami_haptics.sim.closed_loop import closed_loop
from origami_haptics.haptics.frames import FingerFrames
from origami_haptics.mechanism.kinematics import ik
from origami_haptics.sim.plant import SimulatedPlant
from origami_haptics.haptics.bodies import RigidBody, World
from origami_haptics.haptics.rendering import Box, FingerContact, Material, Plane, Scene, twist_about
from origami_haptics.mechanism.statics import force_capability
from origami_haptics.mechanism.fourbar import motor_angles

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["DemoResult", "surface_script", "run_surface_demo", "pick_script", "run_pick_demo",
           "device_wrench_limits", "write_log", "load_finger_trajectory"]


@dataclass(frozen=True)
class DemoResult:
    """A demo run. Wrenches are ON the finger in the device frame (N, N, N, N·m), per control tick.

    Attributes
    ----------
    t : (n,) [s]
    finger : (n, 3) fingertip centre in the world [m]
    desired : (n, 4) rendered wrench (after clipping to the device's limits)
    rendered : (n, 4) rendered wrench before clipping
    achieved : (n, 4) wrench the simulated tactor applies through the fingerpad
    contact, sliding : (n,) bool
    phases : list of (start, end, label)
    snapshots : list of (time, label)
    """

    name: str
    t: np.ndarray
    finger: np.ndarray
    proxy: np.ndarray
    desired: np.ndarray
    rendered: np.ndarray
    achieved: np.ndarray
    contact: np.ndarray
    sliding: np.ndarray
    phases: list
    snapshots: list
    scene: Scene
    radius: float
    render_seconds: float
    block_pose: np.ndarray | None = None

    def plot(self):  # noqa: ANN201 - matplotlib figure
        from origami_haptics.experiments.demo_plots import plot_demo

        return plot_demo(self)


def device_wrench_limits(model: "DeviceModel") -> np.ndarray:
    """Largest |Fx|, |Fy|, |Fz|, |Mz| [N, N·m] the device can apply at its neutral pose (combined continuous
    limits; each component alone), from the model's force capability."""
    cap = force_capability(model, np.array(model.limits.neutral_pose)).row("combined")
    return np.array([min(cap["F+x"], cap["F-x"]), min(cap["F+y"], cap["F-y"]), min(cap["F+z"], cap["F-z"]),
                     min(cap["Mz+"], cap["Mz-"])])


def _smooth(u: np.ndarray) -> np.ndarray:
    """0 → 1 with zero slope at both ends (so the scripted finger has no velocity steps)."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def surface_script(rate: float, depth: float = 0.002, shear: float = 0.008, twist: float = math.radians(40)):
    """Finger trajectory of the surface demo: positions (n, 3) [m], rotations (n, 3, 3), phases, snapshots.

    The block's top is at z = 0; the fingertip sphere (radius 8 mm) touches it with its centre at z = r.
    """
    r = 0.008
    t = np.arange(0.0, 10.5, 1.0 / rate)
    z_free, z_press = r + 0.006, r - depth
    z = np.full(t.size, z_free)
    z = np.where(t < 1.0, z_free + (z_press - z_free) * _smooth(t / 0.8), z)
    z = np.where((t >= 1.0) & (t < 4.0), z_press, z)
    z = np.where((t >= 4.0) & (t < 5.5), z_press + (z_free - z_press) * _smooth((t - 4.0) / 0.6)
                 - (z_free - z_press) * _smooth((t - 4.9) / 0.6), z)
    z = np.where((t >= 5.5) & (t < 10.0), z_press, z)
    z = np.where(t >= 10.0, z_press + (z_free - z_press) * _smooth((t - 10.0) / 0.4), z)
    y = np.where((t >= 1.0) & (t < 4.0), shear * np.sin(2 * math.pi * (t - 1.0) / 1.5), 0.0)
    x = np.where((t >= 1.0) & (t < 4.0), 0.15 * shear * np.sin(2 * math.pi * (t - 1.0) / 3.0), 0.0)
    # twist about world z: clockwise seen from above (negative) then counter-clockwise
    ang = np.where((t >= 6.0) & (t < 10.0), -twist * np.sin(2 * math.pi * (t - 6.0) / 4.0), 0.0)
    c, s = np.cos(ang), np.sin(ang)
    R = np.zeros((t.size, 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    pos = np.column_stack([x, y, z])
    phases = [(0.0, 1.0, "touch"), (1.0, 4.0, "shear along y"), (4.0, 5.5, "lift, touch again"),
              (6.0, 10.0, "twist CW then CCW"), (10.0, 10.5, "release")]
    snaps = [(0.5, "approach"), (1.4, "shear +y"), (2.1, "shear −y"), (4.6, "lifted"), (7.0, "twist CW"),
             (9.0, "twist CCW"), (10.4, "released")]
    return t, pos, R, phases, snaps


def load_finger_trajectory(path, rate: float, *, max_gap: float = 0.05, allow_gaps: bool = False):  # noqa: ANN001, ANN201
    """A recorded fingertip trajectory, resampled to ``rate`` [Hz]: (t, positions (n, 3) [m], rotations (n, 3, 3)).

    CSV columns t [s], x, y, z [m], qw, qx, qy, qz (a header row is optional). Time stamps must increase strictly
    (a repeated or backward stamp is an error naming its row); a gap longer than ``max_gap`` is an error unless
    ``allow_gaps``, in which case it is bridged by linear interpolation of the position and slerp of the
    orientation, so the rendered force changes continuously across it (no spike).
    """
    from scipy.spatial.transform import Rotation, Slerp

    from origami_haptics.haptics.recording import read_finger_samples

    a = read_finger_samples(path, max_gap=math.inf if allow_gaps else max_gap)
    t = np.arange(a[0, 0], a[-1, 0], 1.0 / rate)
    pos = np.column_stack([np.interp(t, a[:, 0], a[:, k]) for k in (1, 2, 3)])
    rot = Rotation.from_quat(a[:, [5, 6, 7, 4]])  # scipy wants (x, y, z, w)
    R = Slerp(a[:, 0], rot)(t).as_matrix()
    return t - t[0], pos, R


def run_surface_demo(model: "DeviceModel", *, frames: FingerFrames | None = None, substeps: int = 4,
                     feedforward: bool = False, trajectory=None) -> DemoResult:  # noqa: ANN001
    """Run the surface demo through rendering, command mapping, control and the simulated plant.

    ``trajectory`` (t, positions, rotations) replaces the scripted finger, e.g. from :func:`load_finger_trajectory`.
    ``feedforward`` adds the Jᵀ feed-forward currents of the desired wrench to the PID (the authors' system used
    position control only: with it off, the proportional loop gives way under the pad's load).
    """
    import time

    rate = model.controller.rate
    if trajectory is None:
        t, pos, rot, phases, snaps = surface_script(rate)
    else:
        t, pos, rot = trajectory
        phases, snaps = [], [(float(t[-1]) * f, f"{f:.0%}") for f in (0.25, 0.5, 0.75)]
    material = Material(stiffness=500.0, static_friction=2.0, dynamic_friction=1.8)
    scene = Scene((Box((0.0, 0.0, -0.02), (0.06, 0.06, 0.02), material=material, name="block"),))
    frames = frames or FingerFrames()
    contact = FingerContact(scene, pos[0], radius=0.008)
    n = t.size
    rendered = np.zeros((n, 4))
    proxy = np.zeros((n, 3))
    in_contact = np.zeros(n, dtype=bool)
    sliding = np.zeros(n, dtype=bool)
    t0 = time.perf_counter()
    for k in range(n):
        out = contact.update(pos[k], rot[k])
        rendered[k] = frames.wrench_to_device(out.force, out.torque_normal * out.normal, rot[k], validate=False)
        proxy[k], in_contact[k], sliding[k] = out.proxy, out.in_contact, out.sliding
    render_seconds = time.perf_counter() - t0
    return _through_device(model, "surface", t, pos, proxy, rendered, in_contact, sliding, phases, snaps, scene,
                           render_seconds, feedforward, substeps)


def write_log(result: DemoResult, path: Path) -> Path:
    """Time-stamped CSV log of a demo (SI units, one row per control tick)."""
    header = ["t_s", "finger_x_m", "finger_y_m", "finger_z_m", "Fx_desired_N", "Fy_desired_N", "Fz_desired_N",
              "Mz_desired_Nm", "Fx_achieved_N", "Fy_achieved_N", "Fz_achieved_N", "Mz_achieved_Nm", "contact", "sliding"]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for k in range(result.t.size):
            w.writerow([f"{result.t[k]:.6f}", *(f"{v:.6e}" for v in result.finger[k]), *(f"{v:.6e}" for v in result.desired[k]),
                        *(f"{v:.6e}" for v in result.achieved[k]), int(result.contact[k]), int(result.sliding[k])])
    return path


# ----------------------------------------------------------------------------------------------- pick and release


def pick_script(rate: float, grasp_x: float = 0.008, squeeze: float = 0.003, lift: float = 0.03):
    """Index (+y side) and thumb (−y side) fingertip centres (n, 3) [m], phases and snapshots of the pick demo."""
    r = 0.008
    hy = 0.015
    t = np.arange(0.0, 9.5, 1.0 / rate)
    y_touch = hy + r
    y_open = y_touch + 0.025
    y = y_open + (y_touch - squeeze - y_open) * _smooth((t - 0.5) / 1.5) - (y_touch - squeeze - y_open) * _smooth((t - 8.0) / 0.8)
    z = 0.02 + lift * _smooth((t - 2.3) / 1.5) - lift * _smooth((t - 6.5) / 1.2)
    index = np.column_stack([np.full(t.size, grasp_x), y, z])
    thumb = np.column_stack([np.full(t.size, grasp_x), -y, z])
    phases = [(0.5, 2.0, "contact"), (2.3, 3.8, "lift: block turns in the grasp"), (3.8, 6.5, "hold"),
              (6.5, 7.7, "lower"), (8.0, 8.8, "release")]
    snaps = [(0.3, "approach"), (2.1, "grasp"), (3.5, "lifting"), (5.5, "held"), (9.2, "released")]
    return t, index, thumb, phases, snaps


def run_pick_demo(model: "DeviceModel", *, feedforward: bool = False, friction: float = 2.0, substeps: int = 4) -> DemoResult:
    """Pick up and release a block with index finger (fed back through the device) and thumb (no feedback)."""
    import time

    rate = model.controller.rate
    dt = 1.0 / rate
    t, index, thumb, phases, snaps = pick_script(rate)
    mat = Material(stiffness=500.0, static_friction=friction, dynamic_friction=0.9 * friction)
    ground = Plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), material=mat, name="ground")
    block = RigidBody(Box((0.0, 0.0, 0.02), (0.02, 0.015, 0.02), material=mat, name="block"), mass=0.05)
    world = World((ground,), (block,))
    # The index finger's device: pad toward the block (−y), so the device's z axis is +y in the world; its y axis is
    # +z, so the block's weight on the finger appears as −y shear in the device frame (as in the paper's Fig. 7).
    R_index = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    R_thumb = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    frames = FingerFrames()
    world.add_finger(index[0], radius=0.008)
    world.add_finger(thumb[0], radius=0.008)
    goals = np.stack([index, thumb], axis=1)
    rotations = [R_index, R_thumb]
    n = t.size
    rendered = np.zeros((n, 4))
    proxy = np.zeros((n, 3))
    block_pose = np.zeros((n, 4))
    in_contact = np.zeros(n, dtype=bool)
    sliding = np.zeros(n, dtype=bool)
    y_axis = np.array([0.0, 1.0, 0.0])
    t0 = time.perf_counter()
    for k in range(n):
        o = world.tick(goals[k], rotations, dt=dt)[0]  # both fingers and the block, one compiled call
        rendered[k] = frames.wrench_to_device(o[0:3], o[3] * o[4:7], R_index, validate=False)
        proxy[k], in_contact[k], sliding[k] = o[7:10], o[13] != 0, o[11] != 0
        block_pose[k, :3] = block.state[0:3]
        block_pose[k, 3] = twist_about(block.rotation, y_axis)  # the turn about the grasp axis
    scene = world.scene
    render_seconds = time.perf_counter() - t0
    res = _through_device(model, "pick", t, index, proxy, rendered, in_contact, sliding, phases, snaps, scene,
                          render_seconds, feedforward, substeps)
    object.__setattr__(res, "block_pose", block_pose)
    return res


def _through_device(model, name, t, finger, proxy, rendered, in_contact, sliding, phases, snaps, scene, render_seconds,
                    feedforward, substeps) -> DemoResult:
    """Command mapping, control and plant for a rendered wrench sequence (shared by the demos)."""
    limits = device_wrench_limits(model)
    desired = np.clip(rendered, -limits, limits)
    cmd = PoseCommander(model)
    targets = cmd.project(np.array([cmd.pose_for_wrench(w) for w in desired]))
    psi = motor_angles(model, ik(model, targets))
    neutral = np.array(model.limits.neutral_pose)
    plant = SimulatedPlant(model, neutral, fingerpad_rest=neutral, substeps=substeps)
    ff = None
    if feedforward:
        from origami_haptics.mechanism.statics import motor_currents

        lim = model.amplifier.current_limit
        ff = np.clip(motor_currents(model, targets, desired), -lim, lim)
    run = closed_loop(model, plant, psi, feedforward=ff)
    fp = model.fingerpad
    k_pad = np.array([fp.stiffness] * 3 + [fp.torsional_stiffness])
    d = run.pose - neutral
    d[:, 3] = np.remainder(d[:, 3] + np.pi, 2 * np.pi) - np.pi
    achieved = k_pad * d  # the pad's reaction: what the tactor applies to the finger
    return DemoResult(name, t, finger, proxy, desired, rendered, achieved, in_contact, sliding, phases, snaps, scene,
                      0.008, render_seconds)
