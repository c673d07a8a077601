"""``ohd study``: user studies of which DoFs matter (docs/study.md).

``ohd study check STUDY.toml`` validates a study file against the device and prints its plan; ``ohd study run
STUDY.toml --participant sim:1-6`` runs (or resumes) sessions into BIDS-like folders (``--participant P01``: a
person, who answers in the live view's participant page while the experimenter watches a second page); ``ohd study
analyse FOLDER…`` fits the psychometric functions, tests the conditions and writes the report. Heavy modules load in
the handlers."""

from __future__ import annotations

import argparse
import contextlib
import re

from origami_haptics.cli._common import _emit, _load, check_out_dir, common, count
from origami_haptics.errors import OrigamiHapticsError

__all__ = ["register", "expand_participants"]


def expand_participants(values: list[str]) -> list[str]:
    """``--participant`` values with ``sim:A-B[,key=value…]`` expanded to ``sim:A``, …, ``sim:B``.

    Parameters
    ----------
    values : list of str

    Returns
    -------
    list of str
    """
    out = []
    for v in values:
        m = re.fullmatch(r"sim:(\d+)-(\d+)((?:,[^,]+)*)", v)
        if m:
            a, b = int(m.group(1)), int(m.group(2))
            if not 1 <= a <= b <= 999:
                raise OrigamiHapticsError(f"--participant {v!r}: the range must be 1 ≤ A ≤ B ≤ 999")
            out += [f"sim:{k}{m.group(3)}" for k in range(a, b + 1)]
        else:
            out.append(v)
    return out


def _need_extra(*modules: str) -> None:
    """One line instead of a traceback when the [study] extra is not installed."""
    import importlib.util

    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        raise OrigamiHapticsError(f"ohd study needs {', '.join(missing)}: pip install 'origami-haptics[study]'")


def _cmd_check(args: argparse.Namespace) -> int:
    from origami_haptics.study.schedule import orders
    from origami_haptics.study.spec import Discrimination, load_study

    model = _load(args)
    s = load_study(args.study, model)
    rows = orders(len(s.conditions), s.design.counterbalance)
    per = len(s.conditions) * (s.design.trials_per_condition + s.design.practice_trials)
    kind = (f"discrimination of {s.task.cue} ({s.task.method}, {len(s.task.levels)} levels)"
            if isinstance(s.task, Discrimination) else "manipulation (pick, lift, hold, place)")
    data = {"study": s.name, "task": kind, "conditions": {c.name: list(c.dofs) for c in s.conditions},
            "trials_per_session": per, "design_rows": len(rows),
            "orders": [[s.conditions[i].name for i in r] for r in rows], "sha256": s.digest}
    text = [f"study {s.name!r}: {kind}; ok against the device model {model.name!r}",
            *(f"  condition {c.name}: {', '.join(c.dofs)}" for c in s.conditions),
            f"  {per} trials per session; {s.design.counterbalance} design with {len(rows)} orders (a complete set of "
            f"participants is a multiple of {len(rows)}):",
            *(f"    P{i + 1:02d}: {' → '.join(o)}" for i, o in enumerate(data["orders"]))]
    _emit(args, data, "\n".join(text))
    return 0


