"""``ohd calibrate``, ``ohd run``, ``ohd stop`` and ``ohd replay``: the device.

Heavy modules are imported inside the handlers, so that building the parser (``ohd --help``) stays fast."""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from origami_haptics.cli._common import RUN_LOG_HINT, check_out_dir, check_out_file, common, hardware_opts  # noqa: F401
from origami_haptics.cli._common import _MM, _emit, _emit_rows, _load, _pose_paper, _pose_si, _read_csv, _write_csv  # noqa: F401
from origami_haptics.cli._runowner import claim_log, proc_identity, write_pid_file
from origami_haptics.errors import OrigamiHapticsError

if TYPE_CHECKING:
    from origami_haptics.model import DeviceModel

__all__ = ["register"]


def _open_backend(args: argparse.Namespace, model: DeviceModel, cal, **sim_kw):  # noqa: ANN001, ANN202
    """The backend --backend names (the registry, :mod:`device.backends`), with its options and, for hardware, the
    calibration's wiring; the simulated device takes ``sim_kw`` (its start pose, the pad's rest)."""
    from origami_haptics.device.backends import backend_kwargs, backend_spec, make_backend

    spec = backend_spec(args.backend)
    kw = backend_kwargs(args) if spec.hardware else {**backend_kwargs(args), **sim_kw}
    return make_backend(args.backend, model, calibration=cal if spec.hardware else None, **kw)


def _hardware(args: argparse.Namespace) -> bool:
    """Whether --backend names real hardware (the registry says; the simulated device does not)."""
    from origami_haptics.device.backends import backend_spec

    return backend_spec(args.backend).hardware


def _calibration(args: argparse.Namespace, model: DeviceModel):  # noqa: ANN202
    from origami_haptics.device.calibration import CalibrationError, load_calibration

    if not args.calibration:
        if _hardware(args):
            raise OrigamiHapticsError(f"--backend {args.backend} needs --calibration FILE (make one with ohd calibrate)")
        return None
    try:
        return load_calibration(args.calibration, model=model, device_id=args.device_id)
    except CalibrationError as exc:
        raise OrigamiHapticsError(str(exc)) from None


def _confirm(args: argparse.Namespace, what: str) -> None:
    """On real hardware, wait for the operator (skipped with --yes and on the simulated device)."""
    if not _hardware(args) or args.yes:
        return
    try:
        input(f"{what} — then press Enter (Ctrl-C aborts) ")
    except EOFError:
        raise OrigamiHapticsError(f"no operator to confirm: {what!r} (pass --yes to skip the prompts)") from None


def home_and_enable(args: argparse.Namespace, dev: object, start: np.ndarray,
                    before_enable: Callable[[], None] | None = None) -> None:
    """Home an opened device in its fixture and enable it, with the operator's two steps on real hardware.

    From homing on the board's watchdog is armed: while the operator removes the fixture (and ``before_enable``
    runs: opening a tracker), a thread keeps kicking it at zero current, so the wait is never a trip.

    Parameters
    ----------
    args : argparse.Namespace
        ``--backend`` and ``--yes`` (:func:`_confirm`).
    dev : device.Device
        Opened.
    start : numpy.ndarray, shape (4,)
        The simulated device's homing pose [m, rad] (hardware homes at its calibration's fixture pose).
    before_enable : callable, optional
        Called after the operator's second step, before enable.
    """
    import threading

    import numpy as np

    _confirm(args, "Seat the tactor in the homing fixture and let go of the device")
    try:
        dev.home(None if _hardware(args) else start)
    except OrigamiHapticsError as exc:
        raise OrigamiHapticsError(str(exc)) from None
    alive = threading.Event()

    def keepalive() -> None:
        while not alive.wait(0.004):
            dev.backend.write_currents(np.zeros(4))
            dev.backend.feed_watchdog()

    kicker = threading.Thread(target=keepalive, name="ohd-watchdog-keepalive", daemon=True)
    kicker.start()
    try:
        _confirm(args, "Remove the fixture and put the finger in the device")
        if before_enable is not None:
            before_enable()
    finally:
        alive.set()
        kicker.join()
    dev.enable()


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from origami_haptics.device.calibration import Calibration, HomingError, load_calibration, save_calibration
    from origami_haptics.device.device import Device

    check_out_file(args.out, "--out")  # before homing: a bad location costs nothing
    model = _load(args)
    if not args.device_id:
        raise OrigamiHapticsError("ohd calibrate needs --device-id ID (the label of the physical device)")
    pose = tuple(float(v) * s for v, s in zip(args.fixture_pose, (1e-3, 1e-3, 1e-3, math.pi / 180))) \
        if args.fixture_pose else tuple(model.limits.home_pose)
    cal = Calibration.for_model(model, args.device_id, fixture_pose=pose, notes=args.notes or "")
    dev = Device(model, _open_backend(args, model, cal), calibration=cal)
    with dev:
        _confirm(args, "Seat the tactor in the homing fixture and let go of the device")
        try:
            dev.home(settle=args.settle)
        except HomingError as exc:
            raise OrigamiHapticsError(str(exc)) from None
        identity = getattr(dev.backend, "identity", args.backend)
    cal = dataclasses.replace(cal, notes=(cal.notes + "; " if cal.notes else "") + f"homed on {identity}")
    path = save_calibration(cal, args.out)
    load_calibration(path, model=model, device_id=args.device_id)  # what a later run will check
    _emit(args, {"calibration": str(path), "device_id": cal.device_id, "model_fingerprint": cal.model_fingerprint,
                 "fixture_pose": cal.fixture_pose},
          f"homing at the fixture pose checked (device at rest); wrote {path} for device {cal.device_id!r}")
    return 0


