"""The one haptic pipeline: the single owner of a control tick, used by the demos, ``ohd run``, the bridge, the live
view and the benchmarks.

One :meth:`HapticPipeline.step`:

1. sense: encoder counts → motor angles → four-bar⁻¹ → leg angles → FK tracked from the last pose;
2. fingers: world-frame finger poses (x, y, z, qw, qx, qy, qz) [m]; a NaN row is a finger not seen, whose last pose
   is held for ``hold`` seconds, after which the force fades to zero over ``fade`` seconds (and back in when it
   returns): the command heartbeat — a finger sample, or a direct command, lives ``hold`` seconds;
3. rendering of the world (god-object proxies, friction cones, torsion, dynamic bodies) → wrench ON finger 0 (the
   finger in the device; other fingers are rendered without feedback) → device frame through the frames;
4. ONE clip rule: each component to what the device can apply at its neutral pose (:func:`wrench_limits`), then
   the whole wrench scaled back along its direction into what the four motors can hold together there
   (:func:`~origami_haptics.control.tick.holding_torques`);
5. the skin model turns the wrench into a tactor pose target (displacement = wrench / pad stiffness from the
   neutral pose; docs/device-facts.md §5), optionally with the Jᵀ feed-forward current of the same wrench;
6. task-space rate limit (from the MEASURED pose at enable, so the first target is where the device is), then
   projection onto the allowed set, IK and four-bar → motor-angle targets;
7. PID → candidate currents, scaled by the soft start;
8. the safety supervisor (:mod:`origami_haptics.control.safety`) checks the candidate BEFORE it is written; on a trip
   zero is written on this tick and on every later one;
9. backend: write the currents, kick its watchdog, let it advance one period (the simulated plant).

Every per-tick number lives in one preallocated :class:`~origami_haptics.control.tickdata.TickData` record
(``pipeline.data``; ``pose``, ``last_angles`` and the command arrays are views into it, the PID's state and the
supervisor's history are its fields). Steps 1 and 4–8 are ONE compiled call over that record
(:func:`origami_haptics.control._tick_kernels.tick`): Python renders (3), hands the counts in and writes the
currents out (9); the rare tick the compiled call cannot finish (a four-bar that does not close on the fast
projection, a feed-forward pose out of reach, an exception while rendering) goes through the same stages as
checked Python functions, and a trip is put into words in Python.

Moving objects (:meth:`HapticPipeline.set_object_pose`) are the pipeline's to interpolate: between updates a moved
object is extrapolated with its twist for at most ``object_lifetime`` seconds, then held.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics.control import _kernels as CK
from origami_haptics.control import _tick_kernels as TK
from origami_haptics.control.pid import PID
from origami_haptics.control.pipeline import PoseCommander, TaskBox
from origami_haptics.control.fingers import FingerScene
from origami_haptics.control._general import _GeneralPath
from origami_haptics.control.lifecycle import _Lifecycle
from origami_haptics.control.safety import ORDER, Rule, SafetyLimits, SafetySupervisor
from origami_haptics.control.tickdata import TickData
from origami_haptics.errors import DeviceStateError, InputError

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["Backend", "TickRecord", "HapticPipeline", "PipelineState", "wrench_limits", "CONTACT_FREE",
           "CONTACT_STICK", "CONTACT_SLIP"]

from origami_haptics.control.tick import (  # noqa: E402 - the contract's types, re-exported here
    CONTACT_FREE,  # noqa: F401 - re-exported
    CONTACT_SLIP,  # noqa: F401
    CONTACT_STICK,  # noqa: F401
    Backend,
    PipelineState,
    TickRecord,
    _as_world,
    _gains,
    holding_torques,
    wrench_limits,
)

# a record's scene fields without a world (TickRecord: fingers, proxies, contact states, torsional slip, finger
# wrenches, bodies), made once
_EMPTY3, _EMPTY6, _EMPTY7 = np.zeros((0, 3)), np.zeros((0, 6)), np.zeros((0, 7))
_EMPTY_CONTACT, _EMPTY_TWIST = np.zeros(0, np.int64), np.zeros(0, bool)


class HapticPipeline(_Lifecycle, _GeneralPath):
    """The haptic pipeline on one backend (see the module docstring for the tick).

    Parameters
    ----------
    model : DeviceModel
    world : haptics.bodies.World or haptics.rendering.Scene or None
        What is rendered; None: direct pose / wrench commands (:meth:`command_pose`, :meth:`command_wrench`).
    backend : Backend
    frames : haptics.frames.FingerFrames, optional
        Only ``fingertip_from_device`` is used here: finger poses come in world coordinates.
    box : TaskBox, optional
        Allowed set (default: the paper's software box about the neutral pose).
    safety : SafetyLimits, optional
    feedforward : bool
        Add the Jᵀ feed-forward current of the commanded wrench to the PID's.
    rate : float, optional
        Control rate [Hz] (default the model's).
    soft_start : float [s]
        Currents ramp from 0 to 1 over this time after :meth:`enable`.
    hold, fade : float [s]
        Command heartbeat: a finger sample (or direct command) lives ``hold``; then the force fades out over ``fade``.
    max_speed : sequence of 4 floats [m/s, m/s, m/s, rad/s]
        Task-space rate limit of the pose target.
    radius : float [m]
        Fingertip radius for the rendering.
    object_lifetime : float [s] (how long a moved object is extrapolated with its twist, module docstring)
    mask : sequence of 4 bools, optional
        DoF mask of the rendered wrench (Fx, Fy, Fz, Mz), device frame: a False component is set to exactly zero
        after rendering and BEFORE the clip rule, so it is zero in the commanded wrench (a user study's condition).
    limits : sequence of 4 floats [N, N, N, N·m], optional
        Lower per-component limits for the clip rule's first half (a participant's): the smaller of these and the
        device's (:func:`wrench_limits`) is used.
    """

    def __init__(self, model: "DeviceModel", world: object, backend: Backend, *, frames: object | None = None,
                 box: TaskBox | None = None, safety: SafetyLimits | None = None, feedforward: bool = False,
                 rate: float | None = None, soft_start: float = 0.5, hold: float = 0.05, fade: float = 0.1,
                 max_speed: object = (0.05, 0.05, 0.05, 2.0), radius: float = 0.008,
                 object_lifetime: float = 0.1, mask: object | None = None,
                 limits: object | None = None) -> None:
        # DoF mask (study conditions): indices of the rendered wrench's components forced to zero before the clip
        self._masked = None if mask is None else np.flatnonzero(~np.asarray(mask, dtype=bool).reshape(4))
        r = model.controller.rate if rate is None else rate
        for name, v in (("loop rate", r), ("radius", radius)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"{name} must be a finite number > 0, got {v!r}")
        for name, v in (("soft_start", soft_start), ("hold", hold), ("fade", fade), ("object_lifetime", object_lifetime)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InputError(f"{name} must be a finite number ≥ 0 s, got {v!r}")
        vmax = np.asarray(max_speed, dtype=float)
        if vmax.shape != (4,) or not np.all(vmax > 0) or not np.all(np.isfinite(vmax)):
            raise InputError(f"max_speed must be four finite numbers > 0 (m/s, m/s, m/s, rad/s), got {max_speed!r}")
        self.model = model
        self.backend = backend
        self.rate = float(r)
        self.period = 1.0 / self.rate
        self.commander = PoseCommander(model, box)
        self.box = self.commander.box
        # the way in from the fixture (outside the box) to the box: reachability only, no box
        self._approach = PoseCommander(model, TaskBox((-math.inf,) * 4, (math.inf,) * 4))
        self._lo, self._hi = np.array(self.box.low), np.array(self.box.high)
        #: every per-tick number, in one record (control.tickdata); the arrays below are views into it
        self.data = d = TickData()
        self._gain, self._ticks_on = d.rec["gain"], d.rec["enabled_ticks"]  # (1,) views: a scalar field in place
        gains = None if rate is None or r == model.controller.rate else _gains(model, r)
        self.pid = PID(model, gains, state=d.pid)
        self.supervisor = SafetySupervisor(model, self.box.low, self.box.high, safety, rate=r, data=d)
        self.supervisor.load = self._load_current
        self._feedforward = bool(feedforward)
        self.soft_start_ticks = int(round(soft_start * self.rate))
        self.hold, self.fade, self.radius, self.object_lifetime = float(hold), float(fade), float(radius), float(object_lifetime)
        self._dmax = vmax * self.period
        self._dmin = -self._dmax
        self._cur = d.current
        self.limits = wrench_limits(model)
        if limits is not None:  # a participant's limits (user studies): never above the device's
            self.limits = np.minimum(self.limits, np.abs(np.asarray(limits, dtype=float).reshape(4)))
        self.limits.setflags(write=False)  # packed for the command kernel below: fixed for the pipeline's life
        JT, tau_max = holding_torques(model)
        self._JT_scaled = np.ascontiguousarray(JT / tau_max[:, None])
        self._tau = d.tau
        fp = model.fingerpad
        self._k_pad = np.array([fp.stiffness] * 3 + [fp.torsional_stiffness])
        self.neutral = np.array(model.limits.neutral_pose)
        self._neutral_f, self._k_pad_f = self.neutral.tolist(), self._k_pad.tolist()
        self._cpar = np.zeros((CK.NC_ROWS, 4))  # the command path's constants, packed for its kernel
        for row, v in ((CK.C_LIMITS, self.limits), (CK.C_KPAD, self._k_pad), (CK.C_NEUTRAL, self.neutral),
                       (CK.C_LO, self._lo), (CK.C_HI, self._hi), (CK.C_DMIN, self._dmin), (CK.C_DMAX, self._dmax)):
            self._cpar[row] = v
        if frames is None:
            from origami_haptics.haptics.frames import FingerFrames

            frames = FingerFrames()
        self.frames = frames
        world = _as_world(world)
        self._scene = None if world is None else FingerScene(world, radius=radius, rate=self.rate,
                                                             device_rotation=frames.fingertip_from_device.R,
                                                             object_lifetime=object_lifetime)
        self.world = world
        self._frames_R = frames.fingertip_from_device.R
        self.state = PipelineState.CLOSED
        self.t = 0.0
        self.ticks = 0
        self.render_seconds = 0.0
        self._zero_counts: np.ndarray | None = None
        self.pose, self.last_angles, self._target = d.pose, d.psi, d.target  # views into the record
        self._motor_target, self._ff, self._w_des, self._w_cmd = d.motor_target, d.feedforward, d.w_des, d.w_cmd
        self.pose[:] = model.limits.home_pose
        self.last_angles[:] = np.nan
        self._target[:] = self.neutral
        self._zero = np.zeros(4)
        self._par = self._tick_params()
        self._cmd_pose: np.ndarray | None = None
        self._cmd_wrench = np.zeros(4)
        self._cmd_until = math.inf
        self.gain = 0.0
        self._refade = False
        self.fault: str | None = None

    # -- commands ----------------------------------------------------------------------------------------------

    def command_pose(self, pose: object, lifetime: float = math.inf) -> None:
        """Direct pose target [m, rad] (no world): projected and rate-limited; after ``lifetime`` seconds without a
        new command the target fades back to the neutral pose (zero force).

        Parameters
        ----------
        pose : array_like (4,) [m, rad]
        lifetime : float [s]
        """
        self._require_enabled()
        p = np.asarray(pose, dtype=float).reshape(4)
        if not np.all(np.isfinite(p)):
            raise InputError(f"pose command must be finite, got {p}")
        self._cmd_pose = p.copy()
        self.data.cmd_pose = p
        self._cmd_until = self.t + lifetime
        self.gain = 1.0

    def command_wrench(self, wrench: object, lifetime: float = math.inf) -> None:
        """Direct wrench on the finger [N, N, N, N·m] (no world): clipped by the one rule, through the skin model;
        after ``lifetime`` seconds without a new command it fades to zero.

        Parameters
        ----------
        wrench : array_like (4,) [N, N, N, N·m]
        lifetime : float [s]
        """
        self._require_enabled()
        w = np.asarray(wrench, dtype=float).reshape(4)
        if not np.isfinite(w).all():  # the method, not np.all: a study refreshes its command every tick
            raise InputError(f"wrench command must be finite, got {w}")
        self._cmd_wrench[:] = w
        self._cmd_pose = None
        self._cmd_until = self.t + lifetime
        self.gain = 1.0

    def set_object_pose(self, index: int, pose: np.ndarray, velocity: np.ndarray | None = None, *,
                        stamp: float | None = None, teleport: bool = False) -> bool:
        """Move grounded object ``index`` (:meth:`control.fingers.FingerScene.set_object_pose`: smoothly, or as a
        teleport that releases its contacts).

        Parameters
        ----------
        index : int
        pose : array_like (7,) (x, y, z [m], qw, qx, qy, qz dimensionless)
        velocity : array_like (6,) (vx, vy, vz [m/s], wx, wy, wz [rad/s]), optional; extrapolated ≤ object_lifetime
        stamp : float, optional (the sender's time of the pose [s], for the twist estimate)
        teleport : bool (jump and release every contact with the object)

        Returns
        -------
        bool
            Whether it was taken as a teleport.
        """
        if self._scene is None:
            raise DeviceStateError("this pipeline renders no world")
        return self._scene.set_object_pose(index, pose, velocity, self.t, stamp=stamp, teleport=teleport)

    def set_mask(self, mask: object | None) -> None:
        """Set the DoF mask of the rendered wrench from the next tick on (a study's next block on the same device).

        Parameters
        ----------
        mask : sequence of 4 bools or None
            (Fx, Fy, Fz, Mz): a False component is set to exactly zero before the clip rule; None: all kept.
        """
        if mask is None:
            self._masked = None
            return
        m = np.asarray(mask)
        if m.shape != (4,) or m.dtype != bool:
            raise InputError(f"mask must be four booleans (Fx, Fy, Fz, Mz), got {mask!r}")
        masked = np.flatnonzero(~m)
        self._masked = masked if masked.size else None  # one reference: the ticking thread reads it once a tick

    def set_world(self, world: object) -> None:
        """Render ``world`` from the next tick on, without re-homing (an application sending a new scene).

        The new scene is built and its rendering kernels run once before it is swapped in (one reference, so a
        loop thread sees the old scene or the new one, never a mix). Fingers get new proxies when first seen
        outside every object (a finger inside a new object feels nothing until it has come out), and the force
        fades back in from zero over ``fade`` seconds: at a scene change the force may drop, it never jumps up.

        Parameters
        ----------
        world : haptics.bodies.World or haptics.rendering.Scene
            The world to render (not None: a pipeline built for direct commands stays one).

        Raises
        ------
        DeviceStateError
            If this pipeline was built without a world (direct pose / wrench commands).
        """
        if self._scene is None:
            raise DeviceStateError("this pipeline renders no world (it was built for direct commands)")
        w = _as_world(world)
        if w is None:
            raise InputError("set_world needs a World or a Scene, got None")
        scene = FingerScene(w, radius=self.radius, rate=self.rate, device_rotation=self._frames_R,
                            object_lifetime=self.object_lifetime)
        scene.warm_up()
        self._refade = True  # the loop thread zeroes the gain (it alone writes it: no lost update), then swaps in
        self._scene, self.world = scene, w

    # -- the tick ----------------------------------------------------------------------------------------------

    def read_pose(self) -> np.ndarray:
        """Tactor pose from the encoders (also sets ``last_angles``).

        Returns
        -------
        numpy.ndarray (4,) [m, rad]
        """
        self._sense()
        return self.pose.copy()

    def _sense(self) -> bool:
        if self._zero_counts is None:
            raise DeviceStateError("the device is not homed")
        # Newton from the last pose; the polynomial FK if it fails; −1, −2: no assembly at the angles read (the
        # supervisor stops; the pose keeps its last value)
        return TK.sense_into(self.data.rec, self._par, self.backend.read_counts()) >= 0

    def step(self, fingers: object | None = None, t: float | None = None, *, record: bool = True) -> TickRecord | None:
        """One tick (module docstring); a NaN row of ``fingers`` is a finger not seen.

        Parameters
        ----------
        fingers : array_like (n_fingers, 7) (world-frame x, y, z [m], quaternion), needed when rendering a world
        t : float [s], optional (default: the last plus one period)
        record : bool

        Returns
        -------
        TickRecord or None (with ``record=False``, the allocation-free hot path)
        """
        if self._zero_counts is None:
            raise DeviceStateError("the device is not homed")
        self.t = t = self.t + self.period if t is None else float(t)
        self.ticks += 1
        enabled = self.state == PipelineState.ENABLED
        try:
            scene = self._scene  # one read: set_world may swap it from another thread
            if scene is not None:
                t0 = time.perf_counter()
                self._render(scene, fingers, t)
                self.render_seconds += time.perf_counter() - t0
            else:
                self._direct(t)
            if self._masked is not None:
                self._w_des[self._masked] = 0.0
            render_error = None
        except (ValueError, FloatingPointError, ArithmeticError) as exc:
            render_error = exc
        backend = self.backend
        fault = getattr(backend, "fault", None)
        # sense → command → PID → soft start → safety verdict: one compiled call over self.data (control._tick_kernels)
        code = TK.tick(self.data.rec, self._par, self.supervisor.params, ORDER, backend.read_counts(), t,
                       enabled and render_error is None, self.world is None and self._cmd_pose is not None,
                       bool(fault))
        if render_error is not None or code == TK.GENERAL:
            self._finish_general(t, enabled, fault, render_error)
        elif code != 0:  # checked BEFORE the write: the kernel zeroed the candidate
            self._tripped(self.supervisor.latched(fault))
        backend.write_currents(self._cur)
        backend.feed_watchdog()
        backend.tick()
        return self.snapshot() if record else None

    def _tripped(self, reason: str) -> None:
        self.fault = reason
        self.state = PipelineState.HOMED

    def _load_current(self) -> np.ndarray:
        """Motor currents [A] that hold the finger's load at the measured pose (skin model, through Jᵀ)."""
        return self._load_current_at(self.pose)

    def _load_current_at(self, pose: np.ndarray) -> np.ndarray:
        from origami_haptics.mechanism.statics import motor_currents

        return motor_currents(self.model, pose, self._k_pad * (pose - self.neutral))

    def _require_enabled(self) -> None:
        if self.state != PipelineState.ENABLED:
            raise DeviceStateError(f"commands need an enabled device, it is {self.state.value}")

    def _direct(self, t: float) -> None:
        g = 1.0 if t <= self._cmd_until else max(0.0, 1.0 - (t - self._cmd_until) / self.fade) if self.fade > 0 else 0.0
        self.gain = g
        if self._cmd_pose is not None:
            self._w_des[:] = 0.0
            return
        self._w_des[:] = self._cmd_wrench

    @property
    def gain(self) -> float:
        """The heartbeat gain (1 while commands or a finger are fresh, fading to 0), in the tick's record."""
        return float(self._gain[0])

    @gain.setter
    def gain(self, value: float) -> None:
        self._gain[0] = value

    @property
    def feedforward(self) -> bool:
        """Whether the Jᵀ feed-forward current of the commanded wrench is added to the PID's."""
        return self._feedforward

    @feedforward.setter
    def feedforward(self, on: bool) -> None:
        self._feedforward = bool(on)
        self._par[0]["feedforward"] = int(self._feedforward)

    @property
    def _enabled_ticks(self) -> int:
        return int(self._ticks_on[0])

    @_enabled_ticks.setter
    def _enabled_ticks(self, value: int) -> None:
        self._ticks_on[0] = value

    def clip_wrench(self, wrench: object) -> np.ndarray:
        """The one clip rule on a desired wrench (what :meth:`step` commands at full heartbeat gain).

        Parameters
        ----------
        wrench : array_like, shape (4,)
            Desired wrench on the finger (Fx, Fy, Fz [N], Mz [N·m]), device frame.

        Returns
        -------
        numpy.ndarray, shape (4,)
            Each component clipped to :attr:`limits`, then the whole scaled back along its direction until the
            leg torques that hold it at the neutral pose are within the motors' friction-aware limits
            (:func:`~origami_haptics.control.tick.holding_torques`).
        """
        w = np.asarray(wrench, dtype=float).reshape(4)
        if not np.all(np.isfinite(w)):
            raise InputError(f"wrench must be finite, got {w}")
        out = np.empty(4)
        self._clip_into(w, out)
        return out

    def _clip_into(self, w: np.ndarray, out: np.ndarray) -> None:
        # the components together: a wrench the four motors cannot hold at once is scaled back along its direction
        # (else the PID saturates against the finger and the jam rule cannot tell it from a fault)
        CK.clip_into(w, self.limits, self._JT_scaled, out, self._tau)

    def _render(self, scene: FingerScene, fingers: object, t: float) -> None:
        age = scene.render(fingers, t, self._w_des)
        g = self._gain
        if self._refade:  # a new scene (set_world): fade in from zero
            self._refade, g[0] = False, 0.0
        target = 1.0 if age <= self.hold else 0.0  # heartbeat of finger 0 (the one in the device): hold, then fade
        step = 1.0 if self.fade == 0 else self.period / self.fade
        gain = float(g[0])
        g[0] = min(target, gain + step) if target > gain else max(target, gain - step)

    def snapshot(self) -> TickRecord:
        """The record of the last tick (what :meth:`step` returns with ``record=True``), made now.

        For a caller that steps with ``record=False`` (the real-time loop) and wants a picture now and then (a live
        view): call it from the thread that steps, between ticks.

        Returns
        -------
        TickRecord
            Copies of the last tick's fingers, proxies, contacts, bodies, wrenches, poses and currents.
        """
        t = self.t
        scene = self._scene
        if scene is not None:
            finger, proxy, contact, twist, wrench, bodies = scene.record()
        else:  # no world: the empty fields (shared: an array with no element cannot be changed)
            finger = proxy = _EMPTY3
            contact, twist, wrench, bodies = _EMPTY_CONTACT, _EMPTY_TWIST, _EMPTY6, _EMPTY7
        p, n, k = self.pose.tolist(), self._neutral_f, self._k_pad_f  # the skin model's wrench, in plain floats
        if p[2] > n[2]:  # pressed into the pad: the bonded skin spring about the neutral (contact) pose
            achieved = np.array([k[0] * (p[0] - n[0]), k[1] * (p[1] - n[1]), k[2] * (p[2] - n[2]),
                                 k[3] * math.remainder(p[3] - n[3], 2 * math.pi)])
        else:  # at or below the pad's rest height the tactor has left the skin: it only pushes (skin.unilateral),
            # and with no normal load it holds no shear or torsion either (homing, the retracted home pose)
            achieved = np.zeros(4)
        return TickRecord.of(t, finger, proxy, self._w_des.copy(), self._w_cmd.copy(), self._target.copy(),
                             self.pose.copy(), achieved, np.array(self.backend.currents, dtype=float), contact, bodies,
                             self.fault, twist, wrench)
