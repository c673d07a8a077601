"""One study trial's ticks through the one haptic pipeline, their log, and the run's safety rules.

Every tick is :meth:`control.haptic.HapticPipeline.step` (the pipeline applies the condition's DoF mask to the
rendered wrench before its clip rule); the log keeps, per tick, the rendered (masked) and commanded wrench, the pose
target and measured pose, the wrench the simulated fingerpad receives and the currents written. Before the next tick
the run checks, in this order: the participant's stop button (zero current at once), the participant's heartbeat
(the force is no longer refreshed, so the pipeline's own heartbeat fades it out; after ``hold + fade`` the run
stops), and the participant's force and torque limits on the commanded wrench (zero current at once): a second line
behind the pipeline's clip rule, which already holds every component to the participant's limit before any write.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from origami_haptics.errors import OrigamiHapticsError, StudyStopped  # noqa: F401 - re-exported

__all__ = ["Responder", "StudyStopped", "TickLog", "TICK_COLUMNS", "Guard", "tick_frame", "who_stopped"]

_W = ("fx", "fy", "fz", "mz")
_P = ("x", "y", "z", "theta")
#: Columns of the tick log (SI units: N, N·m, m, rad, A, s).
TICK_COLUMNS = (("t",) + tuple(f"rendered_{c}" for c in _W) + tuple(f"command_{c}" for c in _W)
                + tuple(f"target_{c}" for c in _P) + tuple(f"pose_{c}" for c in _P)
                + tuple(f"pad_{c}" for c in _W) + tuple(f"current_{i}" for i in range(1, 5)))


class Responder(Protocol):
    """The participant's side: a page, a terminal, or the simulated participant.

    Parameters
    ----------
    *args, **kwargs
        A protocol is not instantiated; each implementation documents its own constructor.
    """

    def alive(self, t: float) -> bool:
        """Whether the participant's heartbeat is fresh at pipeline time ``t`` (a page open and answering).

        Parameters
        ----------
        t : float [s]
            Pipeline time.

        Returns
        -------
        bool
        """

    def stop_requested(self, t: float) -> bool:
        """Whether the participant pressed stop (checked before the tick at pipeline time ``t``).

        Parameters
        ----------
        t : float [s]
            Pipeline time.

        Returns
        -------
        bool
        """


@dataclass
class TickLog:
    """Rows of one trial's ticks (:data:`TICK_COLUMNS`), appended by :meth:`add`.

    Attributes
    ----------
    rows : list of numpy.ndarray
        One array per tick, of len(TICK_COLUMNS) values in that order (SI units).
    """

    rows: list = field(default_factory=list)

    def add(self, rec: object, pad: np.ndarray) -> None:
        """Append one tick from its :class:`control.tick.TickRecord` and the fingerpad's wrench.

        Parameters
        ----------
        rec : control.tick.TickRecord
            The tick's record (time, rendered and commanded wrench, pose target and measured pose, currents).
        pad : numpy.ndarray (4,) [N, N, N, N·m]
            (Fx, Fy, Fz, Mz) the simulated fingerpad receives.
        """
        self.rows.append(np.concatenate([[rec.t], rec.wrench_desired, rec.wrench_command, rec.pose_target,
                                         rec.pose_measured, pad, rec.currents]))

    def array(self) -> np.ndarray:
        """The rows as one array.

        Returns
        -------
        numpy.ndarray, shape (n_ticks, len(TICK_COLUMNS))
            SI units, the columns of :data:`TICK_COLUMNS`.
        """
        return np.array(self.rows).reshape(-1, len(TICK_COLUMNS))

    def frame(self, trial: int):  # noqa: ANN201 - pandas.DataFrame
        """The rows as a table with a ``trial`` column (:func:`tick_frame`).

        Parameters
        ----------
        trial : int
            The trial number, put in every row.

        Returns
        -------
        pandas.DataFrame
            Columns ``trial`` then :data:`TICK_COLUMNS`; one row per tick.
        """
        return tick_frame(self.array(), trial)


def tick_frame(a: np.ndarray, trial: int):  # noqa: ANN201 - pandas.DataFrame
    """A trial's tick log as a table: a ``trial`` column, then :data:`TICK_COLUMNS`.

    Parameters
    ----------
    a : numpy.ndarray, shape (n_ticks, len(TICK_COLUMNS))
        :meth:`TickLog.array`.
    trial : int
        The trial number, put in every row.

    Returns
    -------
    pandas.DataFrame
    """
    import pandas as pd

    df = pd.DataFrame(np.asarray(a, dtype=float).reshape(-1, len(TICK_COLUMNS)), columns=list(TICK_COLUMNS))
    df.insert(0, "trial", np.int64(trial))
    return df


def who_stopped(responder: object) -> str:
    """Whose stop it was: a page's stop may be the experimenter's, and the responder says so (``stopped_by``).

    Parameters
    ----------
    responder : Responder

    Returns
    -------
    str
        E.g. "the participant", "the experimenter".
    """
    return getattr(responder, "stopped_by", None) or "the participant"


class Guard:
    """The run's safety rules between ticks (module docstring), for one pipeline.

    Parameters
    ----------
    pipe : control.haptic.HapticPipeline
    responder : Responder
    limits : numpy.ndarray (4,) [N, N, N, N·m]
        The participant's limits on |commanded wrench|.
    on_tick : callable or None
        ``on_tick(record)`` after every tick, before the checks (so the tick that stops a run is seen too): the
        live view's frames, the experimenter's live force, holding simulated time to the wall clock. It runs in
        the run's thread between ticks and must not wait (a reference assigned, a frame offered).
    """

    def __init__(self, pipe: object, responder: Responder, limits: np.ndarray,
                 on_tick: Callable[[object], None] | None = None) -> None:
        self.pipe, self.responder, self.on_tick = pipe, responder, on_tick
        self.limits = np.asarray(limits, dtype=float) * (1.0 + 1e-9)
        self.lapsed_since: float | None = None

    def fresh(self, t: float) -> bool:
        """Check the stop button and the heartbeat before the tick at ``t``; returns whether the force may be
        refreshed. Raises StudyStopped (after zeroing the current) on stop, or when the heartbeat has been gone
        for longer than the pipeline's hold + fade (by then the force has faded to zero).

        Parameters
        ----------
        t : float [s]
            Pipeline time of the coming tick.

        Returns
        -------
        bool
            True while the heartbeat is fresh; False while it has lapsed (the force fades out).
        """
        pipe = self.pipe
        if self.responder.stop_requested(t):
            who = who_stopped(self.responder)
            pipe.stop(f"{who} pressed stop")
            raise StudyStopped(f"{who} pressed stop at t = {t:.3f} s; force is off")
        if self.responder.alive(t):
            self.lapsed_since = None
            return True
        if self.lapsed_since is None:
            self.lapsed_since = t
        if t - self.lapsed_since > pipe.hold + pipe.fade:
            pipe.stop("participant heartbeat lapsed")
            raise StudyStopped(f"the participant's page stopped answering at t = {self.lapsed_since:.3f} s; the "
                               "force faded out and the run stopped")
        return False

    def check(self, rec: object) -> None:
        """After a tick: a commanded wrench above the participant's limits, or a pipeline fault, stops the run.

        Parameters
        ----------
        rec : control.tick.TickRecord
            The tick's record (its ``fault`` and ``wrench_command`` [N, N, N, N·m]).

        Raises
        ------
        StudyStopped
            A fault, or a component of the commanded wrench above its limit (the current is zeroed first).
        """
        if self.on_tick is not None:
            self.on_tick(rec)
        if rec.fault is not None:
            raise StudyStopped(f"the pipeline stopped at t = {rec.t:.3f} s: {rec.fault}")
        over = np.abs(rec.wrench_command) > self.limits
        if over.any():
            k = int(np.flatnonzero(over)[0])
            self.pipe.stop("participant limit exceeded")
            raise StudyStopped(f"commanded {_W[k]} = {rec.wrench_command[k]:.4g} (SI) exceeded the participant's "
                               f"limit {self.limits[k]:.4g} at t = {rec.t:.3f} s; force is off")
