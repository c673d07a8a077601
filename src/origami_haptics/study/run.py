"""Running a session of a study: ``ohd study run STUDY.toml --participant P01|sim:…``.

The data folder is BIDS-like, one per participant and session (``OUT/sub-P01/ses-1/``):

- ``sub-P01_ses-1_task-NAME_trials.csv`` and ``.parquet``: one row per trial, every stimulus parameter, the
  condition and its DoFs, the response and the times (columns in docs/study.md; SI units);
- ``sub-P01_ses-1_task-NAME_ticks/trial-0001.parquet``…: the run log of each trial, every tick (study.ticks);
- ``study.toml`` (the study file as run) and ``session.json`` (software version, the study file's SHA-256,
  the participant code, the condition order, the backend, the status and its events).

A session interrupted (stop, closed page, Ctrl-C, a fault) keeps every finished trial; the same command resumes at
the next trial. The random stream of a trial depends only on the study's seed, the participant, the session and
the trial number, and the QUEST+ state is rebuilt from the saved answers, so a resumed session is the session an
uninterrupted one would have been. On the simulated device the session steps the pipeline in simulated time (no
wall clock); on a device ticked in real time (``live``, :mod:`study.live`: a real board, or the simulated device
rehearsing on the wall clock) the one paced loop ticks it and the session plays each trial's wrench profile on it.
"""

from __future__ import annotations

import json
import math
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from origami_haptics.errors import StudyFileError
from origami_haptics.study.discrimination import delivered_cue, run_discrimination_trial, trial_wrench
from origami_haptics.study.observer import ConstantLevels, SimulatedObserver, parse_participant
from origami_haptics.study.schedule import orders, participant_z, schedule, trial_rng
from origami_haptics.study.spec import Discrimination, Study
from origami_haptics.study.helper import SessionHelper
from origami_haptics.study.ticks import Guard, StudyStopped, TickLog

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["SimulatedParticipant", "SessionResult", "SessionHelper", "session_folder", "run_session", "lsl_outlet"]  # SessionHelper: study.helper's


class SimulatedParticipant:
    """The simulated participant (``--participant sim:…``): the observer of a discrimination study, the grasp
    controller of a manipulation study; ``lapse_at`` / ``stop_at`` [s of pipeline time] inject a heartbeat lapse
    (a closed page) or a press of the stop button, for the safety tests.

    Parameters
    ----------
    observer : study.observer.SimulatedObserver or None
        Answers the discrimination trials; None for a manipulation study (the grasp controller runs in the trial).
    lapse_at, stop_at : float [s]
        Pipeline time of the heartbeat lapse and of the stop press (inf: never).
    """

    def __init__(self, observer: SimulatedObserver | None, *, lapse_at: float = math.inf,
                 stop_at: float = math.inf) -> None:
        self.observer, self.lapse_at, self.stop_at = observer, lapse_at, stop_at

    def alive(self, t: float) -> bool:
        """Heartbeat: fresh until ``lapse_at``.

        Parameters
        ----------
        t : float [s]
            Pipeline time.

        Returns
        -------
        bool
        """
        return t < self.lapse_at

    def stop_requested(self, t: float) -> bool:
        """The stop button, pressed at ``stop_at``.

        Parameters
        ----------
        t : float [s]
            Pipeline time.

        Returns
        -------
        bool
        """
        return t >= self.stop_at

    def answer(self, condition: str, delivered: float, rng: np.random.Generator) -> tuple[int, float]:
        """The simulated observer's answer to a delivered cue (:meth:`SimulatedObserver.respond`).

        Parameters
        ----------
        condition : str
        delivered : float
            Signed delivered cue [N or N·m].
        rng : numpy.random.Generator
            The trial's random stream.

        Returns
        -------
        (int, float)
            The answer (+1 or −1) and the response time [s], NaN (simulated).
        """
        return self.observer.respond(condition, delivered, rng), math.nan

    def rest(self, seconds: float) -> None:
        """A break: nothing to wait for in simulated time.

        Parameters
        ----------
        seconds : float [s]
            The break's length (ignored).
        """


