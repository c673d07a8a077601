"""The bridge's message schema, version 1 (docs/bridge-schema.json is the same schema as a JSON Schema file;
docs/bridge.md explains it for someone writing a client).

Every message is one WebSocket text frame holding one JSON object with a ``"type"``. Units are SI (m, rad, s, N,
N·m); quaternions are (w, x, y, z); poses are (x, y, z, qw, qx, qy, qz).

The messages themselves (frozen dataclasses), the error codes and the limits are in :mod:`messages` and
re-exported here. This module only parses and checks: :func:`decode` turns the bytes of a frame into a checked
message (a frozen dataclass) or raises :class:`~origami_haptics.errors.BridgeProtocolError` with an :class:`ErrorCode` and a message
naming the key, the value and the limit. Messages come from other programs and, with ``--listen``, from a network:
they are untrusted, so every number is checked to be finite and every list for its length before anything is built.
"""

from __future__ import annotations

import json
import math
import re
import sys

from origami_haptics.bridge.messages import (MOTIONS, SCHEMA_VERSION, Bye, ErrorCode, FingersMsg, FrameMsg, Heartbeat,
                                             Hello, Limits, ModeMsg, Ping, PoseMsg, PoseUpdate, SceneMsg, WrenchMsg)
from origami_haptics.errors import BridgeProtocolError

__all__ = ["SCHEMA_VERSION", "ErrorCode", "Limits", "Hello", "SceneMsg", "PoseUpdate", "PoseMsg", "FrameMsg",
           "WrenchMsg", "ModeMsg", "FingersMsg", "Heartbeat", "Ping", "Bye", "decode", "encode", "error_message",
           "MOTIONS"]

# ----------------------------------------------------------------------------------------------- checks


def _fail(code: ErrorCode, text: str) -> BridgeProtocolError:
    return BridgeProtocolError(code.value, text)