def _participant_side(s: object, code: str, args: argparse.Namespace, stack: contextlib.ExitStack,
                      live: bool = False) -> tuple:
    """A real participant's side: the study's page responder, served by the view's participant panel (with the 3-D
    scene beside it unless ``--page plain``) and the experimenter's page; returns (responder, on_tick). Everything
    it starts is closed by ``stack``. ``live``: the device is ticked on the wall clock already (no pacing here)."""
    import sys

    from origami_haptics.cli.view import SimPacer, _sigterm_as_interrupt
    from origami_haptics.study.page import PageResponder, labels_for
    from origami_haptics.study.spec import Discrimination
    from origami_haptics.view.panel import PanelServer

    if not isinstance(s.task, Discrimination):
        raise OrigamiHapticsError("a real participant of a manipulation study needs a tracked finger: not built yet "
                                  "(run it with --participant sim)")
    desk = PageResponder(s.name, s.description or "Feel the cue, then answer which way it went.",
                         labels_for(s.task.cue), participant=code)
    stack.enter_context(_sigterm_as_interrupt())  # a SIGTERM frees the view process and its shared memory
    scene = None
    if args.page == "view":
        from origami_haptics.view.process import ViewProcess
        from origami_haptics.view.spec import SceneSpec

        # the participant feels the stimulus and must not see it: no arrows, device view or charts (forces=False)
        scene = stack.enter_context(ViewProcess(SceneSpec((), title=f"ohd study {s.name}", forces=False)))
    panel = PanelServer(desk, scene_url=None if scene is None else scene.url, port=args.page_port)
    stack.callback(panel.close)
    print(f"participant's page ({code}): {panel.url}\nexperimenter's page: {panel.experimenter_url}\n"
          "(127.0.0.1 only; each address carries its own token: give the participant only theirs. The run starts "
          "when the participant's page answers.)", file=sys.stderr, flush=True)
    desk.wait_ready(600.0, panel.url)
    if scene is None:
        return desk, desk.observe
    if live:  # the device's own loop keeps the wall clock: the frames are only handed on
        frames = scene.frames

        def on_live_tick(rec: object) -> None:
            frames.offer(rec)
            desk.observe(rec)

        return desk, on_live_tick
    # simulated time held to the wall clock, so the scene moves as the trial runs; re-anchored after each wait
    # for an answer or a break (a pause of the ticks over 50 ms)
    pace, frames = SimPacer(gap=0.05), scene.frames

    def on_tick(rec: object) -> None:
        pace(rec.t)
        frames.offer(rec)
        desk.observe(rec)

    return desk, on_tick


def _live_clock(args: argparse.Namespace) -> bool:
    """Whether the session runs on a device ticked on the wall clock (hardware always; the simulated device with
    --clock wall), checking the options that go with it."""
    import math

    from origami_haptics.cli.device import _hardware

    clock = args.clock or ("wall" if _hardware(args) else "sim")
    if clock == "sim" and _hardware(args):
        raise OrigamiHapticsError(f"--clock sim runs in simulated time: only with --backend sim, not {args.backend}")
    if _hardware(args) and not args.calibration:
        raise OrigamiHapticsError(f"--backend {args.backend} needs --calibration FILE (make one with ohd calibrate)")
    if not (math.isfinite(args.max_gap) and args.max_gap > 0):
        raise OrigamiHapticsError(f"--max-gap must be a finite number > 0 ms, got {args.max_gap}")
    if not (math.isfinite(args.soft_start) and args.soft_start >= 0):
        raise OrigamiHapticsError(f"--soft-start must be a finite number ≥ 0 s, got {args.soft_start}")
    return clock == "wall"


@contextlib.contextmanager
def _live_device(args: argparse.Namespace, model: object, study: object):  # noqa: ANN202 - a LiveSession
    """The device of one live session: the backend opened, homed in its fixture (the operator's steps on
    hardware), enabled with the study's limits in its clip rule, and its loop ready (real-time scheduling with
    --realtime); closed at zero current on every way out."""
    import numpy as np

    from origami_haptics.cli.device import _calibration, _open_backend, home_and_enable
    from origami_haptics.control.loop import realtime
    from origami_haptics.control.safety import SafetyLimits
    from origami_haptics.device.device import Device
    from origami_haptics.study.live import LiveSession

    cal = _calibration(args, model)
    start, neutral = np.array(model.limits.home_pose), np.array(model.limits.neutral_pose)
    backend = _open_backend(args, model, cal, start_pose=start, fingerpad_rest=neutral)
    try:
        dev = Device(model, backend, calibration=cal, soft_start=args.soft_start, limits=study.limits.vector,
                     safety=SafetyLimits(max_gap=args.max_gap * 1e-3))
    except ValueError as exc:
        raise OrigamiHapticsError(str(exc)) from None
    with dev:
        home_and_enable(args, dev, start)
        rt = realtime(args.priority, args.cpu) if args.realtime else None
        yield LiveSession(dev, fifo=rt is not None and rt.fifo, max_missed=args.max_missed)


def _warm_session_code(study: object) -> None:  # noqa: ARG001 - the study's own rules run in the helper child
    """Import, before the device is ticked, what a session's thread uses beside the loop: a module's first import
    holds the GIL in long stretches (an extension's initialisation), which a ticking loop would feel as a gap of
    milliseconds. The QUEST+ rules and the table writes run in the session's helper process (study.helper), which
    imports its own."""
    import pandas  # noqa: F401 - a resumed session reads its trials table
    import tqdm  # noqa: F401 - the progress bar