@dataclass(frozen=True)
class SessionResult:
    """What a run did: the folder, trials done of the session's total, and whether it is complete.

    Attributes
    ----------
    folder : pathlib.Path
        The session's folder.
    done, total : int
        Trials saved (over every call) and the session's trials.
    complete : bool
    stopped : str or None
        Why the run stopped early (stop, lapsed heartbeat, limit, fault); None otherwise.
    """

    folder: Path
    done: int
    total: int
    complete: bool
    stopped: str | None = None


def session_folder(out: object, code: str, session: int) -> Path:
    """``OUT/sub-CODE/ses-N`` (BIDS-like).

    Parameters
    ----------
    out : str or pathlib.Path
        The study's data folder.
    code : str
        The participant code.
    session : int

    Returns
    -------
    pathlib.Path
    """
    return Path(out) / f"sub-{code}" / f"ses-{int(session)}"


def _stem(study: Study, code: str, session: int) -> str:
    return f"sub-{code}_ses-{int(session)}_task-{study.name}"


def _read_meta(folder: Path) -> dict | None:
    f = folder / "session.json"
    return json.loads(f.read_text(encoding="utf-8")) if f.exists() else None


def _write_meta(folder: Path, meta: dict) -> None:
    tmp = folder / "session.json.tmp"
    tmp.write_text(json.dumps(meta, indent=2), encoding="utf-8")
    tmp.replace(folder / "session.json")  # atomic: a crash leaves the old file or the new one


def _level_rules(study: Study, code: str, session: int, done: list[dict], helper: "SessionHelper") -> dict:
    """Per condition, the level rule with the saved answers replayed (resume)."""
    task = study.task
    rules = {}
    for c in study.conditions:
        if task.method == "quest+":
            rules[c.name] = helper.quest_plus(task.levels)
        else:
            rules[c.name] = ConstantLevels(task.levels, study.design.trials_per_condition,
                                           trial_rng(study.seed, code, session, 1_000_000 + study.conditions.index(c)))
    for r in done:
        if not r["practice"]:
            rules[r["condition"]].update(r["level"], bool(r["correct"]))
    return rules


