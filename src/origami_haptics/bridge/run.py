"""The bridge inside ``ohd run``: an application's scene rendered by the run's own pipeline (any backend), through
the run's real-time loop, without re-homing.

``ohd bridge`` (:mod:`simulated`) owns its loop thread and gives every scene a fresh pipeline. A run has one
pipeline (the homed, enabled :class:`~origami_haptics.device.device.Device`) and one loop
(:class:`~origami_haptics.device.loop.RealTimeLoop`); :class:`RunBridge` serves the network without a loop thread
of its own and hands the run's loop a finger source (:meth:`RunBridge.wrap`) that does the bridge's part of each
tick, in the loop thread, between two pipeline steps.

How the application's messages reach the pipeline — two ways, each for a reason:

* **Everything but a scene** (poses of kinematic objects, fingers, the frame, heartbeats, pings, departures) is
  checked by the network process, read from its pipe by the loop thread at the start of its tick hook (:meth:`BridgeServer.pump`) and checked against the scene; the loop thread drains at most ``inbox_per_tick`` of them at the start
  of its tick hook, between two steps, and only the loop thread touches the pipeline's objects
  (``set_object_pose``) and the fingers it steps with. The pipeline is not thread-safe and these are cheap (µs).
* **A scene** is built in the server's builder thread (:func:`~origami_haptics.bridge.scene.build_scene`), then handed to
  :meth:`HapticPipeline.set_world` there too, which builds and warms the new rendered scene (milliseconds: far
  longer than a tick, so it must not run in the loop thread, where it would be an overrun, or trip the gap rule on
  the real device) and swaps it in with one reference assignment, so a step sees the old scene or the new one.
  Only then is the scene's map of object ids queued for the loop. Two guards keep the loop from placing an object of
  one scene in another: the hook places objects only while the builder thread is not swapping (a lock the hook
  tries without waiting: it skips the placements of a tick rather than wait), and only when the pipeline renders the
  world its object map belongs to (identity), so between the swap and the map's arrival nothing is placed.

Safety: the application's heartbeat is a command lifetime. Once the application has sent a scene, the fingers the
pipeline steps with (the application's ``fingers``, or the run's ``--tracker``) are handed over only while a message
came within the heartbeat; otherwise, and at once after a disconnect, they are handed over as not seen, and the
pipeline's own rule (hold ``--hold``, then fade over ``--fade``) brings the rendered force to zero without a step.
The device stays enabled, holding the tactor at its neutral pose (no force on the finger); the run's lifecycle
(homing, enable, the safety supervisor, the stop at zero current) stays the run's. Before any scene came from an
application, the run renders its own ``--scene`` (if any) with its tracker, as without the bridge.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from origami_haptics.bridge.core import BridgeCore, _Prepared
from origami_haptics.bridge.scene import build_scene
from origami_haptics.bridge.schema import (ErrorCode, FingersMsg, FrameMsg, Heartbeat, Hello, Limits, ModeMsg,
                                           SceneMsg)
from origami_haptics.errors import BridgeProtocolError, InputError

__all__ = ["LoopCore", "RunBridge"]


class LoopCore(BridgeCore):
    """A bridge core for one long-lived pipeline ticked by someone else's loop (see the module docstring).

    Parameters
    ----------
    pipeline : HapticPipeline
        Homed and enabled, rendering a world (an empty one will do): scenes replace it through ``set_world``.
    n_fingers : int
        Fingers the application reports (finger 0 wears the device).
    tracked : bool
        The fingers come from the run's tracker: ``fingers`` and ``frame`` messages are refused.
    """

    def __init__(self, pipeline: object, *, n_fingers: int = 1, tracked: bool = False) -> None:
        if getattr(pipeline, "world", None) is None:
            raise InputError("the bridge in a run needs a pipeline that renders a world (give it an empty Scene)")
        rate = float(pipeline.rate)
        super().__init__(lambda world: pipeline, rate=rate, n_fingers=n_fingers,
                         fade=float(pipeline.hold) + float(pipeline.fade) + 2.0 / rate)
        self.pipeline = pipeline
        self._stopped = False  # the run owns the lifecycle: this core never stops nor enables the device
        self.finger_source = "tracker" if tracked else "application"
        self.swap_lock = threading.Lock()
        self._rendered: object | None = None  # the pipeline's world for the scene of self.built
        self._own_world = pipeline.world  # what the run renders outside an application's session

    # ------------------------------------------------------------------------------------------- builder thread

    def prepare(self, msg: object) -> object:
        """As :meth:`BridgeCore.prepare`; a scene is swapped into the pipeline here; no direct wrench mode; with a
        tracker, no ``fingers`` or ``frame`` messages.

        Parameters
        ----------
        msg : object
            A message from :func:`schema.decode`.

        Returns
        -------
        object
            What :meth:`apply` takes.

        Raises
        ------
        BridgeProtocolError
            As :meth:`BridgeCore.prepare`, and ``bad_value`` for what a run does not take.
        """
        if isinstance(msg, Hello) and self._latest is not None:
            # a new session starts from the run's own world, not the last application's (the builder thread:
            # hellos are heavy, :mod:`inbound`)
            from dataclasses import replace

            from origami_haptics.haptics.bodies import World

            w = self._own_world  # afresh: a rendered world holds its fingers and its bodies' motion
            with self.swap_lock:
                self.pipeline.set_world(World(w.grounded, [replace(b) for b in w.bodies], gravity=w.gravity))
        if isinstance(msg, ModeMsg):
            if msg.mode == "wrench":
                raise BridgeProtocolError(ErrorCode.BAD_VALUE.value, "direct wrench mode is not available in ohd run: "
                                                                     "the run renders the application's scene")
            return Heartbeat()
        if self.finger_source == "tracker" and isinstance(msg, (FingersMsg, FrameMsg)):
            raise BridgeProtocolError(ErrorCode.BAD_VALUE.value, "this run reads its fingers from its tracker "
                                                                 "(--tracker, frames from --frames): no fingers or frame")
        return super().prepare(msg)

    def prepare_scene(self, msg: SceneMsg) -> _Prepared:
        """Build the scene and swap it into the pipeline (the server's builder thread; see the module docstring).

        Parameters
        ----------
        msg : SceneMsg

        Returns
        -------
        object
            The scene's object map and the world the pipeline now renders, for :meth:`apply`.

        Raises
        ------
        BridgeProtocolError
            ``bad_value`` (the haptics loaders refuse an object) or ``scene`` (the pipeline refuses the scene).
        """
        built = build_scene(msg, self.rate)
        p = self.pipeline
        with self.swap_lock:
            try:
                p.set_world(built.world)
            except ValueError as exc:
                raise BridgeProtocolError(ErrorCode.SCENE.value, f"the renderer refuses the scene: {exc}") from None
            rendered = p.world
        self._latest = built
        return _Prepared(built, p, "render", rendered)

    # ------------------------------------------------------------------------------------------- loop thread

    def _swap(self, prepared: _Prepared, now: float, cid: int | None = None) -> None:
        self.built, self._rendered, self.mode, self._poses = prepared.built, prepared.rendered, "render", []
        self.poses_applied = {}
        self.scenes += 1
        self._acks.append((cid, prepared.built.source.seq, self.session, self.scenes, self.fade_in()))

    def fade_in(self) -> float:
        """A scene swapped into the run's pipeline fades in from zero over its ``fade`` (the run's soft start is
        long over) [s], plus a tick.

        Returns
        -------
        float
        """
        p = self.pipeline
        return float(p.fade) + 1.0 / float(p.rate)

    def drop_pipeline(self) -> None:
        """At a new session: the pipeline is the run's and stays; the world it renders was set back to the run's own
        in :meth:`prepare` (the hello's, off the loop thread)."""
        self._rendered = None

    def _enable(self) -> None:
        pass  # the run enabled the device, with its soft start; the pipeline fades fingers back in by itself

    def _halt(self) -> None:
        pass  # the force is faded by handing the fingers over as not seen; zero current is the run's to write

    def placeable(self, p: object) -> bool:
        """Whether the pipeline renders the world of :attr:`built` (not the one before, nor one after).

        Parameters
        ----------
        p : HapticPipeline

        Returns
        -------
        bool
        """
        return self._rendered is not None and p.world is self._rendered

    def inputs(self, p: object, now: float, fingers: np.ndarray) -> np.ndarray:
        """As :meth:`BridgeCore.inputs`, but before any application scene the run's own fingers pass unchanged,
        and a tick during a scene swap places no objects.

        Parameters
        ----------
        p : HapticPipeline
        now : float
            The bridge's clock [s].
        fingers : numpy.ndarray (n, 7)
            World-frame finger poses (the application's or the tracker's).

        Returns
        -------
        numpy.ndarray (n, 7)
        """
        if self.built is None:
            return fingers
        if not self.swap_lock.acquire(blocking=False):
            # the builder thread is swapping a scene in: the object map may be the old scene's
            return fingers if self.alive(now) else self._nan
        try:
            return super().inputs(p, now, fingers)
        finally:
            self.swap_lock.release()

    def close(self) -> None:
        """Forget the pipeline (the run closes its device, at zero current)."""
        self.pipeline = None


class RunBridge:
    """The bridge served from ``ohd run`` (see the module docstring).

    Parameters
    ----------
    pipeline : HapticPipeline
        The run's device, homed and enabled, rendering a world.
    host, port, token, limits, allow_origins
        As :class:`~origami_haptics.bridge.server.BridgeServer` (loopback; a network address needs a token).
    n_fingers : int
        Fingers the application reports.
    tracked : bool
        The run's tracker gives the fingers (:meth:`wrap` gets a source).
    record_rate : float
        Pipeline records taken for the state stream per second [Hz] (each costs tens of µs in the loop; a ping
        takes one at once).
    inbox_per_tick : int
        Most messages applied in one tick.
    """

    def __init__(self, pipeline: object, *, host: str = "127.0.0.1", port: int = 8765, token: str | None = None,
                 limits: Limits = Limits(), n_fingers: int = 1, tracked: bool = False, record_rate: float = 250.0,
                 inbox_per_tick: int = 16, allow_origins: tuple = ()) -> None:
        from origami_haptics.bridge.server import BridgeServer

        if not (math.isfinite(record_rate) and record_rate > 0):
            raise InputError(f"record_rate must be a finite number > 0 Hz, got {record_rate!r}")
        self.pipeline = pipeline
        self.core = LoopCore(pipeline, n_fingers=n_fingers, tracked=tracked)
        self.server = BridgeServer(self.core, host=host, port=port, token=token, limits=limits, loop=False,
                                   inbox_per_tick=inbox_per_tick, allow_origins=allow_origins)
        self.every = max(1, int(self.core.rate // record_rate))
        self._t0 = time.perf_counter()
        self._last_record = -self.every
        self._last_t = -math.inf
        self._handed = self.core._nan

    @property
    def address(self) -> str:
        """``ws://host:port`` once started."""
        return self.server.address

    def start(self) -> str:
        """Listen (the network process).

        Returns
        -------
        str
            :attr:`address`.
        """
        return self.server.start()

    def close(self) -> None:
        """Close every connection and stop the network process (the run's device is the run's to close)."""
        self.server.stop()

    def wrap(self, source: object | None = None) -> object:
        """The run loop's finger source with the bridge's part of the tick.

        Parameters
        ----------
        source : callable, optional
            The run's own source ``source(pipe, t)`` (a tracker) → world-frame finger poses (n, 7), rows of
            x, y, z [m], qw, qx, qy, qz; None: the application's ``fingers`` messages.

        Returns
        -------
        callable
            ``f(pipe, t)`` → finger poses for this tick (``t`` [s], the loop's time, is passed on to ``source``).
        """
        def with_bridge(pipe, t):  # noqa: ANN001, ANN202 - RealTimeLoop's source signature
            tracked = source(pipe, t) if source is not None else None
            return self.tick(pipe, tracked)

        return with_bridge

    def tick(self, pipe: object, tracked: np.ndarray | None = None) -> np.ndarray:
        """The bridge's part of one tick (loop thread, before the pipeline's step).

        1. apply the waiting messages (between the last step and the next);
        2. publish the last step's record for the state stream when one is due (``record_rate``) or a ping waits
           (its pong then leaves at once, through the network process);
        3. move the kinematic objects and choose the fingers (the heartbeat rule).

        Parameters
        ----------
        pipe : HapticPipeline
            The pipeline about to step.
        tracked : numpy.ndarray (n, 7), optional
            The tracker's world-frame finger poses (None: the application's).

        Returns
        -------
        numpy.ndarray (n, 7)
            The fingers to step with.
        """
        core, server = self.core, self.server
        now = time.perf_counter() - self._t0
        core.ticks += 1  # (the run's paced loop counts the tick in core.stats, its meter: cli passes it on)
        server.pump()
        for _ in range(server.inbox_per_tick):
            item = server.take()
            if item is None:
                break
            cid, msg, t_arr = item
            core.apply(cid, msg, t_arr - self._t0)
        if core._pings or core.ticks - self._last_record >= self.every:
            self._last_record = core.ticks
            server.answer(core.publish(now, pipe.snapshot(), self._handed))
        self._handed = core.inputs(pipe, now, core._fingers if tracked is None else tracked)
        return self._handed