def _number(v: object, where: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 1e300:
        raise _fail(ErrorCode.BAD_VALUE, f"{where} must be in [{lo:g}, {hi:g}], got {_short(v)}")
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _fail(ErrorCode.BAD_VALUE, f"{where} must be a finite number, got {_short(v)}")
    if not lo <= v <= hi:
        raise _fail(ErrorCode.BAD_VALUE, f"{where} must be in [{lo:g}, {hi:g}], got {v:g}")
    return float(v)


#: Largest magnitude of any coordinate, size, velocity or wrench component (m, m/s, rad/s, N): far beyond any haptic
#: scene, small enough that no product of two overflows in the rendering.
BIG = 1000.0


def _numbers(v: object, where: str, n: int) -> tuple:
    if not isinstance(v, list) or len(v) != n:
        raise _fail(ErrorCode.BAD_VALUE, f"{where} must be a list of {n} numbers, got {_short(v)}")
    return tuple(_number(x, f"{where}[{i}]", -BIG, BIG) for i, x in enumerate(v))


def _quat(v: object, where: str) -> tuple:
    q = _numbers(v, where, 4)
    n = math.sqrt(sum(x * x for x in q))
    if not 0.9 < n < 1.1:  # a client bug (not normalised, or x, y, z, w order mistaken for a zero quaternion)
        raise _fail(ErrorCode.BAD_VALUE, f"{where} must be a unit quaternion (w, x, y, z), its norm is {n:.3g}")
    return tuple(x / n for x in q)


def _pose(v: object, where: str) -> tuple:
    if not isinstance(v, list) or len(v) != 7:
        raise _fail(ErrorCode.BAD_VALUE, f"{where} must be 7 numbers (x, y, z, qw, qx, qy, qz), got {_short(v)}")
    return _numbers(v[:3], where, 3) + _quat(v[3:], f"{where} quaternion")


def _string(v: object, where: str, longest: int = 64) -> str:
    if not isinstance(v, str) or not 0 < len(v) <= longest:
        raise _fail(ErrorCode.BAD_VALUE, f"{where} must be a string of 1 to {longest} characters, got {_short(v)}")
    return v


def _short(v: object) -> str:
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 10 ** 60:
        return f"an integer of {len(str(abs(v))) if abs(v) < 10 ** 4000 else 'over 4000'} digits"
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def _keys(d: dict, where: str, required: set, optional: set) -> None:
    missing = required - set(d)
    if missing:
        raise _fail(ErrorCode.BAD_VALUE, f"{where}: missing key(s) {sorted(missing)}")
    unknown = set(d) - required - optional
    if unknown:
        raise _fail(ErrorCode.BAD_VALUE, f"{where}: unknown key(s) {sorted(unknown)[:8]}; "
                                         f"expected {sorted(required | optional)}")


_COMMON = {"type", "seq"}
_MATERIAL = {"stiffness", "static_friction", "dynamic_friction", "damping"}
_GEOMETRY = {"plane": {"point", "normal"}, "sphere": {"centre", "radius"},
             "box": {"centre", "half_extents", "rotation", "yaw"}, "mesh": {"vertices", "faces"}}
_REQUIRED = {"plane": set(), "sphere": {"centre", "radius"}, "box": {"centre", "half_extents"},
             "mesh": {"vertices", "faces"}}


def _object(spec: object, i: int, limits: Limits, triangles: list) -> dict:
    where = f"scene object {i}"
    if not isinstance(spec, dict):
        raise _fail(ErrorCode.MALFORMED, f"{where} must be an object")
    kind = spec.get("type")
    if kind not in _GEOMETRY:
        raise _fail(ErrorCode.BAD_VALUE, f"{where}: type must be one of {sorted(_GEOMETRY)}, got {_short(kind)}")
    motion = spec.get("motion", "static")
    if motion not in MOTIONS:
        raise _fail(ErrorCode.BAD_VALUE, f"{where}: motion must be one of {list(MOTIONS)}, got {_short(motion)}")
    dyn = {"mass", "velocity", "angular_velocity"} if motion == "dynamic" else set()
    _keys(spec, where, {"type", "id"} | _REQUIRED[kind] | ({"mass"} if dyn else set()),
          {"motion", "name"} | _GEOMETRY[kind] | _MATERIAL | dyn)
    if motion != "static" and kind not in ("box", "sphere"):
        raise _fail(ErrorCode.BAD_VALUE, f"{where}: only boxes and spheres can be {motion} (a {kind} is static)")
    out = {"id": _string(spec["id"], f"{where} id"), "type": kind, "motion": motion}
    for k in _MATERIAL & set(spec):
        out[k] = _number(spec[k], f"{where} {k}", 0.0, 1e6)
    for k in ("centre", "point", "normal", "half_extents", "velocity", "angular_velocity"):
        if k in spec:
            out[k] = list(_numbers(spec[k], f"{where} {k}", 3))
    for k in ("radius", "yaw", "mass"):
        if k in spec:
            out[k] = _number(spec[k], f"{where} {k}", -BIG, BIG)
    if "rotation" in spec:
        rows = spec["rotation"]
        if not isinstance(rows, list) or len(rows) != 3:
            raise _fail(ErrorCode.BAD_VALUE, f"{where} rotation must be 3 rows of 3 numbers")
        out["rotation"] = [list(_numbers(r, f"{where} rotation row {j}", 3)) for j, r in enumerate(rows)]
    if "name" in spec:
        out["name"] = _string(spec["name"], f"{where} name")
    if kind == "mesh":
        v, f = spec["vertices"], spec["faces"]
        if not isinstance(v, list) or not isinstance(f, list) or not v or not f:
            raise _fail(ErrorCode.BAD_VALUE, f"{where}: vertices and faces must be non-empty lists")
        triangles[0] += len(f)
        if triangles[0] > limits.max_triangles:
            raise _fail(ErrorCode.BAD_VALUE, f"scene has more than {limits.max_triangles} mesh triangles "
                                             f"(the limit: rendering cost grows with them)")
        if len(v) > 3 * limits.max_triangles:
            raise _fail(ErrorCode.BAD_VALUE, f"{where}: {len(v)} vertices, more than 3 × {limits.max_triangles}")
        out["vertices"] = [list(_numbers(p, f"{where} vertex {j}", 3)) for j, p in enumerate(v)]
        faces = []
        for j, t in enumerate(f):
            if not isinstance(t, list) or len(t) != 3 or not all(
                    isinstance(x, int) and not isinstance(x, bool) and 0 <= x < len(v) for x in t):
                raise _fail(ErrorCode.BAD_VALUE, f"{where} face {j} must be 3 vertex indices in [0, {len(v) - 1}]")
            faces.append(list(t))
        out["faces"] = faces
    return out


def _check(d: dict, limits: Limits) -> object:  # noqa: C901 - one branch per message type, flat on purpose
    kind = d.get("type")
    if not isinstance(kind, str):
        raise _fail(ErrorCode.MALFORMED, "a message needs a string 'type'")
    if kind == "hello":
        _keys(d, "hello", {"type", "version"}, _COMMON | {"token", "client", "rate", "heartbeat"})
        v = d["version"]
        if isinstance(v, bool) or not isinstance(v, int):
            raise _fail(ErrorCode.MALFORMED, f"hello version must be an integer, got {_short(v)}")
        if v != SCHEMA_VERSION:
            raise _fail(ErrorCode.UNKNOWN_VERSION, f"schema version {v} is not spoken here; this server speaks "
                                                   f"version {SCHEMA_VERSION}")
        token = d.get("token", "")
        if not isinstance(token, str) or len(token) > 256:
            raise _fail(ErrorCode.BAD_VALUE, "hello token must be a string of at most 256 characters")
        client = _string(d["client"], "hello client") if "client" in d else ""
        return Hello(v, token, client, _number(d.get("rate", 90.0), "hello rate [Hz]", 1.0, 1000.0),
                     _number(d.get("heartbeat", 0.25), "hello heartbeat [s]", 0.02, 2.0))
    if kind == "scene":
        _keys(d, "scene", {"type", "objects"}, _COMMON | {"gravity"})
        objs = d["objects"]
        if not isinstance(objs, list) or not 0 < len(objs) <= limits.max_objects:
            raise _fail(ErrorCode.BAD_VALUE, f"scene objects must be a list of 1 to {limits.max_objects} objects")
        triangles = [0]
        checked = tuple(_object(o, i, limits, triangles) for i, o in enumerate(objs))
        ids = [o["id"] for o in checked]
        if len(set(ids)) != len(ids):
            raise _fail(ErrorCode.BAD_VALUE, "scene object ids must be unique")
        seq = d.get("seq")
        seq = seq if isinstance(seq, int) and not isinstance(seq, bool) and 0 <= seq < 2 ** 53 else None
        return SceneMsg(checked, _number(d.get("gravity", 9.81), "scene gravity [m/s²]", 0.0, 100.0), seq)
    if kind == "pose":
        _keys(d, "pose", {"type", "objects"}, _COMMON | {"t"})
        ups = d["objects"]
        if not isinstance(ups, list) or not 0 < len(ups) <= limits.max_objects:
            raise _fail(ErrorCode.BAD_VALUE, f"pose objects must be a list of 1 to {limits.max_objects} updates")
        out = []
        for i, u in enumerate(ups):
            if not isinstance(u, dict):
                raise _fail(ErrorCode.MALFORMED, f"pose update {i} must be an object")
            _keys(u, f"pose update {i}", {"id", "pose"}, {"velocity", "teleport"})
            vel = _numbers(u["velocity"], f"pose update {i} velocity", 6) if "velocity" in u else None
            jump = u.get("teleport", False)
            if not isinstance(jump, bool):
                raise _fail(ErrorCode.BAD_VALUE, f"pose update {i} teleport must be true or false, got {_short(jump)}")
            out.append(PoseUpdate(_string(u["id"], f"pose update {i} id"), _pose(u["pose"], f"pose update {i} pose"),
                                  vel, jump))
        return PoseMsg(tuple(out), _number(d["t"], "pose t [s]") if "t" in d else None)
    if kind == "frame":
        _keys(d, "frame", {"type"}, _COMMON | {"rotation", "translation"})
        rows = d.get("rotation", [[1, 0, 0], [0, 1, 0], [0, 0, 1]])
        if not isinstance(rows, list) or len(rows) != 3:
            raise _fail(ErrorCode.BAD_VALUE, "frame rotation must be 3 rows of 3 numbers")
        R = tuple(_numbers(r, f"frame rotation row {j}", 3) for j, r in enumerate(rows))
        return FrameMsg(R, _numbers(d.get("translation", [0, 0, 0]), "frame translation", 3))
    if kind == "wrench":
        _keys(d, "wrench", {"type", "wrench"}, _COMMON)
        return WrenchMsg(_numbers(d["wrench"], "wrench (Fx, Fy, Fz [N], Mz [N·m])", 4))
    if kind == "mode":
        _keys(d, "mode", {"type", "mode"}, _COMMON)
        if d["mode"] not in ("render", "wrench"):
            raise _fail(ErrorCode.BAD_VALUE, f"mode must be 'render' or 'wrench', got {_short(d['mode'])}")
        return ModeMsg(d["mode"])
    if kind == "fingers":
        _keys(d, "fingers", {"type", "fingers"}, _COMMON)
        f = d["fingers"]
        if not isinstance(f, list) or not 0 < len(f) <= 8:
            raise _fail(ErrorCode.BAD_VALUE, "fingers must be a list of 1 to 8 poses (or null)")
        return FingersMsg(tuple(None if p is None else _pose(p, f"finger {i}") for i, p in enumerate(f)))
    if kind == "heartbeat":
        _keys(d, "heartbeat", {"type"}, _COMMON)
        return Heartbeat()
    if kind == "ping":
        _keys(d, "ping", {"type", "id"}, _COMMON)
        if isinstance(d["id"], bool) or not isinstance(d["id"], int) or not 0 <= d["id"] < 2 ** 53:
            raise _fail(ErrorCode.BAD_VALUE, f"ping id must be an integer in [0, 2^53), got {_short(d['id'])}")
        return Ping(d["id"])
    if kind == "bye":
        return Bye()
    raise _fail(ErrorCode.UNKNOWN_TYPE, f"unknown message type {_short(kind)}; known: bye, fingers, frame, "
                                        "heartbeat, hello, mode, ping, pose, scene, wrench")


_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)