def run_session(study: Study, participant: str, out: object, *, model: "DeviceModel | None" = None,
                session: int = 1, max_trials: int | None = None, responder: object | None = None,
                lsl: object = False, progress: bool = False,
                on_tick: Callable[[object], None] | None = None, live: object | None = None,
                backend: str = "sim", files: "SessionHelper | None" = None) -> SessionResult:
    """Run (or resume) one session of ``study`` for ``participant`` on the simulated device, or on ``live``.

    Parameters
    ----------
    study : Study
    participant : str
        ``sim``, ``sim:N[,key=value…]`` (observer.parse_participant) or a participant code (needs ``responder``).
    out : str or pathlib.Path
        The study's data folder (``sub-…/ses-…`` is made inside).
    model : DeviceModel, optional
        Default the paper's device.
    session : int
    max_trials : int, optional
        Stop after this many trials of this call (an interruption, for tests and pilots).
    responder : object, optional
        The participant's side (study.ticks.Responder plus ``answer`` and ``rest``; and, if it has them,
        ``progress(done, total)``, ``trial_started(info)`` and ``trial_done(row)``, which a page shows); default the
        simulated one.
    lsl : bool or pylsl.StreamOutlet
        Send trial events as LSL markers (stream ``ohd-study-markers``, :func:`lsl_outlet`; needs pylsl, the [lab]
        extra), or into this outlet.
    progress : bool
        A tqdm bar over the trials.
    on_tick : callable, optional
        ``on_tick(record)`` with every trial tick's control.tick.TickRecord (study.ticks.Guard), in the thread that
        ticks (the run's, or ``live``'s loop): the live view's frames, the experimenter's live force.
    live : study.live.LiveSession, optional
        Play the trials on this device ticked in real time (discrimination studies; call from ``live.run``), its
        pipeline built with the study's limits; default: a simulated device per block, in simulated time.
    backend : str
        The backend's name, for ``session.json`` (with ``live``).
    files : SessionHelper, optional
        Who writes the tables and runs QUEST+ (default: this thread; beside a live device's loop, pass
        ``SessionHelper(process=True)``).

    Returns
    -------
    SessionResult

    Raises
    ------
    StudyFileError
        The folder holds a session of another study file or participant.
    """
    from origami_haptics import __version__
    from origami_haptics.model import default_model

    model = default_model() if model is None else model
    code, index, overrides = parse_participant(participant)
    if responder is None:
        if overrides is None:
            raise StudyFileError(f"participant {code!r} needs a participant interface; only the simulated "
                                 "participant (--participant sim[:N]) runs without one (docs/study.md: running a real study)")
        ob = SimulatedObserver.of(study, index, overrides) if isinstance(study.task, Discrimination) else None
        responder = SimulatedParticipant(ob)
    if live is not None and not isinstance(study.task, Discrimination):
        raise StudyFileError(f"study {study.name!r} is a manipulation study: on a device in real time it needs a "
                             "tracked finger and a grasp the participant makes, which is not built yet (run it on "
                             "the simulated device in simulated time: --backend sim)")
    if live is not None:
        live.responder = responder  # its stop button ends the session between trials too
    rows_order = orders(len(study.conditions), study.design.counterbalance)
    order = rows_order[index % len(rows_order)]
    names = [c.name for c in study.conditions]
    plan = schedule(names, order, study.design.trials_per_condition, study.design.practice_trials,
                    study.design.break_every)
    folder = session_folder(out, code, session)
    folder.mkdir(parents=True, exist_ok=True)
    stem = _stem(study, code, session)
    meta = _read_meta(folder)
    done: list[dict] = []
    if meta is not None:
        if meta.get("study_sha256") != study.digest:
            raise StudyFileError(f"{folder} holds a session of another version of study {meta.get('study')!r} "
                                 "(the study file changed): use a new --out or --session")
        import pandas as pd

        csv = folder / f"{stem}_trials.csv"
        done = pd.read_csv(csv).to_dict("records") if csv.exists() else []
    else:
        meta = {"study": study.name, "study_sha256": study.digest, "participant": code, "session": int(session),
                "order": [names[i] for i in order], "design_row": index % len(rows_order),
                "backend": backend if live is not None else "sim", "clock": "wall" if live is not None else "sim",
                "software": f"origami-haptics {__version__}", "model": model.name, "status": "started",
                "events": []}
        (folder / "study.toml").write_text(study.source, encoding="utf-8")
    meta["events"].append({"wall": _now(), "event": "start" if not done else f"resume at trial {len(done) + 1}"})
    _write_meta(folder, meta)
    ticks_dir = folder / f"{stem}_ticks"
    ticks_dir.mkdir(exist_ok=True)
    markers = (lsl_outlet() if lsl is True else lsl) if lsl else None
    files = SessionHelper() if files is None else files
    rules = _level_rules(study, code, session, done, files) if isinstance(study.task, Discrimination) else {}
    todo = plan[len(done):]
    if max_trials is not None:
        todo = todo[:max_trials]
    stopped = None
    pipe = block_key = world_block = None
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(plan), initial=len(done), unit="trial", desc=f"{study.name} sub-{code}")
    try:
        if live is not None and todo:  # past the soft start (the currents ramp in over it) before the first trial
            live.settle(live.pipe.soft_start_ticks / live.pipe.rate + 0.05)
        for trial in todo:
            cond = study.condition(trial.condition)
            rng = trial_rng(study.seed, code, session, trial.number)
            if trial.break_before:
                meta["events"].append({"wall": _now(), "event": f"break before trial {trial.number}"})
                responder.rest(study.design.break_seconds)
            if live is not None:  # one device for the session: the block's mask is set between its trials
                if block_key != trial.block:
                    live.pipe.set_mask(cond.mask)
                    block_key = trial.block
                row = _discrimination_row(study, cond, trial,
                                          Guard(live.pipe, responder, study.limits.vector, on_tick), rules, rng,
                                          ticks_dir, markers, files, live)
            elif isinstance(study.task, Discrimination):
                if block_key != trial.block:  # a pipeline per block: the mask is the condition's
                    if pipe is not None:
                        pipe.close()
                    pipe, block_key = _pipeline(model, None, cond.mask, study.limits.vector), trial.block
                row = _discrimination_row(study, cond, trial, Guard(pipe, responder, study.limits.vector, on_tick),
                                          rules, rng, ticks_dir, markers, files)
            else:
                from origami_haptics.study.manipulation import manipulation_world

                world, world_block = manipulation_world(study.task)
                pipe = _pipeline(model, world, cond.mask, study.limits.vector)
                row = _manipulation_row(study, cond, trial, Guard(pipe, responder, study.limits.vector, on_tick),
                                        world_block, ticks_dir, markers, _grip(study, index, rng), files)
                pipe.close()
                pipe = None
            done.append(row)
            files.trials(done, folder, stem)
            _tell(responder, "trial_done", row)
            _tell(responder, "progress", len(done), len(plan))
            if bar is not None:
                bar.update(1)
    except StudyStopped as exc:
        stopped = str(exc)
    except KeyboardInterrupt:
        stopped = "interrupted (Ctrl-C)"
        raise
    finally:
        if pipe is not None:
            pipe.stop()
            pipe.close()
        if bar is not None:
            bar.close()
        complete = len(done) == len(plan)
        meta["status"] = "complete" if complete else "interrupted"
        meta["events"].append({"wall": _now(), "event": stopped or ("complete" if complete else
                                                                    f"paused after trial {len(done)}")})
        _write_meta(folder, meta)
    return SessionResult(folder, len(done), len(plan), len(done) == len(plan), stopped)


