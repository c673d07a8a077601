"""A study session on a device in real time: the one paced loop (:class:`control.loop.PacedLoop`) ticks the
pipeline for the whole session, and the session's logic runs beside it in a thread of its own.

On the simulated device a session steps the pipeline itself in simulated time (:mod:`study.run`). A real device
must be ticked at its rate from enable to the end, also while the participant answers or rests: its watchdog zeroes
the outputs 20 ms after the last kick, and a pipeline left without ticks trips its gap rule. So here:

- the **loop** (the caller's thread, normally the main one, so that SIGTERM and Ctrl-C reach it) ticks the pipeline
  at its rate on the wall clock. Between trials it commands nothing: the last trial's wrench has faded, the tactor
  holds its neutral pose at zero force;
- the **session** (a thread, :meth:`LiveSession.run`) chooses each trial's level, hands the loop the trial's wrench
  profile (:meth:`LiveSession.play`), waits for it to be played, then asks the participant, saves and goes on. Its
  waits (an answer, a break, writing a table) never hold up a tick.

A played trial checks on every tick what :class:`study.ticks.Guard` checks on the simulated device: the stop button
and the heartbeat before the tick, the pipeline's fault and the participant's limits after it. The stop button and
the faults are also checked between trials. Any of them, an error in a tick, Ctrl-C or SIGTERM ends the loop at zero
current (the loop's ``safe``); the session's thread then gets :class:`study.ticks.StudyStopped` from its next
:meth:`~LiveSession.play` and ends, keeping every finished trial (the same command resumes).

What reaches the finger is not measured on a real device (it has no force sensor): the wrench a trial records as
delivered is the pipeline's skin-model estimate from the encoders (:attr:`control.tick.TickRecord.wrench_achieved`).
"""

from __future__ import annotations

import threading
from typing import Callable

import numpy as np

from origami_haptics.control.loop import PacedLoop
from origami_haptics.errors import InputError
from origami_haptics.study.ticks import Guard, StudyStopped, TickLog, who_stopped

__all__ = ["LiveSession", "LiveTrial"]


class LiveTrial:
    """One trial's wrench profile, played by the loop (:meth:`LiveSession.play`).

    Parameters
    ----------
    wrench : numpy.ndarray, shape (n, 4)
        The wrench to command on each of n ticks [N, N, N, N·m].
    guard : study.ticks.Guard
        The run's rules for these ticks.
    log : study.ticks.TickLog
        Gets each tick's record and the skin-model wrench.

    Attributes
    ----------
    pad : numpy.ndarray, shape (n, 4)
        Skin-model wrench on the finger at each tick [N, N, N, N·m] (filled as played).
    played : int
        Ticks played so far.
    error : BaseException or None
        What ended the trial early.
    """

    def __init__(self, wrench: np.ndarray, guard: Guard, log: TickLog) -> None:
        w = np.asarray(wrench, dtype=float)
        if w.ndim != 2 or w.shape[1] != 4 or w.shape[0] < 1 or not np.all(np.isfinite(w)):
            raise InputError(f"a trial's wrench profile is (n ≥ 1, 4) finite values, got shape {w.shape}")
        self.wrench, self.guard, self.log = w, guard, log
        self.pad = np.zeros_like(w)
        self.played = 0
        self.error: BaseException | None = None
        self.finished = threading.Event()