class _Terminated(BaseException):
    """SIGTERM before the loop runs (at a prompt, while homing): ends the run at zero current."""


def _cmd_run(args: argparse.Namespace) -> int:
    import signal

    out = Path(args.out)
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise OrigamiHapticsError(f"--duration must be a finite number > 0 s, got {args.duration}")
    if args.clock == "sim" and args.backend != "sim":
        raise OrigamiHapticsError("--clock sim runs in simulated time: only with --backend sim")
    if not (math.isfinite(args.max_gap) and args.max_gap > 0):
        raise OrigamiHapticsError(f"--max-gap must be a finite number > 0 ms, got {args.max_gap}")
    _check_bridge_args(args)
    # `ohd stop` works from here on: the pid file is written before the first prompt, and SIGTERM ends the run
    out = check_out_dir(args.out)  # before any work: a bad location is one line, not a traceback after homing
    pid_file = out / "run.pid"
    claim_log(out, pid_file, overwrite=args.overwrite)

    def _term(*_: object) -> None:
        raise _Terminated()

    old = signal.signal(signal.SIGTERM, _term)
    write_pid_file(pid_file)
    try:
        return _run(args, out)
    except _Terminated:
        _emit(args, {"stop_reason": "terminated (SIGTERM: ohd stop or kill) before the loop ran"},
              "stopped by SIGTERM (ohd stop or kill) before the loop ran; zero current")
        return 1
    finally:
        signal.signal(signal.SIGTERM, old)
        pid_file.unlink(missing_ok=True)


