"""The paper's VR demonstrations, run through the whole stack on the simulated device.

Pick and release (paper Fig. 7): index finger (fed back) and thumb (no feedback) pick a block up from the ground;
gripped off its centre of mass it turns in the grasp, putting torsion on the fingertip, is held, lowered and let go.

Surface (paper Fig. 6): a grounded block (500 N/m, static friction 2.0, dynamic 1.8, docs/device-facts.md §6); a scripted
finger touches it, slides back and forth mostly along y (1–4 s), lifts, touches again and twists clockwise then
counter-clockwise (6–10 s).

Every tick goes through the one haptic pipeline (:class:`control.haptic.HapticPipeline`, the same object ``ohd run``
drives) on the simulated backend in simulated time (:func:`sim.backend.simulated_pipeline`; no wall clock):
rendering (god-object proxy, friction cone, torsion) gives the wrench ON the finger in world coordinates → the
frames give it in the device frame → the one clip rule (what the device can apply at the neutral pose) → the
authors' skin model turns it into a tactor pose target → rate limit, projection onto the allowed box, IK, four-bar →
PID at the model's loop rate → safety → simulated plant (DAC-quantised currents) with the finger's pad resting
against the tactor. The achieved wrench is the fingerpad's reaction to where the tactor really is (from the
encoders).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics._util.rotations import matrix_to_quat
from origami_haptics.control.haptic import wrench_limits
from origami_haptics.haptics.bodies import RigidBody, World
from origami_haptics.haptics.frames import FingerFrames
from origami_haptics.haptics.rendering import Box, Material, Plane, Scene, twist_about
from origami_haptics.sim.backend import simulated_pipeline

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["DemoResult", "surface_script", "run_surface_demo", "pick_script", "run_pick_demo",
           "device_wrench_limits", "write_log", "load_finger_trajectory"]


@dataclass(frozen=True)
class DemoResult:
    """A demo run. Wrenches are ON the finger in the device frame (N, N, N, N·m), per control tick.

    Attributes
    ----------
    name : str
        The demo ("surface" or "pick").
    t : numpy.ndarray, shape (n,)
        Time [s].
    finger : numpy.ndarray, shape (n, 3)
        Tracked (index) fingertip centre in the world [m].
    proxy : numpy.ndarray, shape (n, 3)
        The finger's god-object proxy in the world [m].
    desired : numpy.ndarray, shape (n, 4)
        Rendered wrench after clipping to the device's limits [N, N, N, N·m].
    rendered : numpy.ndarray, shape (n, 4)
        Rendered wrench before clipping [N, N, N, N·m].
    achieved : numpy.ndarray, shape (n, 4)
        Wrench the simulated tactor applies through the fingerpad [N, N, N, N·m].
    contact, sliding : numpy.ndarray of bool, shape (n,)
        In contact; sliding (dynamic friction).
    phases : list of (float, float, str)
        Phases of the script: start [s], end [s], label.
    snapshots : list of (float, str)
        Marked instants: time [s], label.
    scene : Scene
        The rendered scene (for the pick demo the world's, the block last).
    radius : float
        Fingertip radius [m].
    render_seconds : float
        Wall-clock time the pipeline spent rendering [s].
    block_pose : numpy.ndarray, shape (n, 4), optional
        Pick demo: block centre (x, y, z [m]) and its turn about the grasp axis (world y) [rad]; None otherwise.
    currents : numpy.ndarray, shape (n, 4), optional
        Motor currents written to the simulated device [A].
    finger_poses : numpy.ndarray, shape (n, n_fingers, 7), optional
        The pipeline's input per finger: x, y, z [m], qw, qx, qy, qz (unit quaternion, dimensionless).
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
    currents: np.ndarray | None = None  # (n, 4) [A] written to the simulated device per tick
    finger_poses: np.ndarray | None = None  # (n, n_fingers, 7) the pipeline's input (x, y, z [m], qw, qx, qy, qz)

    def plot(self):  # noqa: ANN201 - matplotlib figure
        """Wrench against time (:func:`experiments.demo_plots.plot_demo`).

        Returns
        -------
        matplotlib.figure.Figure
            Forces [N] and torque [N·mm] against time [s].
        """
        from origami_haptics.experiments.demo_plots import plot_demo

        return plot_demo(self)

    def save_figures(self, out_dir: object) -> list:
        """Write the wrench figure and the snapshots as PNG files (:func:`experiments.demo_plots.save_demo_figures`).

        Parameters
        ----------
        out_dir : str or pathlib.Path
            Output folder (created if missing).

        Returns
        -------
        list of pathlib.Path
            The files written.
        """
        from pathlib import Path

        from origami_haptics.experiments.demo_plots import save_demo_figures

        return save_demo_figures(self, Path(out_dir))

    def to_dict(self) -> dict:
        """The run's summary, JSON-ready, in the paper's units (the one summary ``ohd demo`` and ``ohd reproduce``
        print).

        Returns
        -------
        dict
            ``demo``; ``duration_s``; ``peak_desired`` and ``peak_achieved`` (|Fx|, |Fy|, |Fz| [N], |Mz| [N·mm]);
            ``first_contact_s`` (desired Fz first above 0.05 N, or None); ``render_us_per_tick`` [µs] (wall clock of
            the rendering inside this run, measured while anything else shared the machine — not a benchmark);
            ``phases`` as [start_s, end_s, label]; ``force_tracking``: :meth:`force_tracking`.
        """
        peak_d = np.max(np.abs(self.desired), axis=0)
        peak_a = np.max(np.abs(self.achieved), axis=0)
        on = self.desired[:, 2] > 0.05

        def wrench(v: np.ndarray) -> dict:
            return {"Fx_N": float(v[0]), "Fy_N": float(v[1]), "Fz_N": float(v[2]), "Mz_Nmm": float(v[3] * 1e3)}

        return {"demo": self.name, "duration_s": float(self.t[-1]), "peak_desired": wrench(peak_d),
                "peak_achieved": wrench(peak_a), "first_contact_s": float(self.t[np.argmax(on)]) if on.any() else None,
                "render_us_per_tick": self.render_seconds / self.t.size * 1e6,
                "phases": [[float(a), float(b), lab] for a, b, lab in self.phases],
                "force_tracking": self.force_tracking()}

    def force_tracking(self, threshold: float = 0.05) -> dict:
        """How well the device delivers the commanded normal force: the median over the ticks in contact (commanded
        Fz above ``threshold``) of achieved Fz (what the simulated pad receives) / commanded Fz (after the clip rule).

        Parameters
        ----------
        threshold : float
            Smallest commanded Fz counted [N].

        Returns
        -------
        dict
            ``median_Fz_ratio`` (dimensionless, None without contact), ``ticks`` counted, ``threshold_N``.
        """
        sel = self.contact & (self.desired[:, 2] > threshold)
        ratio = float(np.median(self.achieved[sel, 2] / self.desired[sel, 2])) if sel.any() else None
        return {"median_Fz_ratio": ratio, "ticks": int(sel.sum()), "threshold_N": float(threshold)}


def device_wrench_limits(model: "DeviceModel") -> np.ndarray:
    """Largest |Fx|, |Fy|, |Fz|, |Mz| [N, N·m] the device can apply at its neutral pose: the pipeline's one clip
    rule (:func:`control.haptic.wrench_limits`).

    Parameters
    ----------
    model : DeviceModel
        Device model.

    Returns
    -------
    numpy.ndarray, shape (4,)
        Limits of |Fx|, |Fy|, |Fz| [N] and |Mz| [N·m].
    """
    return wrench_limits(model)


def _run(model, name, world, fingers, t, phases, snaps, scene, feedforward, substeps, frames=None,
         block=None) -> DemoResult:  # noqa: ANN001
    """Drive ``fingers`` (n, n_fingers, 7) through the haptic pipeline on the simulated device, tick by tick."""
    pipe = simulated_pipeline(model, world, frames=frames, feedforward=feedforward, substeps=substeps)
    n = t.size
    cols = {k: np.zeros((n, 4)) for k in ("desired", "rendered", "achieved", "currents")}
    proxy = np.zeros((n, 3))
    contact = np.zeros(n, dtype=np.int64)
    block_pose = np.zeros((n, 4)) if block is not None else None
    y_axis = np.array([0.0, 1.0, 0.0])
    for k in range(n):
        r = pipe.step(fingers[k], float(t[k]))
        cols["rendered"][k], cols["desired"][k] = r.wrench_desired, r.wrench_command
        # what the simulated fingerpad really receives (unilateral, friction-limited pad of the plant), not the
        # pipeline's estimate from the measured pose (a two-way spring, which can pull)
        cols["achieved"][k], cols["currents"][k] = pipe.backend.plant.fingerpad_wrench(), r.currents
        proxy[k], contact[k] = r.proxy[0], r.contact[0]
        if block is not None:
            block_pose[k, :3] = block.state[0:3]
            block_pose[k, 3] = twist_about(block.rotation, y_axis)  # the turn about the grasp axis
        if r.fault is not None:
            raise RuntimeError(f"the {name} demo stopped at t = {t[k]:.4f} s: {r.fault}")
    return DemoResult(name, t, fingers[:, 0, :3].copy(), proxy, cols["desired"], cols["rendered"], cols["achieved"],
                      contact != 0, contact == 2, phases, snaps, scene if scene is not None else world.scene, 0.008,
                      pipe.render_seconds, block_pose, cols["currents"], fingers)


def _smooth(u: np.ndarray) -> np.ndarray:
    """0 → 1 with zero slope at both ends (so the scripted finger has no velocity steps)."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def surface_script(rate: float, depth: float = 0.002, shear: float = 0.008, twist: float = math.radians(40)):
    """Finger trajectory of the surface demo: positions (n, 3) [m], rotations (n, 3, 3), phases, snapshots.

    The block's top is at z = 0; the fingertip sphere (radius 8 mm) touches it with its centre at z = r.

    Parameters
    ----------
    rate : float
        Sample rate [Hz].
    depth : float
        How far the fingertip presses into the block [m].
    shear : float
        Amplitude of the sliding along y [m].
    twist : float
        Amplitude of the twist about z [rad].

    Returns
    -------
    t : numpy.ndarray, shape (n,)
        Time [s].
    positions : numpy.ndarray, shape (n, 3)
        Fingertip centre [m].
    rotations : numpy.ndarray, shape (n, 3, 3)
        Fingertip orientation (rotation matrices, dimensionless).
    phases : list of (float, float, str)
        Start [s], end [s], label.
    snapshots : list of (float, str)
        Time [s], label.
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

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.
    rate : float
        Resampling rate [Hz].
    max_gap : float
        Longest gap between samples allowed [s].
    allow_gaps : bool
        Bridge longer gaps instead of raising.

    Returns
    -------
    t : numpy.ndarray, shape (n,)
        Time from the first sample [s].
    positions : numpy.ndarray, shape (n, 3)
        Fingertip centre [m].
    rotations : numpy.ndarray, shape (n, 3, 3)
        Fingertip orientation (rotation matrices, dimensionless).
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
                     feedforward: bool = True, trajectory=None) -> DemoResult:  # noqa: ANN001
    """Run the surface demo through rendering, command mapping, control and the simulated plant.

    ``trajectory`` (t, positions, rotations) replaces the scripted finger, e.g. from :func:`load_finger_trajectory`.
    ``feedforward`` (default on) adds the Jᵀ feed-forward currents of the desired wrench to the PID: the median
    achieved / commanded Fz in contact is then 0.96 (0.82 without, the authors' position control only, where the
    proportional loop gives way under the pad's load). The feed-forward is computed from the commanded wrench, which
    the rendering takes from the tracked finger, not from the device's state: it adds no feedback path, so the
    loop's stability margins are those of the position loop
    (:func:`origami_haptics.experiments.tracking.position_loop_margins`).

    Parameters
    ----------
    model : DeviceModel
        Device model.
    frames : FingerFrames, optional
        World ↔ device frames of the finger (default the pipeline's).
    substeps : int
        Plant integration steps per control tick (dimensionless).
    feedforward : bool
        Add the Jᵀ feed-forward currents (default True; False: the authors' pure position control).
    trajectory : tuple of numpy.ndarray, optional
        (t [s], positions (n, 3) [m], rotations (n, 3, 3)) sampled at the model's control rate.

    Returns
    -------
    DemoResult
        The run, per control tick.
    """
    rate = model.controller.rate
    if trajectory is None:
        t, pos, rot, phases, snaps = surface_script(rate)
    else:
        t, pos, rot = trajectory
        phases, snaps = [], [(float(t[-1]) * f, f"{f:.0%}") for f in (0.25, 0.5, 0.75)]
    material = Material(stiffness=500.0, static_friction=2.0, dynamic_friction=1.8)
    scene = Scene((Box((0.0, 0.0, -0.02), (0.06, 0.06, 0.02), material=material, name="block"),))
    fingers = np.concatenate([pos, matrix_to_quat(rot)], axis=1)[:, None, :]
    return _run(model, "surface", scene, fingers, t, phases, snaps, scene, feedforward, substeps, frames=frames)