def _cmd_run(args: argparse.Namespace) -> int:
    live_clock = _live_clock(args)
    from origami_haptics.study.observer import parse_participant
    from origami_haptics.study.run import run_session
    from origami_haptics.study.spec import Discrimination, load_study

    model = _load(args)
    s = load_study(args.study, model)
    if live_clock and not isinstance(s.task, Discrimination):
        raise OrigamiHapticsError(f"study {s.name!r} is a manipulation study: on a device in real time (--backend "
                                  f"{args.backend}{' --clock wall' if args.backend == 'sim' else ''}) it needs a "
                                  "tracked finger and a participant's grasp, which is not built yet; run it on the "
                                  "simulated device in simulated time (--backend sim)")
    if isinstance(s.task, Discrimination) and s.task.method == "quest+":
        _need_extra("questplus")
    if live_clock:
        _warm_session_code(s)
    out = check_out_dir(args.out)
    results = []
    for p in expand_participants(args.participant):
        with contextlib.ExitStack() as stack:
            responder = on_tick = None
            code, _, overrides = parse_participant(p)  # a code is checked before anything is served
            if overrides is None:
                responder, on_tick = _participant_side(s, code, args, stack, live=live_clock)
            kw = dict(model=model, session=args.session, max_trials=args.max_trials, lsl=args.lsl,
                      progress=not args.json, responder=responder, on_tick=on_tick)
            loop = None
            if live_clock:
                from origami_haptics.study.run import SessionHelper

                files = SessionHelper(process=True)  # tables and QUEST+ in a child: never holding the loop's GIL
                stack.callback(files.close)
                live = stack.enter_context(_live_device(args, model, s))
                r = live.run(lambda lv: run_session(s, p, out, live=lv, backend=args.backend, files=files, **kw))
                st = live.stats
                loop = {"ticks": st.ticks, "rate_hz": st.rate, "overruns": st.overruns,
                        "max_gap_us": st.max_gap * 1e6, "stop_reason": st.stop_reason}
            else:
                r = run_session(s, p, out, **kw)
        results.append({"participant": p, "folder": str(r.folder.resolve()), "done": r.done, "total": r.total,
                        "complete": r.complete, "stopped": r.stopped, "backend": args.backend,
                        "clock": "wall" if live_clock else "sim", "loop": loop})
    text = [f"{d['participant']}: {d['done']}/{d['total']} trials" + (" (complete)" if d["complete"] else
            f" (stopped: {d['stopped']}; the same command resumes)" if d["stopped"] else " (paused; run again to resume)")
            + f" in {d['folder']}" + ("" if d["loop"] is None else
                                      f"; device loop {d['loop']['ticks']} ticks at {d['loop']['rate_hz']:.1f} Hz, "
                                      f"{d['loop']['overruns']} overruns, max gap {d['loop']['max_gap_us']:.0f} µs")
            for d in results]
    _emit(args, {"sessions": results}, "\n".join(text))
    return 0 if all(d["stopped"] is None for d in results) else 1


