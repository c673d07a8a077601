"""The interactive demos: a paced haptic loop that moves the virtual finger where the page asks, through the one
haptic pipeline, and feeds the view.

The loop runs in the caller's thread (the main thread for ``ohd demo --interactive``) at the pipeline's rate, in
real time: each tick reads the newest sanitised target from the view (a shared-memory read), steps the pipeline,
offers the record to the view's channel (a clock read, and at 30–60 Hz a pack into shared memory) and sleeps until
the next tick. Nothing in it waits for the view. The view process can die or hang without the loop noticing more
than stale targets (the pipeline's own heartbeat then fades the force out, since the finger is still sent).

Scenes: :func:`surface_spec` (the surface demo's block, docs/device-facts.md §6: 500 N/m, static friction 2.0,
dynamic 1.8) and :func:`pick_spec` (the pick demo's block on the ground, gripped by index finger and thumb).
"""

from __future__ import annotations

import math
import time
from collections import deque
from typing import Callable

import numpy as np

from origami_haptics._util.rotations import matrix_to_quat
from origami_haptics.control.loop import LoopMeter, LoopStats, PacedLoop
from origami_haptics.view.spec import SceneSpec, spec_from_world
from origami_haptics.errors import InputError

__all__ = ["InteractiveSession", "surface_world", "surface_spec", "pick_world", "pick_spec",
           "finger_rows"]

# the pick demo's finger orientations (pads toward the block; as experiments.demos.run_pick_demo)
_R_INDEX = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
_R_THUMB = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def surface_world() -> object:
    """The surface demo's scene: a grounded block, top face at z = 0 (as experiments.demos.run_surface_demo).

    Returns
    -------
    haptics.rendering.Scene
        A 120 × 120 × 40 mm block (stiffness 500 N/m, friction coefficients 2.0 / 1.8).
    """
    from origami_haptics.haptics.rendering import Box, Material, Scene

    m = Material(stiffness=500.0, static_friction=2.0, dynamic_friction=1.8)
    return Scene((Box((0.0, 0.0, -0.02), (0.06, 0.06, 0.02), material=m, name="block"),))


def surface_spec(world: object | None = None, **kw: object) -> SceneSpec:
    """The view of the surface demo with the finger handle.

    Parameters
    ----------
    world : haptics.rendering.Scene or haptics.bodies.World, optional
        Default: :func:`surface_world`.
    **kw : object
        Override :class:`SceneSpec` fields (units as there).

    Returns
    -------
    SceneSpec
    """
    args = dict(interactive=True, title="ohd demo surface", lower=np.array([-0.055, -0.055, -0.004]),
                upper=np.array([0.055, 0.055, 0.05]), start=np.array([0.0, 0.0, 0.014]))
    args.update(kw)
    return spec_from_world(surface_world() if world is None else world, **args)  # type: ignore[arg-type]


def pick_world() -> object:
    """The pick demo's world: ground plane and a 50 g block (as experiments.demos.run_pick_demo).

    Returns
    -------
    haptics.bodies.World
    """
    from origami_haptics.haptics.bodies import RigidBody, World
    from origami_haptics.haptics.rendering import Box, Material, Plane

    mat = Material(stiffness=500.0, static_friction=2.0, dynamic_friction=1.8)
    block = RigidBody(Box((0.0, 0.0, 0.02), (0.02, 0.015, 0.02), material=mat, name="block"), mass=0.05)
    return World((Plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), material=mat, name="ground"),), (block,))


def pick_spec(world: object | None = None, **kw: object) -> SceneSpec:
    """The view of the pick demo: the handle moves the grip centre, the slider opens and closes the grip.

    Parameters
    ----------
    world : haptics.bodies.World, optional
        Default: :func:`pick_world`.
    **kw : object
        Override :class:`SceneSpec` fields (units as there).

    Returns
    -------
    SceneSpec
    """
    q = matrix_to_quat(np.stack([_R_INDEX, _R_THUMB]))
    args = dict(interactive=True, title="ohd demo pick", n_fingers=2, grip=True, finger_quat=q,
                lower=np.array([-0.06, -0.06, 0.005]), upper=np.array([0.06, 0.06, 0.09]),
                start=np.array([0.008, 0.0, 0.02]), grip_range=(0.02, 0.1), grip_start=0.09)
    args.update(kw)
    return spec_from_world(pick_world() if world is None else world, **args)  # type: ignore[arg-type]


def finger_rows(spec: SceneSpec, pose: np.ndarray, grip: float) -> np.ndarray:
    """Finger poses (n_fingers, 7) for the pipeline from the handle's target (7,) and the grip [m].

    One finger: the target itself. Grip (two fingers): index at +y, thumb at −y of the target by half the grip,
    each with its fixed orientation (the handle's rotation is disabled in the pick demo).

    Parameters
    ----------
    spec : SceneSpec
        Gives ``grip`` and the fingers' fixed orientations.
    pose : numpy.ndarray, shape (7,)
        Handle target x, y, z [m], qw, qx, qy, qz (dimensionless).
    grip : float
        Grip aperture [m].

    Returns
    -------
    numpy.ndarray, shape (n_fingers, 7)
        Finger poses x, y, z [m], qw, qx, qy, qz.
    """
    if not spec.grip:
        return np.asarray(pose, dtype=float).reshape(1, 7)
    c = np.asarray(pose[:3], dtype=float)
    off = np.array([0.0, grip / 2, 0.0])
    return np.stack([np.concatenate([c + off, spec.finger_quat[0]]), np.concatenate([c - off, spec.finger_quat[1]])])


