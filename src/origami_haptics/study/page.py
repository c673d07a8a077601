"""The participant's side of a run through a page: what the participant's page and the experimenter's page show,
and what their buttons do to the run.

:class:`PageResponder` is the run's responder (study.ticks.Responder, plus ``answer``, ``rest``, ``progress``,
``trial_started``, ``trial_done``) and, on the other side, the object that the live view's participant panel
(``view.panel.PanelServer``, which serves both pages on 127.0.0.1 behind their tokens) reads and calls: its
``participant_state``, ``experimenter_state``, ``on_beat``, ``on_answer``, ``on_continue``, ``on_stop`` and
``on_close`` are the panel's protocol (``view.panel.PanelProtocol``). The study does not import the view, nor the
view the study: ``ohd study run`` (cli) hands this object to the panel.

The page sends a heartbeat every 100 ms; :meth:`PageResponder.alive` is true while the last one is younger than
``timeout`` on ``clock`` (the wall clock; a test passes the simulated one), so a frozen page is a lapsed heartbeat
and a closed page (``on_close``, sent as it unloads) one at once: the run then no longer refreshes the force, the
pipeline's own heartbeat fades it out, and the run stops (study.ticks.Guard). A stop from either page sets a flag
that the run checks before every tick (zero current at once). The participant's state never holds the stimulus
(the level, the sign, the right answer): only the experimenter's does.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from typing import Callable

import numpy as np

from origami_haptics.errors import InputError, StudyFileError

__all__ = ["PageResponder", "labels_for", "RECENT"]

#: Responses the experimenter's page lists (the newest first).
RECENT = 10


class PageResponder:
    """The participant's side through the participant's and the experimenter's pages (module docstring).

    Parameters
    ----------
    title, instructions : str
    labels : (str, str)
        The two answers' labels (−1, +1), e.g. ("counter-clockwise", "clockwise").
    participant : str
        The participant code, shown on the experimenter's page.
    timeout : float [s]
        Heartbeat age after which the page counts as gone (on ``clock``).
    answer_timeout : float [s]
        How long :meth:`answer` waits.
    clock : callable
        Seconds, monotonic: the heartbeat's and the response time's clock (default the wall clock,
        time.monotonic; a test passes the pipeline's simulated time).
    """

    def __init__(self, title: str, instructions: str, labels: tuple[str, str], *, participant: str = "",
                 timeout: float = 0.5, answer_timeout: float = 600.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not (math.isfinite(timeout) and timeout > 0 and math.isfinite(answer_timeout) and answer_timeout > 0):
            raise InputError(f"timeout and answer_timeout must be finite and > 0 s, got {timeout!r}, "
                                 f"{answer_timeout!r}")
        self.timeout, self.answer_timeout, self.clock = float(timeout), float(answer_timeout), clock
        self._lock = threading.Condition()
        self._beat = -math.inf
        self.stopped_by: str | None = None
        self._answer: tuple[int, int, float] | None = None
        self._continue = False
        self.state = {"title": title, "text": instructions, "progress": "", "neg": labels[0], "pos": labels[1],
                      "asking": None, "resting": False}
        self.trial = 0
        self.participant = participant
        self.current: dict = {}
        self.recent: deque = deque(maxlen=RECENT)
        self._rec = None

    def wait_ready(self, timeout: float, url: str = "") -> None:
        """Wait until the page sends its first heartbeat (at most ``timeout`` seconds of wall time).

        Parameters
        ----------
        timeout : float [s]
            Wall-clock time to wait.
        url : str
            The page's address, for the error.

        Raises
        ------
        StudyFileError
            No page within ``timeout``.
        """
        end = time.monotonic() + timeout
        with self._lock:
            while not self.alive(0.0):
                if time.monotonic() > end:
                    raise StudyFileError(f"the participant's page did not open within {timeout:g} s ({url})")
                self._lock.wait(0.05)

    # -- Responder (the run's thread) -----------------------------------------------------------------------------

    def alive(self, t: float) -> bool:  # noqa: ARG002 - the page's heartbeat is on its own clock
        """Whether the page's last heartbeat is younger than ``timeout`` (on ``clock``).

        Parameters
        ----------
        t : float [s]
            Pipeline time (unused: the page's heartbeat is on ``clock``).

        Returns
        -------
        bool
        """
        return self.clock() - self._beat < self.timeout

    def stop_requested(self, t: float) -> bool:  # noqa: ARG002
        """Whether stop was pressed on either page (at any time since they opened); :attr:`stopped_by` says whose.

        Parameters
        ----------
        t : float [s]
            Pipeline time (unused).

        Returns
        -------
        bool
        """
        return self.stopped_by is not None

    def answer(self, condition: str, delivered: float, rng: np.random.Generator) -> tuple[int, float]:  # noqa: ARG002
        """Wait for the participant's answer to the trial just presented.

        Parameters
        ----------
        condition : str
        delivered : float
        rng : numpy.random.Generator
            Unused: the participant answers (same call as the simulated participant's).

        Returns
        -------
        (int, float)
            The answer (−1 or +1, the labels' order) and the response time [s] (on ``clock``, from the question).

        Raises
        ------
        StudyStopped
            Stop pressed, the page gone for longer than ``timeout``, or no answer within ``answer_timeout``.
        """
        from origami_haptics.study.ticks import StudyStopped

        self.trial += 1
        t0, w0 = self.clock(), time.monotonic()
        with self._lock:
            self._answer = None
            self.state.update(asking=self.trial, text="Which way? Answer with the buttons or the arrow keys.")
            while self._answer is None:
                if self.stopped_by is not None:
                    raise StudyStopped(f"{self.stopped_by} pressed stop")
                if not self.alive(0.0) and self.clock() - t0 > self.timeout:
                    raise StudyStopped("the participant's page stopped answering")
                if time.monotonic() - w0 > self.answer_timeout:
                    raise StudyStopped(f"no answer within {self.answer_timeout:g} s")
                self._lock.wait(0.05)
            _, a, t1 = self._answer
            self.state.update(asking=None, text="Feel the next one…")
        return a, t1 - t0

    def rest(self, seconds: float) -> None:
        """A break: the page shows it; it ends after ``seconds`` or when the participant presses continue.

        Parameters
        ----------
        seconds : float [s]
            Longest break (wall clock).
        """
        with self._lock:
            self._continue = False
            self.state.update(resting=True, text=f"Break: rest for up to {seconds:g} s, then press continue.")
            end = time.monotonic() + seconds
            while not self._continue and self.stopped_by is None and time.monotonic() < end:
                self._lock.wait(0.1)
            self.state.update(resting=False, text="")

    def progress(self, done: int, total: int) -> None:
        """Show the progress ("trial ``done`` of ``total``").

        Parameters
        ----------
        done, total : int
            Trials finished and the session's trials.
        """
        self.state["progress"] = f"trial {done} of {total}"

    def trial_started(self, info: dict) -> None:
        """The trial now presented (for the experimenter's page: its number, condition and stimulus).

        Parameters
        ----------
        info : dict
            The trial's row so far (``trial``, ``block``, ``condition``, ``practice``; ``cue``, ``level`` [N or
            N·m], ``sign`` in a discrimination).
        """
        self.current = {k: _plain(v) for k, v in info.items()}

    def trial_done(self, row: dict) -> None:
        """A finished trial's row (for the experimenter's list of recent responses).

        Parameters
        ----------
        row : dict
            The trial's saved row (units as the trials file's).
        """
        keep = ("trial", "condition", "practice", "level", "sign", "response", "correct", "rt", "completion_time")
        self.recent.appendleft({k: _plain(row[k]) for k in keep if k in row})

    def observe(self, rec: object) -> None:
        """Every tick (study.ticks.Guard's ``on_tick``): keep the newest record for the live force. One reference
        assigned, nothing computed: it runs between ticks.

        Parameters
        ----------
        rec : control.tick.TickRecord
        """
        self._rec = rec

    # -- PanelProtocol (the pages' threads) -----------------------------------------------------------------------

    def participant_state(self) -> dict:
        """What the participant's page shows (no stimulus in it).

        Returns
        -------
        dict
            ``title``, ``text``, ``progress``, ``neg`` and ``pos`` (the answers' labels), ``asking`` (the trial
            number asked, or None), ``resting`` (a break), ``stopped`` (bool).
        """
        return {**self.state, "stopped": self.stopped_by is not None}

    def experimenter_state(self) -> dict:
        """What the experimenter's page shows.

        Returns
        -------
        dict
            ``participant``, ``progress``, ``trial`` (the current trial's number, condition and stimulus),
            ``asking``, ``resting``, ``recent`` (the last :data:`RECENT` responses, newest first), ``page_alive``,
            ``stopped_by``, and ``live``: pipeline time ``t`` [s], commanded wrench ``command`` and skin-model
            wrench ``achieved`` (Fx, Fy, Fz [N], Mz [N·mm]), ``currents`` [mA] of the newest tick (None before one).
        """
        rec = self._rec
        live = None if rec is None else {
            "t": float(rec.t), "command": _newton_mm(rec.wrench_command), "achieved": _newton_mm(rec.wrench_achieved),
            "currents": [float(c) * 1e3 for c in rec.currents]}
        return {"participant": self.participant, "progress": self.state["progress"], "trial": dict(self.current),
                "asking": self.state["asking"], "resting": self.state["resting"], "recent": list(self.recent),
                "page_alive": self.alive(0.0), "stopped_by": self.stopped_by, "live": live}

    def on_beat(self) -> None:
        """The participant's page is open (a heartbeat)."""
        with self._lock:
            self._beat = self.clock()
            self._lock.notify_all()

    def on_close(self) -> None:
        """The participant's page is closing: its heartbeat lapses now, not after ``timeout``."""
        with self._lock:
            self._beat = -math.inf
            self._lock.notify_all()

    def on_stop(self, who: str) -> None:
        """Stop pressed on a page: the run zeroes the current before its next tick.

        Parameters
        ----------
        who : str
            Whose page, e.g. "the participant", "the experimenter" (the first press is kept).
        """
        with self._lock:
            self.stopped_by = self.stopped_by or who
            self._lock.notify_all()

    def on_continue(self) -> None:
        """Continue pressed: a break ends."""
        with self._lock:
            self._continue = True
            self._lock.notify_all()

    def on_answer(self, trial: int, answer: int) -> None:
        """An answer from the participant's page.

        Parameters
        ----------
        trial : int
            The trial it answers (the page's ``asking``).
        answer : int
            −1 or +1 (the labels' order).

        Raises
        ------
        ValueError
            An answer other than −1 or +1, or to a trial that is not being asked (late, early, or twice): refused.
        """
        if answer not in (-1, 1) or isinstance(answer, bool):
            raise ValueError(f"answer must be -1 or +1, got {answer!r}")
        with self._lock:
            asking = self.state["asking"]
            if asking is None or trial != asking or self._answer is not None:
                raise ValueError(f"trial {trial!r} is not being asked (now: {asking if asking else 'none'})")
            self._answer = (trial, answer, self.clock())
            self._lock.notify_all()


def _plain(v: object) -> object:
    """A JSON value of a row's entry (numpy scalars to Python ones, NaN to None)."""
    if isinstance(v, (np.generic,)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _newton_mm(w: np.ndarray) -> list[float]:
    """(Fx, Fy, Fz [N], Mz [N·m]) to the pages' units (N, N, N, N·mm)."""
    return [float(w[0]), float(w[1]), float(w[2]), float(w[3]) * 1e3]


def labels_for(cue: str) -> tuple[str, str]:
    """The two answers of a direction judgement on ``cue`` (the experimenter says which way is which).

    Parameters
    ----------
    cue : {"fx", "fy", "fz", "mz"}

    Returns
    -------
    (str, str)
        The labels of the answers −1 and +1.

    Raises
    ------
    StudyFileError
        Another cue.
    """
    if cue not in ("fx", "fy", "fz", "mz"):
        raise StudyFileError(f"no answer labels for cue {cue!r}")
    return {"mz": ("turn −", "turn +"), "fz": ("less", "more")}.get(cue, (f"−{cue[1]}", f"+{cue[1]}"))
