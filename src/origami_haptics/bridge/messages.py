"""The bridge's messages as checked values (version 1 of the schema): what :func:`schema.decode` returns, the error
codes and the limits. Units SI; quaternions (w, x, y, z); poses (x, y, z, qw, qx, qy, qz).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from origami_haptics.errors import InputError

__all__ = ["SCHEMA_VERSION", "ErrorCode", "Limits", "Hello", "SceneMsg", "PoseUpdate", "PoseMsg", "FrameMsg",
           "WrenchMsg", "ModeMsg", "FingersMsg", "Heartbeat", "Ping", "Bye", "MOTIONS"]

#: The schema version this server speaks; a hello with another version gets an ``unknown_version`` error.
SCHEMA_VERSION = 1

#: How a scene object moves: fixed, moved by the application (kinematic), or simulated here (dynamic).
MOTIONS = ("static", "kinematic", "dynamic")


class ErrorCode(str, Enum):
    """Why a message was refused (the ``code`` of an ``error`` reply)."""

    MALFORMED = "malformed"              # not JSON, not an object, or a value of the wrong kind
    TRUNCATED = "truncated"              # invalid JSON ending inside an unclosed string, array or object
    UNKNOWN_VERSION = "unknown_version"  # hello with a schema version this server does not speak
    UNKNOWN_TYPE = "unknown_type"        # a "type" the schema does not define
    OVERSIZED = "oversized"              # a frame larger than the size limit
    RATE_LIMITED = "rate_limited"        # more messages per second than the rate limit
    UNAUTHORISED = "unauthorised"        # no hello yet, or a wrong token
    BAD_VALUE = "bad_value"              # a value out of its range, an unknown key, an unknown object id
    SCENE = "scene"                      # a scene the renderer refuses (e.g. a finger would start inside it)


@dataclass(frozen=True)
class Limits:
    """Size and rate limits of the bridge (each checked before any work is done on a message).

    Attributes
    ----------
    max_message_bytes : int
        Largest frame accepted [bytes] (a scene with meshes is the largest message); larger ones get an
        ``oversized`` error; frames over 4 × this close the connection (code 1009) without being buffered.
    max_rate : float
        Sustained messages per second per connection [1/s]; over it messages are dropped unparsed (``rate_limited``).
    burst : int
        Messages allowed at once above the sustained rate (token bucket depth).
    max_objects : int
        Objects in one scene.
    max_triangles : int
        Mesh triangles in one scene (rendering is brute force over triangles: this bounds the tick's cost).
    max_clients : int
        Connections at once.
    """

    max_message_bytes: int = 1 << 20
    max_rate: float = 1000.0
    burst: int = 100
    max_objects: int = 64
    max_triangles: int = 2000
    max_clients: int = 4

    def __post_init__(self) -> None:
        for name in ("max_message_bytes", "burst", "max_objects", "max_triangles", "max_clients"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InputError(f"bridge limit {name} must be an integer >= 1, got {v!r}")
        if not (isinstance(self.max_rate, (int, float)) and math.isfinite(self.max_rate) and self.max_rate > 0):
            raise InputError(f"bridge limit max_rate must be a finite number > 0 per second, got {self.max_rate!r}")

    def to_dict(self) -> dict:
        """The limits as plain data (the ``limits`` of a welcome message).

        Returns
        -------
        dict
        """
        return {"max_message_bytes": self.max_message_bytes, "max_rate_per_s": self.max_rate, "burst": self.burst,
                "max_objects": self.max_objects, "max_triangles": self.max_triangles, "max_clients": self.max_clients}


# ----------------------------------------------------------------------------------------------- messages


@dataclass(frozen=True)
class Hello:
    """First message of a connection.

    Attributes
    ----------
    version : int
        Schema version the client speaks (must be :data:`SCHEMA_VERSION`).
    token : str
        Shared token (required when the server has one).
    client : str
        The application's name, for logs.
    rate : float
        State messages per second the server should send [Hz].
    heartbeat : float
        Command lifetime [s]: no message within it and the force fades to zero.
    """

    version: int
    token: str = ""
    client: str = ""
    rate: float = 90.0
    heartbeat: float = 0.25


@dataclass(frozen=True)
class SceneMsg:
    """The whole scene, replacing the one before.

    Attributes
    ----------
    objects : tuple of dict
        Checked object specs in the scene-file format of :func:`origami_haptics.haptics.rendering.objects_from_dict`,
        plus ``id`` and ``motion`` (meshes with their ``vertices`` [m] and ``faces``).
    gravity : float
        Gravity along −z for the dynamic bodies [m/s²].
    seq : int or None
        The message's ``seq`` (an integer in [0, 2^53)), echoed by its ``scene_ack``.
    """

    objects: tuple
    gravity: float = 9.81
    seq: int | None = None  # the message's ``seq``, echoed by the ``scene_ack`` when the scene is live


@dataclass(frozen=True)
class PoseUpdate:
    """A kinematic object's new pose.

    Attributes
    ----------
    id : str
        The object's id in the scene.
    pose : tuple of 7 float
        x, y, z [m], qw, qx, qy, qz (unit quaternion), world frame.
    velocity : tuple of 6 float or None
        vx, vy, vz [m/s], wx, wy, wz [rad/s], world frame; None: estimated from successive poses.
    teleport : bool
        A jump (a reset, a respawn): the object is placed there at once and every contact with it ends
        (also without the flag when the jump is beyond ``control.fingers.TELEPORT_DISTANCE`` / ``TELEPORT_ANGLE``).
    """

    id: str
    pose: tuple
    velocity: tuple | None = None
    teleport: bool = False


@dataclass(frozen=True)
class PoseMsg:
    """Pose updates of kinematic objects.

    Attributes
    ----------
    updates : tuple of PoseUpdate
    t : float or None
        The application's time stamp of the poses [s] (its own clock).
    """

    updates: tuple
    t: float | None = None


@dataclass(frozen=True)
class FrameMsg:
    """The world-from-tracker frame: p_world = R p_tracker + t.

    Attributes
    ----------
    rotation : tuple of 3 rows of 3 float
        R (orthonormal, det +1; checked when prepared).
    translation : tuple of 3 float
        t [m].
    """

    rotation: tuple
    translation: tuple


@dataclass(frozen=True)
class WrenchMsg:
    """Direct wrench mode: the wrench to apply, instead of a rendered one (after a ``mode`` message ``wrench``).

    Attributes
    ----------
    wrench : tuple of 4 float
        Fx, Fy, Fz [N], Mz [N·m], ON the finger in the device frame.
    """

    wrench: tuple


@dataclass(frozen=True)
class ModeMsg:
    """Switch between rendering the scene and direct wrench mode.

    Attributes
    ----------
    mode : str
        ``"render"`` or ``"wrench"``.
    """

    mode: str


@dataclass(frozen=True)
class FingersMsg:
    """Finger poses from the application (the simulated device's tracker).

    Attributes
    ----------
    fingers : tuple
        One pose (x, y, z [m], qw, qx, qy, qz) per finger in the tracker frame, or None for a finger not seen.
    """

    fingers: tuple


@dataclass(frozen=True)
class Heartbeat:
    """Keeps the command alive when the application has nothing else to send."""


@dataclass(frozen=True)
class Ping:
    """Round-trip probe: answered with ``pong`` (same ``id``) after the haptic loop has seen it.

    Attributes
    ----------
    id : int
        The client's number for the probe, echoed in the pong.
    """

    id: int


@dataclass(frozen=True)
class Bye:
    """Ends the session (the force fades to zero)."""
