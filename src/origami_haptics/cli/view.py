"""Helpers the other command modules call for the live view: ``--host/--port`` options, the interactive demos
(``ohd demo surface|pick --interactive``) and ``ohd replay LOG --view``. Heavy imports stay inside the functions."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
from typing import Iterator

from origami_haptics.errors import OrigamiHapticsError

__all__ = ["view_opts", "view_access", "run_interactive_demo", "replay_in_view", "attach_run_view", "SimPacer",
           "TOKEN_ENV"]

_LOOPBACK = ("127.0.0.1", "localhost", "::1")
TOKEN_ENV = "OHD_VIEW_TOKEN"


class _Terminated(KeyboardInterrupt):
    """SIGTERM while a view is served: handled as Ctrl-C, so that the view process and its shared memory are
    closed (killed by the default action, the process leaves semaphores and shared memory behind)."""


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Within: SIGTERM raises :class:`_Terminated` (a KeyboardInterrupt) in the main thread; restored after."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _raise(*_: object) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # once: a second SIGTERM must not cut the clean-up short
        raise _Terminated()

    old = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def view_opts(sp: argparse.ArgumentParser, *, duration: bool = True) -> None:
    """The options of every command that serves the view (``duration``: add ``--duration``, for commands that
    have none of their own).

    Parameters
    ----------
    sp : argparse.ArgumentParser
        The command's parser.
    duration : bool
        Add ``--duration`` [s].
    """
    sp.add_argument("--host", default="127.0.0.1",
                    help="address the view binds (default 127.0.0.1, this machine only). Another address needs "
                         f"--token (or ${TOKEN_ENV}, or --new-token): the page is then served through a proxy that "
                         "refuses every request without the token (viser itself has no authentication)")
    sp.add_argument("--token", metavar="TOKEN",
                    help=f"shared token the page must carry (16-256 URL-safe characters; default ${TOKEN_ENV}). "
                         "viser's own port stays on 127.0.0.1 without one: it does not keep out users of this machine")
    sp.add_argument("--new-token", action="store_true", help="make a random token (printed once, in the address)")
    sp.add_argument("--port", type=int, default=8080, help="view port (default 8080; the next free one is taken if "
                                                           "busy; 0: any free port)")
    if duration:
        sp.add_argument("--duration", type=float, metavar="S", help="serve this long, then end (default: until Ctrl-C)")


def view_access(args: argparse.Namespace) -> tuple[str, str | None]:
    """The bind address and the token: a non-loopback ``--host`` needs a token (``--token``, ``$OHD_VIEW_TOKEN`` or
    ``--new-token``), and gets a warning on stderr that the token travels in clear text.

    Parameters
    ----------
    args : argparse.Namespace
        The command's arguments (``host``, ``port``, ``token``, ``new_token`` are read).

    Returns
    -------
    host : str
        The address to bind.
    token : str or None
        The shared token, or None (loopback without a token).
    """
    import os

    from origami_haptics.view.proxy import check_token, new_token

    host = args.host
    if not (0 <= args.port <= 65535):
        raise OrigamiHapticsError(f"--port must be in [0, 65535], got {args.port}")
    token = getattr(args, "token", None) or os.environ.get(TOKEN_ENV) or None
    if getattr(args, "new_token", False):
        if token is not None:
            raise OrigamiHapticsError(f"give --token (or ${TOKEN_ENV}) or --new-token, not both")
        token = new_token()
    if token is None and host not in _LOOPBACK:
        raise OrigamiHapticsError(f"--host {host} exposes the view to the network and needs --token TOKEN (or "
                                  f"${TOKEN_ENV}, or --new-token to make one): viser has no authentication")
    if token is not None:
        try:
            check_token(token)
        except ValueError as exc:
            raise OrigamiHapticsError(f"--token: {exc}") from None
    if host not in _LOOPBACK:
        print(f"ohd: WARNING: the view binds {host}:{args.port}: whoever has the token can watch the run and, in the "
              "interactive demos, move the virtual finger. The page is plain HTTP, so the token can be read by anyone "
              "who can watch the network: use a trusted lab network (or an SSH tunnel to 127.0.0.1 instead).",
              file=sys.stderr)
    return host, token


def run_interactive_demo(args: argparse.Namespace, model: object) -> int:
    """``ohd demo surface|pick --interactive``: the virtual finger on a transform handle, through the haptic
    pipeline on the simulated device, until Ctrl-C (or ``--duration``).

    Parameters
    ----------
    args : argparse.Namespace
        The command's arguments (``which``, ``feedforward``, ``host``, ``port``, ``duration`` [s]).
    model : DeviceModel
        The device.

    Returns
    -------
    int
        Exit status (0).
    """
    from origami_haptics.sim import simulated_pipeline
    from origami_haptics.view.process import ViewProcess
    from origami_haptics.view.session import InteractiveSession, pick_spec, pick_world, surface_spec, surface_world

    host, token = view_access(args)
    world = surface_world() if args.which == "surface" else pick_world()
    spec = surface_spec(world) if args.which == "surface" else pick_spec(world)
    pipe = simulated_pipeline(model, world, feedforward=args.feedforward)
    session = InteractiveSession(pipe, spec, None, rate=pipe.rate)
    pipe.step(session.fingers)  # the first calls compile: before the clock starts
    with _sigterm_as_interrupt():  # from before the view exists: a SIGTERM at any moment frees it
        view = ViewProcess(spec, host=host, port=args.port, token=token)
        try:
            session.view = view
            print(f"ohd demo {args.which} --interactive: open {view.url} in a browser\n"
                  "  drag the handle: its arrows and squares move the finger, "
                  + ("the grip slider opens and closes index finger and thumb" if spec.grip else
                     "its rings twist it (only the turn about the finger axis counts)") +
                  "; keys W/S/A/D/R/F move 1 mm" + ("" if spec.grip else ", Q/E twist 5°") + ". Ctrl-C ends.",
                  flush=True)
            stats = session.run(getattr(args, "duration", None))
        except KeyboardInterrupt:
            stats = session.stats()
        finally:
            pipe.stop()
            view.close()
    c = view.inputs.counters
    print(f"{stats.ticks} ticks at {stats.nominal_rate:.0f} Hz ({stats.rate:.0f} Hz achieved): {stats.overruns} "
          "overruns, p99 jitter "
          f"{stats.jitter_p99 * 1e6:.0f} µs; view frames {view.frames.sent}; page input {c.get('accepted', 0)} "
          f"accepted, {c.get('nonfinite', 0)} non-finite refused, {c.get('clipped', 0)} clipped, "
          f"{c.get('flooded', 0)} dropped as flood")
    return 0


def replay_in_view(args: argparse.Namespace, columns: dict) -> int:
    """``ohd replay LOG --view``: the log in the view with a time slider, until Ctrl-C.

    Parameters
    ----------
    args : argparse.Namespace
        The command's arguments (``log``, ``scene``, ``host``, ``port``, ``duration`` [s]).
    columns : dict
        The run log's columns by name, in the log's SI units.

    Returns
    -------
    int
        Exit status (0).
    """
    from origami_haptics.view.replay import ReplayView, replay_columns
    from origami_haptics.view.spec import SceneSpec

    host, token = view_access(args)
    spec = SceneSpec((), title=f"ohd replay {args.log}")
    if getattr(args, "scene", None):
        from origami_haptics.haptics.bodies import load_world
        from origami_haptics.view.spec import spec_from_world

        spec = spec_from_world(load_world(args.scene), title=f"ohd replay {args.log}")
    try:
        rv = ReplayView(columns, spec, host=host, port=args.port, token=token)
    except ValueError as exc:
        raise OrigamiHapticsError(f"{args.log}: {exc}") from None
    have = replay_columns(columns)
    missing = [g for g, ok in have.items() if not ok]
    print(f"ohd replay --view: open {rv.url} (time slider, tick 'play'); "
          + (f"the log has no {', '.join(missing)}: shown as not seen / zero. " if missing else "") + "Ctrl-C ends.",
          flush=True)
    try:
        with _sigterm_as_interrupt():
            rv.serve(getattr(args, "duration", None))
    except KeyboardInterrupt:
        pass
    finally:
        rv.close()
    return 0


class SimPacer:
    """Holds simulated time to the wall clock: ``ohd run --clock sim --view`` would otherwise run its whole
    duration in a few seconds, over before a browser opens the page. Called with the simulated time t [s] of
    each tick, it sleeps while t is ahead of the wall time since its first call (by more than ``slack``);
    behind, it returns at once (simulated time needs no deadlines, so nothing is missed).

    Parameters
    ----------
    clock : callable
        Wall clock [s] (default time.monotonic).
    sleep : callable
        Sleeps for a duration [s] (default time.sleep).
    slack : float
        Lead [s] allowed before it sleeps (default 2 ms: one sleep per few ticks, not per tick).
    gap : float or None
        A pause between two calls longer than this [s of wall time] re-anchors simulated time to the wall clock:
        a study waits for an answer between trials with its simulated time standing still, and without it the
        next trial would run at once to catch up. None (default): never re-anchor.
    """

    def __init__(self, clock=None, sleep=None, slack: float = 2e-3, gap: float | None = None) -> None:  # noqa: ANN001
        import time

        self.clock = clock or time.monotonic
        self.sleep = sleep or time.sleep
        self.slack, self.gap = slack, gap
        self._t0: float | None = None
        self._last = -math.inf

    def __call__(self, t: float) -> None:
        now = self.clock()
        if self._t0 is None or (self.gap is not None and now - self._last > self.gap):
            self._t0 = now - t
        ahead = t - (now - self._t0)
        if ahead > self.slack:
            self.sleep(ahead)
            now += ahead
        self._last = now


def attach_run_view(args: argparse.Namespace, world: object, frames: object, source: object):  # noqa: ANN201
    """``ohd run --view``: start the view of the run's world (or of the device alone) in its own process and wrap
    the loop's finger source so that, at the view's frame rate, it offers the pipeline's state to the view.

    Returns (view, source): call ``view.close()`` after the run. The wrapper costs one clock read per tick; a due
    frame (60 Hz) costs one record of the pipeline's state and a pack into shared memory (~25 µs). The loop's
    statistics are not shown (RealTimeLoop reports them at the end).

    Parameters
    ----------
    args : argparse.Namespace
        The command's arguments (``host``, ``port``).
    world : World or None
        The run's world (:class:`~origami_haptics.haptics.bodies.World`), or None for the device alone.
    frames : FingerFrames or None
        The run's frames (their ``fingertip_from_device`` rotation orients the device), or None.
    source : callable or None
        The loop's finger source ``source(pipe, t)`` (``t`` [s]) returning finger poses, rows of position [m] and
        quaternion w, x, y, z (dimensionless), or None.

    Returns
    -------
    view : ViewProcess
        The view; close it after the run.
    source : callable
        The wrapped finger source, of the same signature.
    """
    import numpy as np

    from origami_haptics.view.process import ViewProcess
    from origami_haptics.view.spec import SceneSpec, spec_from_world

    host, token = view_access(args)
    kw = {"title": "ohd run", "interactive": False}
    if frames is not None:
        kw["fingertip_from_device"] = np.asarray(frames.fingertip_from_device.R, dtype=float)
    spec = spec_from_world(world, **kw) if world is not None else SceneSpec((), **kw)
    view = ViewProcess(spec, host=host, port=args.port, token=token)
    pace = SimPacer() if getattr(args, "clock", "wall") == "sim" else None
    print(f"ohd run --view: open {view.url}" + ("" if pace is None else
          f" (--clock sim: simulated time is held to the wall clock, so the {args.duration:g} s run takes "
          f"{args.duration:g} s)"), flush=True)
    ch = view.frames
    ident = np.array([[1.0, 0.0, 0.0, 0.0]])
    last = {"q": ident}

    def with_view(pipe, t):  # noqa: ANN001, ANN202 - RealTimeLoop's source signature
        if pace is not None:
            pace(t)
        fingers = source(pipe, t) if source is not None else None
        if ch.due():
            # in the loop's thread, before this tick's step: the previous tick's state. The loop steps without
            # records, so one is made only for a frame that will be sent (60 Hz), never on the other ticks
            if fingers is not None:
                last["q"] = np.asarray(fingers, dtype=float).reshape(-1, 7)[:, 3:7]
            ch.offer(pipe.snapshot(), last["q"])
        return fingers

    return view, with_view