def _run(args: argparse.Namespace, out: Path) -> int:
    import numpy as np

    from origami_haptics.control.safety import SafetyLimits
    from origami_haptics.device.device import Device
    from origami_haptics.device.loop import RealTimeLoop, realtime
    from origami_haptics.device.runlog import LogError, RunLogger

    model = _load(args)
    if args.rate is not None and not (math.isfinite(args.rate) and args.rate > 0):
        raise OrigamiHapticsError(f"--rate: loop rate must be a finite number > 0 Hz, got {args.rate}")
    if args.rate is not None and args.rate != model.controller.rate:
        # one rate for everything: the PID's discretisation, the pipeline's clock and the simulated plant's step
        # (a loop at 400 Hz driving a plant that steps 1/1900 s per tick would simulate a different device)
        import dataclasses

        model = dataclasses.replace(model, controller=dataclasses.replace(model.controller, rate=float(args.rate)))
    cal = _calibration(args, model)
    neutral = np.array(model.limits.neutral_pose)
    world = frames = source = None
    if args.scene or args.bridge:
        if not args.tracker and not args.bridge:
            raise OrigamiHapticsError("--scene needs a finger: give --tracker FILE (t, x, y, z, qw, qx, qy, qz) "
                                      "or --tracker trakstar")
        from origami_haptics.device.trackers import ReplayTracker, TrackedFinger, TrakStarTracker
        from origami_haptics.haptics.bodies import load_world
        from origami_haptics.haptics.frames import FingerFrames, load_frames
        from origami_haptics.haptics.rendering import Scene

        try:
            # with --bridge and no --scene: an empty world until the application sends its scene
            world = load_world(args.scene) if args.scene else Scene(())
            frames = load_frames(args.frames) if args.frames else FingerFrames()
            # --bridge without --tracker: the application's fingers messages are the tracker
            tracker = None if not args.tracker else (
                TrakStarTracker(sensor=args.sensor, library=args.trakstar_lib) if args.tracker == "trakstar"
                else ReplayTracker(args.tracker))
        except ValueError as exc:
            raise OrigamiHapticsError(str(exc)) from None
        source = TrackedFinger(tracker, frames) if tracker is not None else None
    if args.bridge:
        from origami_haptics.bridge.simulated import simulated_core, warm_up

        # compile (or load) the rendering kernels before the loop: the first dynamic scene must not stall a tick
        warm_up(simulated_core(model, n_fingers=args.fingers))
    start = neutral if args.sim_start == "neutral" else np.array(model.limits.home_pose)
    sim_kw = {"fingerpad_rest": neutral if (args.scene or args.bridge) else None, "start_pose": start}
    try:
        if args.log_writer == "process":
            from origami_haptics.device.runlog_process import ProcessRunLogger

            logger = ProcessRunLogger(out / "log", RealTimeLoop.LOG_COLUMNS)
        else:
            logger = RunLogger(out / "log", RealTimeLoop.LOG_COLUMNS)
    except LogError as exc:
        raise OrigamiHapticsError(str(exc)) from None
    backend = _open_backend(args, model, cal, **sim_kw)
    try:
        dev = Device(model, backend, calibration=cal, soft_start=args.soft_start, world=world, frames=frames,
                     hold=args.hold, fade=args.fade,
                     rate=args.rate, safety=SafetyLimits(max_gap=math.inf if args.clock == "sim" else args.max_gap * 1e-3))
    except ValueError as exc:
        logger.close()
        raise OrigamiHapticsError(str(exc)) from None
    rt = None
    stats = None
    bridge = None
    view, loop_source = None, source
    try:
        if args.view:
            from origami_haptics.cli.view import attach_run_view

            view, loop_source = attach_run_view(args, world, frames, source)
        with dev:
            home_and_enable(args, dev, start, before_enable=None if source is None else source.tracker.open)
            if source is None and world is None:
                dev.command_pose(neutral)  # without a scene: hold the neutral pose
            if args.bridge:
                bridge = _start_bridge(args, dev, tracked=source is not None)
                loop_source = bridge.wrap(loop_source)
            if args.clock == "wall" and args.realtime:
                rt = realtime(args.priority, args.cpu)
            # with the bridge the loop sleeps to each deadline instead of spinning its last millisecond (at 1900 Hz
            # that is every moment between ticks): a spinning loop holds the GIL, so the bridge's builder and
            # sender threads (the network itself is a process of its own) would get it only by forced switches,
            # each delaying the loop (benchmarks/bridge.py --ohd-run compares the two)
            loop = RealTimeLoop(dev, loop_source, logger=logger, rate=args.rate, clock=args.clock,
                                max_missed=args.max_missed, fifo=rt is not None and rt.fifo, handle_signals=True,
                                spin=0.0 if bridge is not None else 1e-3,
                                meter=None if bridge is None else bridge.core.stats)
            stats = loop.run(args.duration)
    finally:
        if bridge is not None:
            bridge.close()  # every connection closed; the loop has already ended at zero current
        try:
            logger.close()
        except LogError as exc:
            if stats is None:
                raise OrigamiHapticsError(str(exc)) from None
            print(f"warning: {exc}", file=__import__("sys").stderr)
        if view is not None:
            view.close()
        if source is not None:
            source.tracker.close()
    data = {"backend": args.backend, "identity": getattr(backend, "identity", args.backend), "clock": args.clock,
            "ticks": stats.ticks, "duration_s": stats.duration, "rate_hz": stats.rate, "overruns": stats.overruns,
            "jitter_p50_us": stats.jitter_p50 * 1e6, "jitter_p99_us": stats.jitter_p99 * 1e6,
            "jitter_max_us": stats.jitter_max * 1e6, "max_gap_us": stats.max_gap * 1e6,
            "max_compute_us": stats.max_compute * 1e6, "stop_reason": stats.stop_reason, "log": str(out / "log"),
            "dropped_log_records": logger.dropped, "written_log_records": logger.written,
            "tracker_dropouts": source.dropouts if source is not None else 0,
            "realtime": rt.to_dict() if rt is not None else None,
            "bridge": None if bridge is None else {"address": bridge.address,
                                                   "refused": dict(bridge.server.counts)}}
    rt_text = "" if rt is None else (f"; real time: {'SCHED_FIFO ' + str(rt.priority) if rt.fifo else 'normal scheduler'}"
                                     f", cpu {rt.cpu}, memory {'locked' if rt.memory_locked else 'not locked'}"
                                     + (f" ({'; '.join(rt.notes)})" if rt.notes else ""))
    text = (f"ran {stats.ticks} ticks in {stats.duration:.2f} s on {data['identity']}: {stats.rate:.1f} Hz, "
            f"{stats.overruns} overruns, jitter p50 {data['jitter_p50_us']:.0f} µs / p99 {data['jitter_p99_us']:.0f} µs / "
            f"max {data['jitter_max_us']:.0f} µs; tracker dropouts {data['tracker_dropouts']}{rt_text}; "
            f"stopped: {stats.stop_reason}\nlog: {out / 'log'} ({RUN_LOG_HINT})")
    if stats.stop_reason != "duration reached" and "since the last write" in stats.stop_reason and rt is None:
        # the wall-clock gap rule is right for a real device; on a desktop without real-time scheduling the
        # simulated device trips it as soon as the machine is busy: say what to do instead of only that it stopped
        text += ("\nhint: without real-time scheduling the loop was preempted; use --realtime (needs root or "
                 "CAP_SYS_NICE)" + (", or --clock sim to run the simulated device in simulated time"
                                     if args.backend == "sim" else "") + ", or a larger --max-gap on a test rig")
    if bridge is not None:
        text += f"\nbridge {bridge.address}: refused messages {dict(bridge.server.counts) or 'none'}"
    _emit(args, data, text)
    return 0 if stats.stop_reason == "duration reached" else 1