def _cmd_analyse(args: argparse.Namespace) -> int:
    _need_extra("psignifit", "pingouin")
    out = check_out_dir(args.out)
    from origami_haptics.study.analysis import analyse
    from origami_haptics.study.report import report_text

    a = analyse(args.folders, overdispersion=args.overdispersion, progress=not args.json)
    paths = a.write(out)
    _emit(args, {**a.to_dict(), "files": [str(p) for p in paths]},
          report_text(a) + "wrote " + ", ".join(str(p) for p in paths))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``ohd study`` and its subcommands to the ``ohd`` parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
    """
    ps = sub.add_parser("study", help="user studies: which DoFs matter (run with participants or simulated ones, "
                        "analyse to thresholds and statistics)", description=__doc__)
    ss = ps.add_subparsers(dest="study_command", required=True, metavar="SUBCOMMAND")

    pc = ss.add_parser("check", help="validate a study file against the device and print its plan")
    pc.add_argument("study", metavar="STUDY.toml", help="the study file (docs/study.md)")
    common(pc)
    pc.set_defaults(func=_cmd_check)

    pr = ss.add_parser("run", help="run or resume sessions of a study (simulated device in simulated time, or a "
                       "device in real time)",
                       description="Run one session per participant into OUT/sub-CODE/ses-N/ (trials CSV and "
                       "Parquet, per-trial tick logs, the study file, session.json). An interrupted session resumes "
                       "at its next trial when run again. A participant code (P01) answers in the live view's "
                       "participant page while the experimenter watches a second page; both addresses, each with "
                       "its own token, are printed (docs/study.md: the participant's and the experimenter's pages). "
                       "On a real device (--backend s826, with --calibration) or the simulated one on the wall clock "
                       "(--clock wall) the device is homed in its fixture and ticked at its rate for the whole "
                       "session under the safety supervisor, between trials too (docs/study.md: running a study on "
                       "the device); discrimination studies only.")
    pr.add_argument("study", metavar="STUDY.toml", help="the study file (docs/study.md)")
    pr.add_argument("--participant", action="append", required=True, metavar="CODE",
                    help="sim, sim:N or sim:A-B (simulated participants N or A..B; ',lapse=0.05' etc. override the "
                    "observer) or a participant code such as P01 (never a name), who answers in the participant's "
                    "page; repeatable")
    pr.add_argument("--session", type=count, default=1, help="session number (default 1)")
    pr.add_argument("--out", default="ohd-out/study", metavar="DIR", help="the study's data folder")
    from origami_haptics.cli._common import hardware_opts

    hardware_opts(pr)
    pr.add_argument("--calibration", metavar="FILE", help="calibration file (required with --backend s826)")
    pr.add_argument("--clock", choices=("sim", "wall"), default=None,
                    help="sim: simulated time, no sleeping (default with --backend sim); wall: the device ticked in "
                         "real time for the whole session (always on hardware; with --backend sim a rehearsal of it)")
    pr.add_argument("--soft-start", type=float, default=0.5, metavar="S",
                    help="on a device in real time: seconds over which the currents ramp in after enable")
    pr.add_argument("--max-gap", type=float, default=5.0, metavar="MS",
                    help="on a device in real time: stop safely when two writes are more than MS ms apart (default 5)")
    pr.add_argument("--max-missed", type=int, default=20, metavar="N",
                    help="on a device in real time: stop safely after N deadlines missed in a row (default 20)")
    pr.add_argument("--realtime", action="store_true",
                    help="on a device in real time: ask for SCHED_FIFO, pin to a CPU and lock memory")
    pr.add_argument("--priority", type=int, default=80, help="SCHED_FIFO priority with --realtime (default 80)")
    pr.add_argument("--cpu", type=int, default=-1, help="CPU to pin to with --realtime (default the last)")
    pr.add_argument("--max-trials", type=count, metavar="N", help="stop after N trials of this run (resume later)")
    pr.add_argument("--page", choices=("view", "plain"), default="view",
                    help="for a participant code: 'view' (default) serves the live 3-D view's participant mode (the "
                    "scene beside instructions, answer buttons and the arrow keys, progress, breaks, STOP and the "
                    "space bar; trials run at wall-clock pace), 'plain' the answers alone (trials in simulated time). "
                    "Either way an experimenter's page at a second address with its own token shows the trial, its "
                    "stimulus, recent responses, the live force and a STOP button; both on 127.0.0.1 only")
    pr.add_argument("--page-port", type=int, default=0, metavar="PORT",
                    help="port of both pages for a participant code (127.0.0.1 only; default any free)")
    pr.add_argument("--lsl", action="store_true", help="send trial events as LSL markers (stream ohd-study-markers)")
    common(pr)
    pr.set_defaults(func=_cmd_run)

    pa = ss.add_parser("analyse", help="fit, test and report the sessions under FOLDER…")
    pa.add_argument("folders", nargs="+", metavar="FOLDER", help="sub-…/ses-… folders or folders above them")
    pa.add_argument("--out", default="ohd-out/study-report", metavar="DIR", help="report folder")
    pa.add_argument("--overdispersion", action="store_true", help="let psignifit fit overdispersion (η)")
    pa.add_argument("--json", action="store_true", help="machine-readable output")
    pa.set_defaults(func=_cmd_analyse)
