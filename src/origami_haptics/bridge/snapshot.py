"""What the haptic loop publishes each tick for the network side: the device's state, the loop's statistics and the
immutable :class:`Snapshot` (made by :meth:`origami_haptics.bridge.core.BridgeCore.tick`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

__all__ = ["DeviceState", "Snapshot", "state_message", "ack_message"]


class DeviceState(str, Enum):
    """What the device is doing (the ``device.state`` of a state message; snapshots carry the ``.value``)."""

    IDLE = "idle"            # no application in control, zero current
    RUNNING = "running"      # rendering / commanding for a live application
    FADING = "fading"        # the heartbeat lapsed or the application left: force fading to zero
    FAULT = "fault"          # a safety rule tripped: zero current until a new hello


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
    loop : control.loopstats.LoopMeter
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
    loop: object                   # the loop's LoopMeter (live: read it with .to_dict())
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
