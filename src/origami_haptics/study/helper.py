"""A session's heavy work between trials, in the session's thread or in a child process of its own
(:class:`SessionHelper`): the trials table, the tick logs and the QUEST+ rules. Beside a device ticked in real time
(:mod:`study.live`) it runs in the child, so that it never holds the loop's GIL."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from origami_haptics.errors import StudyStopped
from origami_haptics.study.observer import QuestPlusLevels
from origami_haptics.study.ticks import TickLog, tick_frame

__all__ = ["SessionHelper"]


def _save_trials(rows: list[dict], folder: Path, stem: str) -> None:
    import pandas as pd

    df = pd.DataFrame(rows)
    df.to_csv(folder / f"{stem}_trials.csv", index=False)
    df.to_parquet(folder / f"{stem}_trials.parquet", index=False)


def _save_ticks(a: np.ndarray, trial: int, path: Path) -> None:
    tick_frame(a, trial).to_parquet(path, index=False)


def _warm_writer() -> bool:
    import importlib.util

    import pandas  # noqa: F401
    import pyarrow.parquet  # noqa: F401

    if importlib.util.find_spec("questplus") is not None:
        import questplus  # noqa: F401
    return True


_QP: dict = {}  # the child process's QUEST+ rules, by the helper's key


def _qp_new(key: int, levels: tuple) -> None:
    _QP[key] = QuestPlusLevels(levels)


def _qp_next(key: int) -> float:
    return _QP[key].next(None)


def _qp_update(key: int, level: float, correct: bool) -> None:
    _QP[key].update(level, correct)


class _RemoteQuestPlus:
    """A QUEST+ rule kept in a :class:`SessionHelper`'s child process (the same calls as QuestPlusLevels)."""

    def __init__(self, helper: "SessionHelper", key: int) -> None:
        self.helper, self.key = helper, key

    def next(self, rng: object) -> float:  # noqa: ARG002 - QUEST+ is deterministic
        return float(self.helper._call(_qp_next, self.key))  # noqa: SLF001

    def update(self, level: float, correct: bool) -> None:
        self.helper._call(_qp_update, self.key, float(level), bool(correct))  # noqa: SLF001


def _helper_main(conn: object) -> None:
    """The helper child: call each (function, arguments) received, answer (True, value) or (False, exception)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the run's to handle: a write under way finishes
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        fn, args = msg
        try:
            conn.send((True, fn(*args)))
        except Exception as exc:  # noqa: BLE001 - handed back to the session
            conn.send((False, exc))


class SessionHelper:
    """A session's heavy work between trials, its tables and tick logs and its QUEST+ rules: in the calling thread,
    or (``process=True``) in a child process of its own, the session waiting for each call to finish.

    A session beside a device's loop (:mod:`study.live`) does this work in a child: building and writing a table,
    or a QUEST+ step (xarray over its parameter grid, about 15 ms), holds the GIL for milliseconds at a time (the
    trials table: up to 10 ms on the project's VM), which the ticking loop would feel as a gap, and its gap rule
    (5 ms) would stop the session (measured on the wall-clock rehearsal: a stop after 3 to 12 trials with the work
    in the session's thread, none with it here). The child ignores Ctrl-C, so a write under way finishes when the
    run is interrupted.

    Parameters
    ----------
    process : bool
        Write in a child process (started, with pandas and pyarrow imported, before this returns).
    """

    def __init__(self, process: bool = False) -> None:
        self._conn = self._child = None
        self._rules = 0
        if process:
            import multiprocessing

            # a plain pipe to one child, not a process pool: a pool's own feeder and manager threads would be two
            # more threads asking the loop's process for the GIL on every call
            ctx = multiprocessing.get_context("spawn")
            self._conn, there = ctx.Pipe()
            self._child = ctx.Process(target=_helper_main, args=(there,), name="ohd-study-helper", daemon=True)
            self._child.start()
            there.close()
            self._call(_warm_writer)

    def trials(self, rows: list[dict], folder: Path, stem: str) -> None:
        """Write the trials table (CSV and Parquet) of ``rows``.

        Parameters
        ----------
        rows : list of dict
        folder : pathlib.Path
        stem : str
        """
        self._call(_save_trials, rows, folder, stem)

    def ticks(self, log: TickLog, trial: int, path: Path) -> None:
        """Write one trial's tick log to ``path`` (Parquet).

        Parameters
        ----------
        log : study.ticks.TickLog
        trial : int
        path : pathlib.Path
        """
        self._call(_save_ticks, log.array(), trial, path)

    def quest_plus(self, levels: tuple[float, ...]) -> object:
        """A QUEST+ level rule (:class:`study.observer.QuestPlusLevels`), here or kept in the child process.

        Parameters
        ----------
        levels : tuple of float
            The study's levels [cue unit].

        Returns
        -------
        object
            With ``next(rng)`` and ``update(level, correct)``, as QuestPlusLevels.
        """
        if self._conn is None:
            return QuestPlusLevels(levels)
        self._rules += 1
        self._call(_qp_new, self._rules, tuple(levels))
        return _RemoteQuestPlus(self, self._rules)

    def _call(self, fn: Callable, *args: object) -> object:
        if self._conn is None:
            return fn(*args)
        try:
            self._conn.send((fn, args))
            ok, value = self._conn.recv()
        except (EOFError, OSError) as exc:
            raise StudyStopped(f"the session's helper process is gone ({type(exc).__name__})") from None
        if not ok:
            raise value
        return value

    def close(self) -> None:
        """End the child process (after its last write)."""
        if self._conn is not None:
            try:
                self._conn.send(None)
            except OSError:
                pass
            self._child.join(10)
            if self._child.is_alive():
                self._child.kill()
            self._conn.close()
            self._conn = self._child = None