def _tell(responder: object, what: str, *args: object) -> None:
    """Call the responder's optional ``what`` (a page shows it; the simulated participant has none)."""
    fn = getattr(responder, what, None)
    if fn is not None:
        fn(*args)


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def _pipeline(model: "DeviceModel", world: object, mask: tuple, limits: np.ndarray) -> object:
    from origami_haptics.sim.backend import simulated_pipeline

    kw = {}
    if world is not None:
        from origami_haptics.haptics.frames import FingerFrames

        kw["frames"] = FingerFrames()
    # the participant's limits go into the pipeline's clip rule (never more, before any write); the run's Guard
    # checks the commanded wrench against them again after each tick
    pipe = simulated_pipeline(model, world, mask=mask, limits=limits, **kw)
    # past the soft start (currents ramp in over it after enable) before the first trial, so every trial of a block
    # gets the full current: no command (a direct pipeline) or no finger seen (a world) meanwhile
    nan = np.full((2, 7), np.nan)
    for _ in range(pipe.soft_start_ticks + int(0.05 * pipe.rate)):
        pipe.step(nan if world is not None else None, record=False)
    return pipe


def lsl_outlet():  # noqa: ANN201 - pylsl.StreamOutlet
    """The study's LSL marker outlet: stream ``ohd-study-markers`` (type Markers, one string per event).

    Returns
    -------
    pylsl.StreamOutlet

    Raises
    ------
    StudyFileError
        pylsl is not installed.
    """
    try:
        import pylsl
    except ImportError:
        raise StudyFileError("--lsl needs pylsl (pip install 'origami-haptics[lab]')") from None
    info = pylsl.StreamInfo("ohd-study-markers", "Markers", 1, 0, "string", "ohd-study")
    return pylsl.StreamOutlet(info)