def write_log(result: DemoResult, path: Path) -> Path:
    """Time-stamped CSV log of a demo (SI units, one row per control tick).

    Parameters
    ----------
    result : DemoResult
        The run.
    path : pathlib.Path
        File to write.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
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
    """Index (+y side) and thumb (−y side) fingertip centres (n, 3) [m], phases and snapshots of the pick demo.

    Parameters
    ----------
    rate : float
        Sample rate [Hz].
    grasp_x : float
        x of the grasp, off the block's centre of mass [m].
    squeeze : float
        How far each fingertip presses into the block's face [m].
    lift : float
        Lift height [m].

    Returns
    -------
    t : numpy.ndarray, shape (n,)
        Time [s].
    index, thumb : numpy.ndarray, shape (n, 3)
        Fingertip centres [m].
    phases : list of (float, float, str)
        Start [s], end [s], label.
    snapshots : list of (float, str)
        Time [s], label.
    """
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


def run_pick_demo(model: "DeviceModel", *, feedforward: bool = True, friction: float = 2.0, substeps: int = 4) -> DemoResult:
    """Pick up and release a block with index finger (fed back through the device) and thumb (no feedback).

    Parameters
    ----------
    model : DeviceModel
        Device model.
    feedforward : bool
        Add the Jᵀ feed-forward currents of the desired wrench to the PID (default True: median achieved /
        commanded Fz in contact 0.97, 0.84 without; :func:`run_surface_demo`).
    friction : float
        Static friction coefficient of block and ground (dimensionless; the dynamic one is 0.9 times it).
    substeps : int
        Plant integration steps per control tick (dimensionless).

    Returns
    -------
    DemoResult
        The run, per control tick.
    """
    rate = model.controller.rate
    t, index, thumb, phases, snaps = pick_script(rate)
    mat = Material(stiffness=500.0, static_friction=friction, dynamic_friction=0.9 * friction)
    ground = Plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), material=mat, name="ground")
    block = RigidBody(Box((0.0, 0.0, 0.02), (0.02, 0.015, 0.02), material=mat, name="block"), mass=0.05)
    world = World((ground,), (block,))
    # The index finger's device: pad toward the block (−y), so the device's z axis is +y in the world; its y axis is
    # +z, so the block's weight on the finger appears as −y shear in the device frame (as in the paper's Fig. 7).
    R_index = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    R_thumb = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    n = t.size
    q_index, q_thumb = matrix_to_quat(np.stack([R_index, R_thumb]))
    fingers = np.zeros((n, 2, 7))
    fingers[:, 0, :3], fingers[:, 0, 3:] = index, q_index
    fingers[:, 1, :3], fingers[:, 1, 3:] = thumb, q_thumb
    return _run(model, "pick", world, fingers, t, phases, snaps, None, feedforward, substeps, frames=FingerFrames(),
                block=block)
