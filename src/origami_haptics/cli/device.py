"""``ohd calibrate``, ``ohd run``, ``ohd stop`` and ``ohd replay``: the device.

Heavy modules are imported inside the handlers, so that building the parser (``ohd --help``) stays fast."""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

from origami_haptics.cli._common import common, hardware_opts  # noqa: F401
from origami_haptics.cli._common import _MM, _emit, _emit_rows, _load, _pose_paper, _pose_si, _read_csv, _write_csv  # noqa: F401
from origami_haptics.errors import OrigamiHapticsError

if TYPE_CHECKING:
    from origami_haptics.model import DeviceModel


def _open_backend(args: argparse.Namespace, model: DeviceModel, cal, **sim_kw):  # noqa: ANN001, ANN202
    """The backend --backend names, with the calibration's wiring for the 826."""
    from origami_haptics.device.device import make_backend

    if args.backend == "s826":
        return make_backend("s826", model, calibration=cal, board=args.board, library=args.s826_lib)
    return make_backend("sim", model, **sim_kw)


def _calibration(args: argparse.Namespace, model: DeviceModel):  # noqa: ANN202
    from origami_haptics.device.calibration import CalibrationError, load_calibration

    if not args.calibration:
        if args.backend == "s826":
            raise OrigamiHapticsError("--backend s826 needs --calibration FILE (make one with ohd calibrate)")
        return None
    try:
        return load_calibration(args.calibration, model=model, device_id=args.device_id)
    except CalibrationError as exc:
        raise OrigamiHapticsError(str(exc)) from None


def _confirm(args: argparse.Namespace, what: str) -> None:
    """On real hardware, wait for the operator (skipped with --yes and on the simulated device)."""
    if args.backend == "sim" or args.yes:
        return
    try:
        input(f"{what} — then press Enter (Ctrl-C aborts) ")
    except EOFError:
        raise OrigamiHapticsError(f"no operator to confirm: {what!r} (pass --yes to skip the prompts)") from None


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from origami_haptics.device.calibration import Calibration, HomingError, load_calibration, save_calibration
    from origami_haptics.device.device import Device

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


def _finger_input(args: argparse.Namespace):  # noqa: ANN202
    """--tracker: 'trakstar' (live) or a recorded CSV (replayed), wrapped in the dropout policy."""
    from origami_haptics.device.trackers import FingerInput, ReplayTracker, TrakStarTracker

    if args.tracker == "trakstar":
        tracker = TrakStarTracker(sensor=args.sensor, library=args.trakstar_lib)
    else:
        try:
            tracker = ReplayTracker(args.tracker)
        except ValueError as exc:
            raise OrigamiHapticsError(str(exc)) from None
    return FingerInput(tracker, hold=args.hold, fade=args.fade)


