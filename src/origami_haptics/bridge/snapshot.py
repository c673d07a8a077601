"""What the haptic loop publishes each tick for the network side: the device's state, the loop's statistics and the
immutable :class:`Snapshot` (made by :meth:`origami_haptics.bridge.core.BridgeCore.tick`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

__all__ = ["DeviceState", "LoopStats", "Snapshot", "state_message", "ack_message"]


class DeviceState(str, Enum):
    """What the device is doing (the ``device.state`` of a state message; snapshots carry the ``.value``)."""

    IDLE = "idle"            # no application in control, zero current
    RUNNING = "running"      # rendering / commanding for a live application
    FADING = "fading"        # the heartbeat lapsed or the application left: force fading to zero
    FAULT = "fault"          # a safety rule tripped: zero current until a new hello


@dataclass
class LoopStats:
    """Timing of the haptic loop (written by the loop thread; read by the server's sender thread for the state stream).

    Attributes
    ----------
    ticks : int
    overruns : int
        Ticks that ended after the next tick's deadline.
    worst_overrun : float
        By how much the worst one did [s].
    max_gap : float
        Longest time between two tick starts [s].
    late_mean, late_max : float
        How late ticks started: exponential average and the worst [s].
    """

    ticks: int = 0
    overruns: int = 0
    worst_overrun: float = 0.0
    max_gap: float = 0.0
    late_mean: float = 0.0
    late_max: float = 0.0
    _last: float = field(default=-math.inf, repr=False)
    _compute: np.ndarray = field(default_factory=lambda: np.full(8192, np.nan), repr=False)  # ring of tick times [s]
    _n_compute: int = field(default=0, repr=False)

    def compute(self, seconds: float) -> None:
        """Record one tick's compute time (the last 8192 are kept).

        Parameters
        ----------
        seconds : float
            From the tick's start to its end [s].
        """
        self._compute[self._n_compute % self._compute.size] = seconds
        self._n_compute += 1

    def reset_compute(self) -> None:
        """Forget the recorded compute times."""
        self._compute[:] = np.nan
        self._n_compute = 0

    def compute_percentiles(self) -> tuple[float, float]:
        """The median and 99th percentile of the recorded tick compute times.

        Returns
        -------
        p50, p99 : float
            [s]; NaN before any tick.
        """
        a = self._compute[np.isfinite(self._compute)]
        return (float(np.percentile(a, 50)), float(np.percentile(a, 99))) if a.size else (math.nan, math.nan)

    def tick(self, now: float, late: float) -> None:
        """Count one tick.

        Parameters
        ----------
        now : float
            Its start [s].
        late : float
            How late it started against its deadline [s].
        """
        self.ticks += 1
        if self._last > -math.inf:
            self.max_gap = max(self.max_gap, now - self._last)
        self._last = now
        self.late_mean += 0.01 * (late - self.late_mean)
        self.late_max = max(self.late_max, late)

    def overrun(self, by: float) -> None:
        """Count one overrun.

        Parameters
        ----------
        by : float
            How far past the next deadline the tick ended [s].
        """
        self.overruns += 1
        self.worst_overrun = max(self.worst_overrun, by)

    def to_dict(self) -> dict:
        """The statistics in milliseconds (the ``loop`` of a state message).

        Returns
        -------
        dict
        """
        return {"ticks": self.ticks, "overruns": self.overruns, "worst_overrun_ms": self.worst_overrun * 1e3,
                "max_gap_ms": self.max_gap * 1e3, "late_mean_ms": self.late_mean * 1e3,
                "late_max_ms": self.late_max * 1e3}


@dataclass(frozen=True)
class Snapshot:
    """One tick as the network side sees it (immutable; the loop publishes a new one each tick).

    Attributes
    ----------
    tick : int
        The bridge's tick count.
    t : float
        The loop's clock at the tick [s].
    record : TickRecord or None
        The pipeline's record of the tick (None before the first scene).
    fingers : numpy.ndarray (n, 7)
        Finger poses in the world handed to the pipeline (NaN: not seen).
    state : str
        A :class:`DeviceState` value.
    mode : str
        ``"render"`` or ``"wrench"``.
    gain : float
        The pipeline's fade gain, 0 to 1.
    pings : tuple
        (client id, ping id) seen this tick.
    bodies : tuple of str
        Ids of the dynamic bodies, in the order of ``record.bodies``.
    loop : LoopStats
        The loop's statistics (live: read them with ``to_dict()``).
    acks : tuple
        Scenes swapped in this tick: (client id, the scene message's ``seq`` or None, session, scene number,
        fade-in [s]) (:class:`~origami_haptics.bridge.core.BridgeCore`).
    session : int
        The session the tick belongs to (a hello starts the next).
    """

    tick: int
    t: float
    record: object | None          # the pipeline's TickRecord (None before the first scene)
    fingers: np.ndarray            # (n, 7) finger poses in the world handed to the pipeline (NaN: not seen)
    state: str
    mode: str
    gain: float
    pings: tuple                   # (client id, ping id) seen this tick
    bodies: tuple                  # ids of the dynamic bodies, in the order of record.bodies
    loop: LoopStats                # the loop's statistics (live: read them with .to_dict())
    acks: tuple = ()               # scenes swapped in this tick (client, seq, session, scene, fade-in [s])
    session: int = 0               # the session of this tick


def state_message(snap: Snapshot, seq: int, errors: dict, fault: str | None = None) -> dict:
    """The ``state`` message of a snapshot (schema: docs/bridge-schema.json).

    Parameters
    ----------
    snap : Snapshot
    seq : int
        The message's number on its connection.
    errors : dict
        That connection's refused messages by error code.
    fault : str, optional
        A fault of the bridge itself (it wins over the pipeline's).

    Returns
    -------
    dict
        Plain data, non-finite numbers as None.
    """
    rec = snap.record
    msg = {"type": "state", "seq": seq, "t": snap.t, "tick": snap.tick, "session": snap.session, "mode": snap.mode,
           "fingers": _rows(snap.fingers), "loop": snap.loop.to_dict(), "errors": errors,
           "device": {"state": snap.state, "gain": snap.gain}}
    if rec is not None:
        msg["proxy"] = _rows(rec.proxy)
        msg["contact"] = [int(c) for c in rec.contact]
        # every finger's wrench (world frame), null for a finger not yet in the world (its proxy is NaN)
        fw = np.asarray(rec.finger_wrench, dtype=float).reshape(-1, 6)
        msg["finger_wrench"] = [None if not np.all(np.isfinite(rec.proxy[i])) else _row(fw[i])
                                for i in range(fw.shape[0])]
        msg["torsion_slip"] = [bool(x) for x in rec.torsion_slip]
        # stopped (idle or fault) the device applies no current, whatever the pipeline's last command was
        msg["wrench"] = [0.0, 0.0, 0.0, 0.0] if snap.state in (DeviceState.IDLE.value, DeviceState.FAULT.value) \
            else _row(rec.wrench_command)
        msg["wrench_desired"] = _row(rec.wrench_desired)
        msg["wrench_achieved"] = _row(rec.wrench_achieved)
        msg["device"].update({"pose": _row(rec.pose_measured), "target": _row(rec.pose_target),
                              "currents": _row(rec.currents)})
        msg["bodies"] = [{"id": oid, "pose": _row(rec.bodies[i])} for i, oid in enumerate(snap.bodies)
                         if i < len(rec.bodies)]
        msg["fault"] = rec.fault
    else:
        msg["fault"] = None
    if fault is not None:
        msg["fault"] = fault
    return msg


def _row(a: np.ndarray) -> list:
    return [float(x) if math.isfinite(x) else None for x in np.asarray(a, dtype=float).ravel()]


def _rows(a: np.ndarray) -> list:
    return [None if not np.all(np.isfinite(r)) else [float(x) for x in r] for r in np.asarray(a, dtype=float)]


def ack_message(ack: tuple, t: float) -> dict:
    """The ``scene_ack`` message of one acknowledgement of :attr:`Snapshot.acks` (schema: docs/bridge-schema.json).

    Parameters
    ----------
    ack : tuple
        (client id, seq or None, session, scene number, fade-in [s]).
    t : float
        The loop's clock at the swap [s].

    Returns
    -------
    dict
        ``seq`` echoes the scene message's; ``fade_in`` [s] from ``t`` to full force for a finger seen throughout.
    """
    _, seq, session, scene, fade_in = ack
    return {"type": "scene_ack", "seq": seq, "session": session, "scene": scene, "t": t, "fade_in": fade_in,
            "full_at": t + fade_in}