def _check_bridge_args(args: argparse.Namespace) -> None:
    """The --bridge options, checked before any work."""
    if not args.bridge:
        for opt in ("listen", "bridge_token", "bridge_token_file"):
            if getattr(args, opt):
                raise OrigamiHapticsError(f"--{opt.replace('_', '-')} is an option of the bridge: add --bridge")
        return
    if args.clock == "sim":
        raise OrigamiHapticsError("--bridge needs --clock wall: an application's messages arrive in real time")
    if not 1 <= args.fingers <= 8:
        raise OrigamiHapticsError(f"--fingers must be in [1, 8], got {args.fingers}")
    from origami_haptics.cli.bridge import _LOOPBACK, _host_port, bridge_token

    host, _ = _host_port(args.listen) if args.listen else ("127.0.0.1", 8765)
    args.bridge_token = bridge_token(args.bridge_token, args.bridge_token_file)
    if host not in _LOOPBACK and not args.bridge_token:
        raise OrigamiHapticsError(f"--listen {host} serves on a network: give a shared token with --bridge-token or "
                                  "$OHD_BRIDGE_TOKEN (at least 16 characters)")
    if args.bridge_token is not None and len(args.bridge_token) < 16:
        raise OrigamiHapticsError(f"the bridge token must have at least 16 characters, it has {len(args.bridge_token)}")


def _start_bridge(args: argparse.Namespace, dev: object, tracked: bool):  # noqa: ANN202
    """``ohd run --bridge``: the bridge on the run's device, listening (docs/bridge.md, bridge.run)."""
    import sys

    from origami_haptics.bridge.run import RunBridge
    from origami_haptics.cli.bridge import _host_port

    host, port = _host_port(args.listen) if args.listen else ("127.0.0.1", 8765)
    bridge = RunBridge(dev, host=host, port=port, token=args.bridge_token, n_fingers=args.fingers, tracked=tracked)
    bridge.start()
    print(f"ohd run --bridge: serving {bridge.address} (fingers from "
          f"{'the tracker' if tracked else 'the application'}{', token required' if args.bridge_token else ''})",
          file=sys.stderr, flush=True)
    return bridge