def _mark(markers: object, text: str) -> None:
    if markers is not None:
        markers.push_sample([text])


@contextmanager
def _kept(log: TickLog, trial: object, ticks_dir: Path, files: SessionHelper):  # noqa: ANN202
    """Keep the ticks of a trial that was stopped (``trial-0007-stopped.parquet``): the record of the stop."""
    try:
        yield
    except StudyStopped:
        files.ticks(log, trial.number, ticks_dir / f"trial-{trial.number:04d}-stopped.parquet")
        raise


def _base_row(study: Study, cond: object, trial: object, t0: float) -> dict:
    return {"trial": trial.number, "block": trial.block, "condition": cond.name, "dofs": "+".join(cond.dofs),
            "practice": trial.practice, "index": trial.index, "t_start": t0, "wall_time": _now()}


def _discrimination_row(study, cond, trial, guard, rules, rng, ticks_dir, markers, files, live=None) -> dict:  # noqa: ANN001
    task, pipe, responder = study.task, guard.pipe, guard.responder
    rule = rules[cond.name]
    level = float(max(task.levels)) if trial.practice else rule.next(rng)
    sign = 1 if rng.random() < 0.5 else -1
    log = TickLog()
    row = _base_row(study, cond, trial, pipe.t)
    _mark(markers, f"trial_start {trial.number} {cond.name} level={level:.6g} sign={sign}")
    _tell(responder, "trial_started", {**row, "cue": task.cue, "level": level, "sign": sign})
    with _kept(log, trial, ticks_dir, files):
        if live is None:
            delivered = run_discrimination_trial(pipe, task, level, sign, guard, log)
        else:  # played by the device's loop; what reached the finger is the skin model's estimate (study.live)
            wrench, plateau, baseline = trial_wrench(task, level, sign, pipe.rate)
            delivered = delivered_cue(task, live.play(wrench, guard, log), plateau, baseline)
    answer, rt = responder.answer(cond.name, delivered, rng)
    correct = int(answer == sign)
    _mark(markers, f"response {trial.number} answer={answer} correct={correct}")
    if not trial.practice:
        rule.update(level, bool(correct))
    files.ticks(log, trial.number, ticks_dir / f"trial-{trial.number:04d}.parquet")
    row.update({"cue": task.cue, "method": task.method, "level": level, "sign": sign, "delivered": delivered,
                "response": answer, "correct": correct, "rt": rt, "ticks": len(log.rows)})
    return row


def _grip(study: Study, index: int, rng: np.random.Generator) -> object:
    """The simulated participant's grasp on this trial (spec.Grasp: its own target grip, jittered per trial)."""
    from dataclasses import replace

    z = participant_z(study.seed, index)
    g = study.grasp
    return replace(g, target_grip=g.target_grip * math.exp(g.spread * z + 0.05 * float(rng.standard_normal())))


def _manipulation_row(study, cond, trial, guard, block, ticks_dir, markers, grasp, files) -> dict:  # noqa: ANN001
    from origami_haptics.study.manipulation import run_manipulation_trial

    pipe = guard.pipe
    log = TickLog()
    row = _base_row(study, cond, trial, pipe.t)
    _mark(markers, f"trial_start {trial.number} {cond.name}")
    _tell(guard.responder, "trial_started", dict(row))
    with _kept(log, trial, ticks_dir, files):
        m = run_manipulation_trial(pipe, block, study.task, grasp, cond.mask, guard, log)
    _mark(markers, f"trial_end {trial.number}")
    files.ticks(log, trial.number, ticks_dir / f"trial-{trial.number:04d}.parquet")
    row.update(m.to_dict())
    row.update({"target_grip": grasp.target_grip, "ticks": len(log.rows)})
    return row