def _cmd_run(args: argparse.Namespace) -> int:
    import numpy as np

    from origami_haptics.device.calibration import HomingError
    from origami_haptics.device.device import Device
    from origami_haptics.device.runlog import LogError, RunLogger
    from origami_haptics.device.loop import RealTimeLoop

    model = _load(args)
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise OrigamiHapticsError(f"--duration must be a finite number > 0 s, got {args.duration}")
    cal = _calibration(args, model)
    neutral = np.array(model.limits.neutral_pose)

    def hold(d, t):  # noqa: ANN001, ANN202 - without a scene: hold the neutral pose
        d.command_pose(neutral)

    tick, finger = hold, None
    if args.scene:
        if not args.tracker:
            raise OrigamiHapticsError("--scene needs a finger: give --tracker FILE (t, x, y, z, qw, qx, qy, qz) "
                                      "or --tracker trakstar")
        from origami_haptics.haptics.bodies import load_world
        from origami_haptics.haptics.frames import FingerFrames, load_frames

        try:
            world = load_world(args.scene)  # grounded objects and dynamic bodies
        except ValueError as exc:
            raise OrigamiHapticsError(str(exc)) from None
        finger = _finger_input(args)
        try:
            frames = load_frames(args.frames) if args.frames else FingerFrames()
        except ValueError as exc:
            raise OrigamiHapticsError(str(exc)) from None
        dt = 1.0 / (args.rate or model.controller.rate)

        def render(d, t):  # noqa: ANN001, ANN202 - rendering at the loop rate, the finger from the tracker
            gain = finger.update(t)
            if finger.position is None:  # no valid sample yet: no force
                d.command_wrench(np.zeros(4))
                return
            p_w, R_w = frames.fingertip_in_world(finger.position, finger.rotation)  # tracker → world
            if not world.fingers:
                try:
                    world.add_finger(p_w, rate=1.0 / dt)
                except ValueError as exc:  # the finger starts inside an object
                    raise OrigamiHapticsError(f"{args.tracker}: {exc}") from None
            o = world.tick([p_w], [R_w], dt=dt)[0]  # render, step the bodies
            w = frames.wrench_to_device(o[0:3], o[3] * o[4:7], R_w, validate=False)
            d.command_wrench(gain * w)  # the dropout policy's fade

        tick = render

    out = Path(args.out)
    try:
        logger = RunLogger(out / "log", RealTimeLoop.LOG_COLUMNS)
    except LogError as exc:
        raise OrigamiHapticsError(str(exc)) from None
    backend = _open_backend(args, model, cal, fingerpad_rest=neutral if args.scene else None)
    dev = Device(model, backend, calibration=cal, soft_start=args.soft_start)
    try:
        with dev:
            _confirm(args, "Seat the tactor in the homing fixture and let go of the device")
            try:
                dev.home()
            except HomingError as exc:
                raise OrigamiHapticsError(str(exc)) from None
            _confirm(args, "Remove the fixture and put the finger in the device")
            if finger is not None:
                finger.tracker.open()
            dev.enable()
            tick(dev, 0.0)  # warm up every code path once (first calls compile) before the clock starts
            dev.step()
            loop = RealTimeLoop(dev, tick, logger=logger, rate=args.rate)
            loop.supervisor.max_missed = args.max_missed
            import signal

            # `ohd stop DIR` (or `kill PID`) from another terminal is an emergency stop too (Ctrl-C already is)
            old = signal.signal(signal.SIGTERM, lambda *_: loop.stop("terminated (SIGTERM: ohd stop or kill)"))
            pid_file = out / "run.pid"
            pid_file.write_text(f"{os.getpid()}\n")
            try:
                stats = loop.run(args.duration)
            finally:
                signal.signal(signal.SIGTERM, old)
                pid_file.unlink(missing_ok=True)
    finally:
        logger.close()
        if finger is not None:
            finger.tracker.close()
    data = {"backend": args.backend, "identity": getattr(backend, "identity", args.backend),
            "ticks": stats.ticks, "rate_hz": stats.rate, "overruns": stats.overruns,
            "jitter_p50_us": stats.jitter_p50 * 1e6, "jitter_p99_us": stats.jitter_p99 * 1e6,
            "jitter_max_us": stats.jitter_max * 1e6, "max_compute_us": stats.max_compute * 1e6,
            "stop_reason": stats.stop_reason, "log": str(out / "log"), "dropped_log_records": logger.dropped,
            "tracker_dropouts": finger.dropouts if finger is not None else 0}
    text = (f"ran {stats.ticks} ticks in {stats.duration:.2f} s on {data['identity']}: {stats.rate:.1f} Hz, "
            f"{stats.overruns} overruns, jitter p50 {data['jitter_p50_us']:.0f} µs / p99 {data['jitter_p99_us']:.0f} µs / "
            f"max {data['jitter_max_us']:.0f} µs; tracker dropouts {data['tracker_dropouts']}; "
            f"stopped: {stats.stop_reason}\nlog: {out / 'log'} (open with pandas.read_parquet; plot with ohd replay)")
    _emit(args, data, text)
    return 0 if stats.stop_reason == "duration reached" else 1


def _cmd_stop(args: argparse.Namespace) -> int:
    import signal

    pid_file = Path(args.out) / "run.pid"
    try:
        pid = int(pid_file.read_text().strip())
    except (OSError, ValueError):
        raise OrigamiHapticsError(f"no running ohd run writes into {args.out} (no readable {pid_file})") from None
    try:
        os.kill(pid, signal.SIGTERM)
    except ProcessLookupError:
        pid_file.unlink(missing_ok=True)
        raise OrigamiHapticsError(f"the run with process id {pid} is no longer running (stale {pid_file} removed)") from None
    print(f"emergency stop sent to ohd run (process {pid}); it ends at its next tick with zero current")
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    from origami_haptics.device.runlog import LogError, read_log

    try:
        table = read_log(args.log)
    except LogError as exc:
        raise OrigamiHapticsError(str(exc)) from None
    from origami_haptics.device.plots import plot_run_log

    cols = {c: table.column(c).to_numpy() for c in table.column_names}
    if "t_s" not in cols:
        raise OrigamiHapticsError(f"{args.log}: not a run log (no t_s column); columns are {table.column_names}")
    if args.view:
        from origami_haptics.cli.view import replay_in_view

        return replay_in_view(args, cols)
    t = cols["t_s"]
    fig = plot_run_log(cols)
    png = Path(args.output) if args.output else Path(args.log).with_suffix(".png")
    fig.savefig(png, dpi=110)
    print(f"{table.num_rows} records over {t[-1] - t[0]:.2f} s; wrote {png}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's commands to the ``ohd`` parser."""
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
    pn.add_argument("--out", default="ohd-out/run", metavar="DIR", help="output folder (the log goes in DIR/log)")
    common(pn)
    pn.set_defaults(func=_cmd_run)

    ps_ = sub.add_parser("stop", help="emergency stop of an ohd run from another terminal (zero current)")
    ps_.add_argument("--out", default="ohd-out/run", metavar="DIR", help="the run's output folder (default ohd-out/run)")
    ps_.set_defaults(func=_cmd_stop)

    pl = sub.add_parser("replay", help="plot a run log (pose and currents against time)")
    pl.add_argument("log", help="log folder written by ohd run")
    pl.add_argument("--output", metavar="PNG", help="figure file (default: LOG.png)")
    pl.add_argument("--view", action="store_true", help="play the log in the live browser view with a time slider")
    pl.add_argument("--scene", metavar="FILE", help="with --view: the scene the run rendered")
    from origami_haptics.cli.view import view_opts

    view_opts(pl)
    pl.set_defaults(func=_cmd_replay)