def _cmd_stop(args: argparse.Namespace) -> int:
    import json
    import signal

    pid_file = Path(args.out) / "run.pid"
    try:
        info = json.loads(pid_file.read_text())
        pid = int(info["pid"])
    except (OSError, ValueError, KeyError, TypeError):
        raise OrigamiHapticsError(f"no running ohd run writes into {args.out} (no readable {pid_file})") from None
    ident = proc_identity(pid)
    if ident is None or ident[0] != info.get("start") or ident[1] != info.get("cmdline"):
        pid_file.unlink(missing_ok=True)
        why = "is no longer running" if ident is None else "is another program now (its process id was reused)"
        raise OrigamiHapticsError(f"the ohd run with process id {pid} {why}; stale {pid_file} removed, no signal sent")
    try:
        os.kill(pid, signal.SIGTERM)
    except ProcessLookupError:
        pid_file.unlink(missing_ok=True)
        raise OrigamiHapticsError(f"the run with process id {pid} is no longer running (stale {pid_file} removed)") from None
    print(f"emergency stop sent to ohd run (process {pid}); it ends at its next tick with zero current")
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    from origami_haptics.device.runlog import LogError, RunLog

    import warnings

    if args.output:
        check_out_file(args.output)  # before reading the log
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            log = RunLog.read(args.log, skip_damaged=args.skip_damaged)
        except LogError as exc:
            raise OrigamiHapticsError(str(exc)) from None
    for w in caught:
        print(f"warning: {w.message}", file=__import__("sys").stderr)
    if args.view:
        from origami_haptics.cli.view import replay_in_view

        return replay_in_view(args, log.columns)
    png = Path(args.output) if args.output else Path(args.log).with_suffix(".png")
    log.plot().savefig(png, dpi=110)
    print(f"{log.records} records over {log.to_dict()['duration_s']:.2f} s; wrote {png}")
    return 1 if caught else 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's commands to the ``ohd`` parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``ohd`` parser's subcommands.
    """
    pc = sub.add_parser("calibrate", help="home the device in its fixture and write a calibration file",
                        description="Seat the tactor in the homing fixture (it holds the fixture pose, by default "
                                    "the model's home pose); the encoders are read with zero current and must not "
                                    "move; the calibration file records the device's identity, the model's "
                                    "fingerprint, the fixture pose, and (for editing) wiring signs and DAC trims.")
    hardware_opts(pc)
    pc.add_argument("--out", default="calibration.toml", metavar="FILE", help="calibration file to write")
    pc.add_argument("--fixture-pose", type=float, nargs=4, metavar=("X", "Y", "Z", "THETA"),
                    help="the fixture's pose in mm and degrees (default: the model's home pose)")
    pc.add_argument("--settle", type=float, default=0.2, metavar="S", help="seconds the device must stay still")
    pc.add_argument("--notes", help="free text kept in the file")
    common(pc)
    pc.set_defaults(func=_cmd_calibrate)

    pn = sub.add_parser("run", help="run the real-time loop on a backend (a scene rendered for a tracked finger), with a log",
                        description="Open the backend, home in the fixture, enable with a soft start, and run the "
                                    "loop at the model's rate under the safety supervisor; the log is Parquet.")
    hardware_opts(pn)
    pn.add_argument("--calibration", metavar="FILE", help="calibration file (required with --backend s826)")
    pn.add_argument("--duration", type=float, default=5.0, metavar="S", help="seconds (default 5)")
    pn.add_argument("--rate", type=float, metavar="HZ", help="loop rate (default: the model's, 1900 Hz)")
    pn.add_argument("--max-missed", type=int, default=20, metavar="N",
                    help="stop safely after N deadlines missed in a row (default 20)")
    pn.add_argument("--soft-start", type=float, default=0.5, metavar="S", help="seconds over which forces ramp in")
    pn.add_argument("--max-gap", type=float, default=5.0, metavar="MS",
                    help="stop safely when two writes are more than MS milliseconds apart (default 5)")
    pn.add_argument("--clock", choices=("wall", "sim"), default="wall",
                    help="wall: real time (default); sim: simulated time, no sleeping (--backend sim only; "
                         "reproduces a demo bit for bit)")
    pn.add_argument("--sim-start", choices=("home", "neutral"), default="home",
                    help="where the simulated device sits at power-up and is homed (default: the fixture, home)")
    pn.add_argument("--realtime", action="store_true",
                    help="ask for SCHED_FIFO, pin to a CPU and lock memory (reports what was granted)")
    pn.add_argument("--log-writer", choices=("process", "thread"), default="process",
                    help="process: the log is written by a child process fed through shared memory, so it never "
                         "holds the loop's GIL (default); thread: in the loop's process")
    pn.add_argument("--priority", type=int, default=80, help="SCHED_FIFO priority with --realtime (default 80)")
    pn.add_argument("--cpu", type=int, default=-1, help="CPU to pin to with --realtime (default the last)")
    pn.add_argument("--scene", metavar="FILE", help="scene (TOML/JSON) to render; needs --tracker")
    pn.add_argument("--tracker", metavar="CSV|trakstar",
                    help="the finger: a recorded CSV (t, x, y, z [m], qw, qx, qy, qz) replayed, or 'trakstar'")
    pn.add_argument("--frames", metavar="TOML", help="frames calibration: world_from_tracker, sensor_from_fingertip, "
                    "fingertip_from_device (rotation, translation); default identity")
    pn.add_argument("--sensor", type=int, default=0, help="trakSTAR sensor port (default 0)")
    pn.add_argument("--trakstar-lib", metavar="PATH", help="the ATC3DG library (default $OHD_ATC3DG_LIB)")
    pn.add_argument("--hold", type=float, default=0.05, metavar="S",
                    help="tracker dropout: hold the last pose this long, then fade the force out (default 0.05)")
    pn.add_argument("--fade", type=float, default=0.1, metavar="S", help="force fade-out/in time on dropouts")
    pn.add_argument("--out", default="ohd-out/run", metavar="DIR",
                    help="output folder (the log goes in DIR/log; one that holds an earlier log is refused)")
    pn.add_argument("--overwrite", action="store_true", help="delete an earlier run's log in DIR/log first")
    pn.add_argument("--view", action="store_true", help="watch the run in the live browser view")
    pn.add_argument("--bridge", action="store_true",
                    help="serve the bridge: a VR application sends the scene (replacing --scene, without re-homing), "
                         "moves its objects and gets fingers and wrenches back (docs/bridge.md); the fingers come "
                         "from --tracker, or else from the application")
    pn.add_argument("--listen", metavar="HOST:PORT", help="with --bridge: the address to serve (default "
                    "127.0.0.1:8765; a network address needs --bridge-token)")
    pn.add_argument("--bridge-token-file", metavar="PATH", help="with --bridge: read the shared token from the first "
                    "line of PATH (else $OHD_BRIDGE_TOKEN)")
    pn.add_argument("--bridge-token", metavar="SECRET", help="with --bridge: shared token the application's hello "
                    "must carry (default $OHD_BRIDGE_TOKEN; --token is the live view's)")
    pn.add_argument("--fingers", type=int, default=1, help="with --bridge: fingers the application reports "
                                                           "(finger 0 wears the device; default 1)")
    from origami_haptics.cli.view import view_opts

    view_opts(pn, duration=False)
    common(pn)
    pn.set_defaults(func=_cmd_run)

    ps_ = sub.add_parser("stop", help="emergency stop of an ohd run from another terminal (zero current)")
    ps_.add_argument("--out", default="ohd-out/run", metavar="DIR", help="the run's output folder (default ohd-out/run)")
    ps_.set_defaults(func=_cmd_stop)

    pl = sub.add_parser("replay", help="plot a run log (pose and currents against time)")
    pl.add_argument("log", help="log folder written by ohd run")
    pl.add_argument("--output", metavar="PNG", help="figure file (default: LOG.png)")
    pl.add_argument("--skip-damaged", action="store_true",
                    help="leave out damaged parts (named in a warning; the exit code is then 1)")
    pl.add_argument("--view", action="store_true", help="play the log in the live browser view with a time slider")
    pl.add_argument("--scene", metavar="FILE", help="with --view: the scene the run rendered")
    from origami_haptics.cli.view import view_opts

    view_opts(pl)
    pl.set_defaults(func=_cmd_replay)