def _unclosed(text: str) -> bool:
    """Whether invalid JSON text ends inside a string, array or object (what a cut-off frame looks like): strings
    are removed first (a regular expression, at C speed), then what is left is counted."""
    rest = _STRING.sub("", text)
    return '"' in rest or rest.count("{") + rest.count("[") > rest.count("}") + rest.count("]")


def decode(frame: str | bytes, limits: Limits = Limits()) -> object:
    """A checked message from one frame.

    Parameters
    ----------
    frame : str or bytes
        The frame's text (or its UTF-8 bytes).
    limits : Limits
        Size and count limits to check against.

    Returns
    -------
    Hello, SceneMsg, PoseMsg, FingersMsg, FrameMsg, ModeMsg, WrenchMsg, Heartbeat, Ping or Bye

    Raises
    ------
    BridgeProtocolError
        The frame breaks the schema: its ``code`` says how, its message names the key, the value and the limit.
    """
    if len(frame) > limits.max_message_bytes:
        raise _fail(ErrorCode.OVERSIZED, f"message of {len(frame)} bytes is over the limit of "
                                         f"{limits.max_message_bytes} bytes")
    if isinstance(frame, (bytes, bytearray, memoryview)):
        try:
            frame = bytes(frame).decode("utf-8")
        except UnicodeDecodeError:
            raise _fail(ErrorCode.MALFORMED, "message is not UTF-8 text") from None
    try:
        d = json.loads(frame)
    except json.JSONDecodeError as exc:
        if _unclosed(frame):
            raise _fail(ErrorCode.TRUNCATED, f"message ends inside an unclosed string, array or object "
                                             f"({len(frame)} characters): a cut-off frame") from None
        raise _fail(ErrorCode.MALFORMED, f"message is not JSON: {exc.msg} at character {exc.pos}") from None
    except RecursionError:
        raise _fail(ErrorCode.MALFORMED, "message nests too deeply") from None
    except ValueError:  # an integer of more digits than Python converts (sys.get_int_max_str_digits)
        raise _fail(ErrorCode.BAD_VALUE, f"message has an integer of more than {sys.get_int_max_str_digits()} "
                                         "digits: no value of the schema is that long") from None
    if not isinstance(d, dict):
        raise _fail(ErrorCode.MALFORMED, f"a message must be a JSON object, got {type(d).__name__}")
    return _check(d, limits)


def encode(msg: dict) -> str:
    """One frame's text for an outgoing message.

    Parameters
    ----------
    msg : dict
        The message (plain data; non-finite numbers must already be None: NaN is not JSON).

    Returns
    -------
    str
        Compact JSON.
    """
    return json.dumps(msg, separators=(",", ":"), allow_nan=False)


def error_message(code: str, text: str, count: int, seq: object = None) -> dict:
    """The ``error`` reply to a refused message.

    Parameters
    ----------
    code : str
        An :class:`ErrorCode` value.
    text : str
        What was wrong (names the key, the value and the limit).
    count : int
        Messages this connection has had refused so far.
    seq : int, optional
        The refused message's ``seq``, echoed when it is an integer.

    Returns
    -------
    dict
    """
    out = {"type": "error", "code": str(code), "message": text, "count": int(count)}
    if isinstance(seq, int) and not isinstance(seq, bool):
        out["seq"] = seq
    return out
