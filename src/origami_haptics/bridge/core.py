"""The haptic side of the bridge: what the loop thread does with the application's messages, tick by tick.

:class:`BridgeCore` owns the :class:`~origami_haptics.control.haptic.HapticPipeline` (made by a factory for each
scene, e.g. :func:`origami_haptics.sim.simulated_pipeline`) and is driven by two kinds of calls:

* :meth:`prepare` (the server, as a message comes in; a scene or mode switch off the loop thread): checks a message against the present scene and builds what is heavy (a new
  scene and its pipeline, a frame transform), so the loop only swaps references;
* :meth:`apply` and :meth:`tick` (loop thread): apply the prepared messages, then run one pipeline step and
  publish a :class:`Snapshot`.

Both take the time explicitly (seconds on the loop's clock), so tests drive the core tick by tick with no threads
and no wall clock.

Safety: the application's heartbeat is a command lifetime. Any accepted message refreshes it; when none came
within ``heartbeat`` seconds, or the application disconnects, the fingers are handed to the pipeline as not seen, and
the pipeline's own rule (hold, then fade: :class:`HapticPipeline` ``hold`` and ``fade``) brings the force to zero
without a step; after that fade the pipeline is stopped (zero current). The controlling application's next message
enables it again (soft start and finger fade-in: no step either); after a disconnect, a new hello. In direct
wrench mode each wrench lives one heartbeat lifetime (then the pipeline fades it).

Sessions: a session is one controlling application's time, from its hello to its bye, disconnect or (the
connection's) end; its world, fingers, tracker frame, mode and commands end with it. A hello starts a new session
from an empty world at zero force (no scene, no fingers, identity frame, render mode): nothing of the application
before is felt, and a scene it sent just before leaving is dropped. Each state message says its ``session``.

Kinematic objects: each pose update goes to the pipeline (:meth:`HapticPipeline.set_object_pose`), whose
:class:`~origami_haptics.control.fingers.KinematicTrack` is the one owner of the motion between updates and of
teleports (an update marked ``teleport``, or farther than ``control.fingers.TELEPORT_DISTANCE`` from where the
object is shown, releases every contact with it).

Scene acknowledgement: when a scene is swapped in (the loop renders it from that tick), the next snapshot carries
``(client, seq, session, scene number, fade_in)`` in ``acks``; ``fade_in`` [s] is how long the force takes from then
to full strength for a finger seen throughout (the new pipeline's soft start, or its fade-in from zero).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from origami_haptics._util.rotations import matrix_to_quat, quat_multiply
from origami_haptics.bridge.prepare import Preparer, _Prepared
from origami_haptics.bridge.scene import BuiltScene
from origami_haptics.bridge.schema import FingersMsg, FrameMsg, Heartbeat, Hello, Ping, PoseMsg, WrenchMsg
from origami_haptics.bridge.snapshot import DeviceState, Snapshot, state_message
from origami_haptics.control.loopstats import LoopMeter
from origami_haptics.errors import InputError

__all__ = ["BridgeCore", "Snapshot", "DeviceState"]


class BridgeCore(Preparer):
    """See the module docstring.

    Parameters
    ----------
    make_pipeline : callable
        ``make_pipeline(world)`` → an enabled HapticPipeline rendering ``world`` (a haptics Scene or World), or
        commanded directly when ``world`` is None.
    rate : float
        Loop rate [Hz] (the pipeline's).
    n_fingers : int
        Fingers the application reports (finger 0 wears the device).
    fade : float
        Longest time [s] from a lapsed heartbeat or a disconnect to zero current: the pipeline's own fade (its
        ``hold`` + ``fade``) brings the force to zero without a step, and the pipeline is stopped when that is
        done or after this bound, whichever comes first.
    """

    def __init__(self, make_pipeline: Callable[[object], object], *, rate: float, n_fingers: int = 1,
                 fade: float = 0.2) -> None:
        if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
            raise InputError(f"loop rate must be a finite number > 0 Hz, got {rate!r}")
        if isinstance(n_fingers, bool) or not isinstance(n_fingers, int) or not 1 <= n_fingers <= 8:
            raise InputError(f"n_fingers must be an integer in [1, 8], got {n_fingers!r}")
        if not (isinstance(fade, (int, float)) and math.isfinite(fade) and fade >= 0):
            raise InputError(f"fade must be a finite number >= 0 s, got {fade!r}")
        self.make_pipeline = make_pipeline
        self.rate = float(rate)
        self.n_fingers = n_fingers
        self.fade = float(fade)
        #: where finger poses come from: the application's ``fingers`` messages (the simulated device) or a tracker
        self.finger_source = "application"
        self.pipeline: object | None = None
        self.built: BuiltScene | None = None
        self._latest: BuiltScene | None = None  # the last scene prepared (what the next messages refer to)
        self._next_mode = "render"              # the mode once the messages prepared so far are applied
        self._fade_total = self.fade
        self.mode = "render"
        self.session = 0                        # the present session's number (a hello starts the next one)
        self.scenes = 0                         # scenes swapped in so far (the ``scene`` of an acknowledgement)
        self._poses: list = []  # pose updates applied since the last step (loop thread): set at the next tick
        self.poses_applied: dict[str, int] = {}  # pose updates applied in this scene, by object id
        self._acks: list = []
        #: ``on_ack(acks, t)``: called from the loop thread with a tick's scene acknowledgements (the server sends them)
        self.on_ack: Callable[[tuple, float], None] | None = None
        self.heartbeat = 0.25
        self.last_seen = -math.inf
        self.controller: int | None = None
        self._left_at: float | None = -math.inf  # when the controller left (or None while one is connected)
        self._tracker_q = np.array([1.0, 0.0, 0.0, 0.0])
        self._tracker_R = np.eye(3)
        self._tracker_t = np.zeros(3)
        self._fingers_tracker = np.full((n_fingers, 7), np.nan)
        self._fingers = np.full((n_fingers, 7), np.nan)
        self._nan = np.full((n_fingers, 7), np.nan)
        self._wrench = np.zeros(4)
        self._pings: list = []
        self._fault: str | None = None
        self._stopped = True
        self.stats = LoopMeter(rate)  # the paced loop's statistics (control.loop), read live by the sender
        self.ticks = 0
        self.snapshot: Snapshot | None = None
        #: a record (and a new snapshot) every this many ticks, and on every tick that has a ping to answer or a
        #: scene to acknowledge (1: every tick). A record costs 28-45 µs of a 526 µs tick on the project's VM; a
        #: server sets it from its record rate (the state stream is at most 250 Hz), so a state is at most one
        #: record period old (its ``t`` says when)
        self.record_every = 1
        self._last_record = -1

    # ------------------------------------------------------------------------------------------- loop thread

    def apply(self, cid: int, msg: object, now: float) -> None:  # noqa: C901 - one branch per message
        """Apply one prepared message (loop thread).

        Parameters
        ----------
        cid : int
            The client it came from.
        msg : object or None
            From :meth:`prepare`; None: the client left.
        now : float
            Its arrival [s] on the loop's clock.
        """
        if msg is None:
            if cid == self.controller:
                self.controller = None
                self._left_at = now
                p = self.pipeline
                if self.mode == "wrench" and p is not None and not self._stopped:
                    # fade from the present level at once (re-commanding the wrench scaled by the present gain is
                    # continuous: no step up, whatever part of its lifetime the last command had left)
                    p.command_wrench(self._wrench * float(p.gain), lifetime=0.0)
            return
        if isinstance(msg, Ping):
            self._pings.append((cid, msg.id))
            if cid != self.controller:  # an observer's ping is answered; it keeps nobody's session alive
                return
        self.last_seen = now  # any accepted message of the application refreshes its heartbeat (docs/bridge.md)
        if cid == self.controller and self._stopped and self._fault is None and self.pipeline is not None:
            self._enable()  # back after a lapsed heartbeat: the pipeline's soft start and finger fade bring it in
        if isinstance(msg, Ping):
            return
        if isinstance(msg, Hello):
            self.new_session()
            self.controller, self.heartbeat, self._left_at = cid, msg.heartbeat, None
        elif cid != self.controller:
            return  # a message of an application whose session has ended (queued behind its departure)
        elif isinstance(msg, _Prepared):
            self._swap(msg, now, cid)
        elif isinstance(msg, PoseMsg):
            if self.built is not None:
                for u in msg.updates:
                    i = self.built.index.get(u.id)
                    if i is not None and u.id in self.built.kinematic:
                        self._poses.append((i, u.pose, u.velocity, msg.t, u.teleport))
                        self.poses_applied[u.id] = self.poses_applied.get(u.id, 0) + 1
        elif isinstance(msg, FingersMsg):
            for i in range(self.n_fingers):
                p = msg.fingers[i] if i < len(msg.fingers) else None
                self._fingers_tracker[i] = np.nan if p is None else p
            self._fingers = self._world_fingers()
        elif isinstance(msg, FrameMsg):
            self._tracker_R = np.array(msg.rotation, dtype=float)
            self._tracker_q = matrix_to_quat(self._tracker_R)
            self._tracker_t = np.array(msg.translation, dtype=float)
            self._fingers = self._world_fingers()
        elif isinstance(msg, WrenchMsg):
            self._wrench[:] = msg.wrench
            if self.mode == "wrench" and self.pipeline is not None and not self._stopped:
                self.pipeline.command_wrench(self._wrench, lifetime=self.heartbeat)
        elif not isinstance(msg, Heartbeat):
            raise TypeError(f"the bridge core cannot apply a {type(msg).__name__}")

    def new_session(self) -> None:
        """End the present session and start the next from an empty world at zero current (loop thread, at a
        hello): no pipeline, no scene, no fingers, identity tracker frame, render mode, zero wrench; a safety trip
        is cleared with the pipeline that tripped (a new scene builds a fresh one)."""
        self.drop_pipeline()
        self.session += 1
        self.built, self.mode, self._fault = None, "render", None
        self._poses, self._acks, self.poses_applied = [], [], {}
        self._tracker_q, self._tracker_R, self._tracker_t = np.array([1.0, 0.0, 0.0, 0.0]), np.eye(3), np.zeros(3)
        self._fingers_tracker = np.full((self.n_fingers, 7), np.nan)
        self._fingers = self._nan
        self._wrench = np.zeros(4)

    def drop_pipeline(self) -> None:
        """At a new session: close the last session's pipeline (zero current; each scene gets a fresh one)."""
        self.close()

    def _swap(self, prepared: _Prepared, now: float, cid: int | None = None) -> None:
        old = self.pipeline
        if old is not None:
            old.stop()
            old.close()
        self.pipeline = prepared.pipeline
        self.mode = prepared.mode
        self._stopped = False
        self._fault = None
        self._fade_total = float(getattr(self.pipeline, "hold", 0.0)) + float(getattr(self.pipeline, "fade", 0.0)) \
            + 2.0 / self.rate
        self._poses = []  # they referred to the scene before
        if prepared.built is not None:
            self.poses_applied = {}
            self.built = prepared.built
            self.scenes += 1
            self._acks.append((cid, prepared.built.source.seq, self.session, self.scenes, self.fade_in()))
        if self.controller is None or self._fault is not None:
            self._halt()

    def fade_in(self) -> float:
        """How long the force takes from a scene's swap to full strength for a finger seen throughout [s]: each
        scene has a fresh pipeline here, so its whole soft start, or its fade-in from zero gain (one ``fade``),
        whichever is longer, plus a tick.

        Returns
        -------
        float
            [s]; 0 without a pipeline.
        """
        p = self.pipeline
        if p is None:
            return 0.0
        rate = float(getattr(p, "rate", self.rate))
        soft = int(getattr(p, "soft_start_ticks", 0)) / rate
        return max(soft, float(getattr(p, "fade", 0.0))) + 1.0 / rate

    def _enable(self) -> None:
        p = self.pipeline
        if p is not None and self._stopped and getattr(p, "state", None) is not None and p.state.value == "homed":
            p.enable()
        self._stopped = p is None

    def _halt(self) -> None:
        if self.pipeline is not None and not self._stopped:
            self.pipeline.stop()
        self._stopped = True

    def _world_fingers(self) -> np.ndarray:
        """The application's tracker-frame finger poses in the world (world_from_tracker applied), as a new array
        (computed when they or the frame change, not every tick; never written afterwards, so snapshots share it)."""
        f = np.empty((self.n_fingers, 7))
        src = self._fingers_tracker
        for i in range(self.n_fingers):
            if np.isnan(src[i, 0]):
                f[i] = np.nan
                continue
            f[i, 0:3] = self._tracker_R @ src[i, 0:3] + self._tracker_t
            f[i, 3:7] = quat_multiply(self._tracker_q, src[i, 3:7])
        return f

    def tick(self, now: float, late: float = 0.0) -> Snapshot:
        """One haptic tick (loop thread): move the kinematic objects, step the pipeline, publish the snapshot.

        Parameters
        ----------
        now : float
            The loop's clock [s].
        late : float
            How late the tick started [s] (for the statistics).

        Returns
        -------
        Snapshot
            Also published as :attr:`snapshot`.
        """
        self.ticks += 1  # (the paced loop counts the tick in self.stats, its meter)
        p = self.pipeline
        if p is None:
            return self.publish(now, None, self._nan)
        fingers = self.inputs(p, now, self._fingers)
        want = (self.record_every <= 1 or self._pings or self._acks or self.snapshot is None
                or self.snapshot.session != self.session or self.ticks - self._last_record >= self.record_every)
        rec = p.step(fingers, record=bool(want))  # the pipeline keeps its own time (simulated time on the sim backend)
        if not want:
            if p.fault is not None and self._fault is None:  # latched on its tick, published with the next record
                self._fault = p.fault
                self._halt()
            return self.snapshot
        self._last_record = self.ticks
        return self.publish(now, rec, fingers)

    def alive(self, now: float) -> bool:
        """Whether the controlling application's heartbeat is live.

        Parameters
        ----------
        now : float
            The loop's clock [s].

        Returns
        -------
        bool
            An application controls the device and its last message came within its heartbeat.
        """
        return self.controller is not None and now - self.last_seen <= self.heartbeat

    def inputs(self, p: object, now: float, fingers: np.ndarray) -> np.ndarray:
        """Before a pipeline step (loop thread): stop a faded pipeline, move the kinematic objects to the pose
        their tracks show now, and choose the fingers the step gets.

        Parameters
        ----------
        p : HapticPipeline
            The pipeline about to step.
        now : float
            The loop's clock [s].
        fingers : numpy.ndarray (n, 7)
            World-frame finger poses from the finger source (the application's or a tracker's).

        Returns
        -------
        numpy.ndarray (n, 7)
            ``fingers`` while the application's heartbeat is live and the bridge renders, else all NaN (not seen:
            the pipeline's hold and fade bring the force to zero).
        """
        alive = self.alive(now)
        if not alive and not self._stopped:
            gone_since = self._left_at if self._left_at is not None else self.last_seen + self.heartbeat
            if now - gone_since > min(self.fade, self._fade_total) or getattr(p, "gain", 1.0) <= 0.0:
                self._halt()  # faded: zero current, until the application's next message
                # the lapsed commands end with the fade: back, the application sends its fingers anew
                if self._fingers is not self._nan:
                    self._fingers_tracker = np.full((self.n_fingers, 7), np.nan)
                    self._fingers, self._wrench = self._nan, np.zeros(4)
        if self.mode != "render" or self.built is None:
            return self._nan
        if self._poses and self.placeable(p):
            poses, self._poses = self._poses, []
            for i, pose, velocity, stamp, teleport in poses:
                # the pipeline's track owns the motion between updates (and the teleports)
                p.set_object_pose(i, pose, velocity, stamp=stamp, teleport=teleport)
        return fingers if alive else self._nan

    def placeable(self, p: object) -> bool:
        """Whether the objects of :attr:`built` may be placed in ``p`` now (always here: each scene has its own
        pipeline; a core that swaps scenes inside one pipeline says whether that pipeline renders this scene).

        Parameters
        ----------
        p : HapticPipeline

        Returns
        -------
        bool
        """
        return True

    def publish(self, now: float, rec: object | None, fingers: np.ndarray) -> Snapshot:
        """After a pipeline step (loop thread): latch a fault, work out the device's state, publish the snapshot.

        Parameters
        ----------
        now : float
            The loop's clock [s].
        rec : TickRecord or None
            The step's record (None: no pipeline).
        fingers : numpy.ndarray (n, 7)
            The fingers the step got.

        Returns
        -------
        Snapshot
            Also published as :attr:`snapshot` (one reference assignment: the sender thread reads it whole).
        """
        p = self.pipeline
        state = DeviceState.IDLE
        gain = 0.0
        if p is not None and rec is not None:
            if rec.fault is not None and self._fault is None:
                self._fault = rec.fault
                self._halt()
            gain = float(getattr(p, "gain", 1.0))
            state = self.device_state(now, gain)
        pings = self.take_pings()
        acks, self._acks = (tuple(self._acks), []) if self._acks else ((), self._acks)
        if acks and self.on_ack is not None:
            self.on_ack(acks, now)
        snap = Snapshot(self.ticks, now, rec, fingers, state.value, self.mode, gain, pings,
                        self.built.dynamic if self.built is not None else (), self.stats, acks, self.session)
        self.snapshot = snap
        return snap

    def take_pings(self) -> tuple:
        """The pings applied since the last call (loop thread). The server's loop answers them at the start of the
        tick, after applying the messages that came before them and before stepping the pipeline: a pong then
        says the loop has everything the application sent before its ping; the step that renders with it follows.

        Returns
        -------
        tuple
            (client id, ping id) pairs, oldest first.
        """
        pings, self._pings = tuple(self._pings), []
        return pings

    def device_state(self, now: float, gain: float) -> DeviceState:
        """What the device is doing (the ``device.state`` of a state message).

        Parameters
        ----------
        now : float
            The loop's clock [s].
        gain : float
            The pipeline's fade gain, 0 to 1.

        Returns
        -------
        DeviceState
        """
        if self._fault is not None:
            return DeviceState.FAULT
        alive = self.alive(now)
        if self._stopped or (not alive and gain <= 0.0):  # stopped, or faded out (a run's device stays enabled)
            return DeviceState.IDLE
        return DeviceState.RUNNING if alive else DeviceState.FADING

    def fault(self, text: str) -> None:
        """Record a fault of the bridge itself and stop the device (zero current).

        Parameters
        ----------
        text : str
            What failed (shown as the state's ``fault``).
        """
        self._fault = text
        self._halt()

    def close(self) -> None:
        """Zero current and close the pipeline (idempotent)."""
        p, self.pipeline = self.pipeline, None
        if p is not None:
            try:
                p.stop()
            finally:
                p.close()
        self._stopped = True

    # ------------------------------------------------------------------------------------------- messages out

    def state_message(self, snap: Snapshot, seq: int, errors: dict) -> dict:
        """The ``state`` message of a snapshot (schema: docs/bridge-schema.json).

        Parameters
        ----------
        snap : Snapshot
        seq : int
            The message's number on its connection.
        errors : dict
            That connection's refused messages by error code.

        Returns
        -------
        dict
            Plain data, non-finite numbers as None.
        """
        return state_message(snap, seq, errors, self._fault)