class InteractiveSession:
    """The haptic loop of an interactive demo (see the module docstring).

    Parameters
    ----------
    pipeline : HapticPipeline-like — ``step(fingers (n, 7)) -> TickRecord``
    spec : SceneSpec — the scene shown (its ``start``, ``grip_start`` give the first target)
    view : object with ``frames`` (FrameChannel) and ``inputs`` (InputChannel), e.g. a ViewProcess; or None
    rate : float [Hz] — loop rate (the pipeline's)
    keep : int — how many recent TickRecords to keep in :attr:`records` (the session's log)
    window : int — ticks kept for the loop's statistics and :attr:`view_cost`

    Attributes
    ----------
    view_cost : numpy.ndarray [s] — time the view's part of each tick took, for the last ticks (a ring indexed by
        tick number modulo its size; zero where no view was attached)
    """

    def __init__(self, pipeline: object, spec: SceneSpec, view: object | None, *, rate: float, keep: int = 20000,
                 window: int = 4096) -> None:
        self.pipeline = pipeline
        self.spec = spec
        self.view = view
        # the one paced loop's statistics (control.loop), over the last `window` ticks
        self.meter = LoopMeter(rate, capacity=window)
        self.rate = float(rate)
        self.records: deque = deque(maxlen=keep)
        self.target = np.concatenate([spec.start, [1.0, 0.0, 0.0, 0.0]])  # no twist yet
        self.grip = float(spec.grip_start)
        self.fingers = finger_rows(spec, self.target, self.grip)
        self._loop: PacedLoop | None = None
        self._stopped = False
        # the statistics (a partition of the jitter window, ~25 µs) at 2 Hz: often enough to read, rare in the loop
        self._stats_every = max(1, int(rate / 2))
        # what the view costs the loop's thread, per tick [s] (reading the page's target, the statistics, offering
        # the frame): the direct part of the view's interference, apart from the scheduler's
        self.view_cost = np.zeros(window)

    def stop(self) -> None:
        """Ask :meth:`run` to end after the current tick."""
        self._stopped = True
        loop = self._loop
        if loop is not None:
            loop.stop("stopped")

    def _fingers_from_view(self) -> bool:
        got = self.view.inputs.latest()
        if got is None:
            return False
        pose, grip = got
        self.target, self.grip = pose, grip
        self.fingers = finger_rows(self.spec, pose, grip)
        return True

    def run(self, duration: float | None = None, on_tick: Callable[[object], None] | None = None) -> LoopStats:
        """Run the loop until :meth:`stop`, ``duration`` of wall time, or a pipeline fault.

        Parameters
        ----------
        duration : float, optional
            Wall time [s]; None: until stopped or faulted.
        on_tick : callable, optional
            ``on_tick(record)`` with each tick's TickRecord, in the loop.

        Returns
        -------
        LoopStats
        """
        if duration is not None and not (math.isfinite(duration) and duration > 0):
            raise InputError(f"duration must be a finite number > 0 s, got {duration!r}")
        hook = _ViewHook(self) if self.view is not None else None

        def step(t: float, late: float) -> str | None:
            rec = self.pipeline.step(self.fingers)
            self.records.append(rec)
            if hook is not None:
                hook.rec = rec
            if on_tick is not None:
                on_tick(rec)
            return rec.fault if rec is not None and rec.fault is not None else None

        self._loop = loop = PacedLoop(self.rate, step, hooks=() if hook is None else (hook,), meter=self.meter)
        if self._stopped:
            loop.stop("stopped")
        try:
            return loop.run(duration)
        finally:
            self._loop = None

    def stats(self) -> LoopStats:
        """The loop's statistics over the recent window (cheap enough to call while it runs).

        Returns
        -------
        LoopStats
        """
        return self.meter.live()


class _ViewHook:
    """The view's hook on the paced loop (:mod:`control.loop`): before the step the page's newest target (a
    shared-memory read), after it the frame offered to the view (a clock read; at 30–60 Hz a pack into shared
    memory) and the statistics at 2 Hz. Its own time per tick goes into the session's ``view_cost``."""

    name = "live view"
    budget = 50e-6

    def __init__(self, session: InteractiveSession) -> None:
        self.s = session
        self.rec = None
        self.quats = session.fingers[:, 3:7]
        self.stats = session.meter.live()
        self.cost = 0.0

    def before(self, t: float) -> None:
        c0 = time.perf_counter()
        if self.s._fingers_from_view():
            self.quats = self.s.fingers[:, 3:7]
        self.cost = time.perf_counter() - c0

    def after(self, t: float) -> None:
        c0 = time.perf_counter()
        s = self.s
        n = s.meter.ticks
        if n % s._stats_every == 0:
            self.stats = s.meter.live()
        s.view.frames.offer(self.rec, self.quats, self.stats)
        s.view_cost[n % s.view_cost.size] = self.cost + (time.perf_counter() - c0)