class LiveSession:
    """Tick ``pipe`` on the paced loop while a session plays trials on it (module docstring).

    Parameters
    ----------
    pipe : control.haptic.HapticPipeline
        Opened, homed and enabled, with no world (direct wrench commands), on its backend.
    responder : study.ticks.Responder, optional
        The participant's side (its stop button is checked between trials too); :func:`study.run.run_session` sets
        it when it starts.
    fifo, spin : bool, float [s]
        The loop's sleeping (:class:`control.loop.PacedLoop`): ``fifo`` when real-time scheduling was granted.
        ``spin`` defaults to 0 (sleep to each deadline, as the bridge's loop): a loop that busy-waits holds the GIL
        between ticks, and the session's thread (choosing levels, writing tables between trials) would get it only
        by forced switches, each delaying a tick.
    max_missed : int
        Consecutive overruns that stop the loop.
    """

    def __init__(self, pipe: object, responder: object | None = None, *, fifo: bool = False, spin: float = 0.0,
                 max_missed: int = 20) -> None:
        self.pipe, self.responder = pipe, responder
        self._trial: LiveTrial | None = None
        self._t0 = float(pipe.t)
        self._ended = threading.Event()
        self._end_reason: str | None = None
        # switch_wait 0.1 ms: while the loop sleeps the session's thread has the GIL, and the loop, woken at its
        # deadline, waits for it at most that long before it is handed over (0.5 ms, the loop's default, let two
        # or three such waits pile up into gaps of 3-5 ms between trials on the project's VM)
        self.loop = PacedLoop(pipe.rate, self._step, safe=self._safe, clock="wall", fifo=fifo, spin=spin,
                              max_missed=max_missed, handle_signals=True, switch_wait=1e-4)
        self.stats = None

    # -- the session's side (its own thread) -----------------------------------------------------------------

    def play(self, wrench: np.ndarray, guard: Guard, log: TickLog) -> np.ndarray:
        """Have the loop play one trial's wrench profile, one row per tick, and wait until it has.

        Parameters
        ----------
        wrench : numpy.ndarray, shape (n, 4)
            [N, N, N, N·m] per tick.
        guard : study.ticks.Guard
        log : study.ticks.TickLog

        Returns
        -------
        numpy.ndarray, shape (n, 4)
            The skin-model wrench on the finger at each tick [N, N, N, N·m].

        Raises
        ------
        StudyStopped
            The trial or the loop was stopped (stop button, heartbeat, limits, a fault, Ctrl-C, SIGTERM).
        """
        trial = LiveTrial(wrench, guard, log)
        if self._ended.is_set():
            raise StudyStopped(f"the device loop has ended: {self._end_reason}")
        self._trial = trial  # one reference: the loop picks it up at its next tick
        while not trial.finished.wait(0.05):
            if self._ended.is_set() and not trial.finished.is_set():
                self._trial = None
                raise StudyStopped(f"the device loop ended: {self._end_reason}")
        self._trial = None
        if trial.error is not None:
            if isinstance(trial.error, StudyStopped):
                raise trial.error
            raise StudyStopped(f"error in a trial's tick: {type(trial.error).__name__}: {trial.error}")
        return trial.pad

    def settle(self, seconds: float) -> None:
        """Wait (the session's thread) while the loop ticks ``seconds`` more of pipeline time with nothing commanded:
        past the soft start before the first trial, so that every trial gets the full current.

        Parameters
        ----------
        seconds : float [s]

        Raises
        ------
        StudyStopped
            The loop ended meanwhile.
        """
        end = self.pipe.t + seconds
        while self.pipe.t < end:
            if self._ended.wait(0.01):
                raise StudyStopped(f"the device loop ended: {self._end_reason}")

    # -- the loop's side (the caller's thread) ----------------------------------------------------------------

    def run(self, session: Callable[["LiveSession"], object]) -> object:
        """Run ``session(self)`` in a thread while the loop ticks here; return what it returned.

        The loop ends when the session returns or raises, or earlier (a stop, a fault, Ctrl-C, SIGTERM: the
        session's next :meth:`play` then raises StudyStopped); it always ends at zero current.

        Parameters
        ----------
        session : callable
            ``session(live)``: plays its trials with :meth:`play`.

        Returns
        -------
        object
            What ``session`` returned.

        Raises
        ------
        BaseException
            What ``session`` raised (StudyStopped included); KeyboardInterrupt when Ctrl-C ended the loop.
        """
        box: dict = {}

        def body() -> None:
            try:
                box["value"] = session(self)
            except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread below
                box["error"] = exc
            finally:
                self.loop.stop("the session ended")

        worker = threading.Thread(target=body, name="ohd-study-session", daemon=True)
        worker.start()
        self.stats = self.loop.run(None)
        if worker.is_alive():  # the loop ended first (a stop, a fault, Ctrl-C): a session waiting for an answer
            stop = getattr(self.responder, "on_stop", None)  # or a break on the page is told, so it ends too
            if stop is not None:
                stop(f"the device loop ({self.stats.stop_reason})")
        worker.join()
        if "error" in box:
            raise box["error"]
        if self.stats.stop_reason == "interrupted (Ctrl-C)":
            raise KeyboardInterrupt
        return box.get("value")

    def _step(self, t: float, late: float) -> str | None:  # noqa: ARG002 - the loop's step signature
        pipe = self.pipe
        tp = self._t0 + t
        trial = self._trial
        if trial is None or trial.finished.is_set():
            # between trials: nothing commanded (the last trial's command has lapsed: zero force); the stop
            # button and the pipeline's rules still end the session at once
            responder = self.responder
            if responder is not None and responder.stop_requested(tp):
                who = who_stopped(responder)
                pipe.stop(f"{who} pressed stop")
                return f"{who} pressed stop between trials; force is off"
            pipe.step(None, tp, record=False)
            return pipe.fault
        try:
            i = trial.played
            if trial.guard.fresh(tp):  # a lapsed heartbeat: no refresh, the pipeline fades the force out
                pipe.command_wrench(trial.wrench[i], lifetime=pipe.hold)
            rec = pipe.step(None, tp, record=True)
            trial.pad[i] = rec.wrench_achieved
            trial.log.add(rec, trial.pad[i])  # logged first: the record of a tick that stops the run is kept
            trial.guard.check(rec)
        except BaseException as exc:  # noqa: BLE001 - StudyStopped, or any failure in the tick: safe state
            trial.error = exc
            if pipe.fault is None:
                pipe.stop(f"the study stopped: {exc}")
            trial.finished.set()
            return str(exc)
        trial.played = i + 1
        if trial.played == trial.wrench.shape[0]:
            trial.finished.set()
        return None

    def _safe(self, reason: str | None) -> None:
        try:
            self.pipe.stop(None if reason is None or reason == self.pipe.fault or reason == "the session ended"
                           else reason)
        finally:
            self._end_reason = reason or "the session ended"
            self._ended.set()
            trial = self._trial
            if trial is not None and not trial.finished.is_set():
                trial.error = StudyStopped(f"the device loop ended: {self._end_reason}")
                trial.finished.set()

