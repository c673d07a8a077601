"""The Python client of the bridge: what a Python application (or a test, or ``ohd bridge selftest``) uses to own
the virtual world while the bridge renders the touch.

>>> from origami_haptics.bridge import Client
>>> with Client("ws://127.0.0.1:8765") as c:                                   # doctest: +SKIP
...     c.send_scene([{"id": "ground", "type": "plane"},
...                   {"id": "block", "type": "box", "motion": "kinematic",
...                    "centre": [0, 0, 0.02], "half_extents": [0.02, 0.015, 0.02]}])
...     c.send_fingers([[0.0, 0.03, 0.02, 1, 0, 0, 0]])
...     c.send_pose("block", [0, 0.005, 0.02, 1, 0, 0, 0], velocity=[0, 0.1, 0, 0, 0, 0])
...     print(c.state()["wrench"])                                             # Fx, Fy, Fz [N], Mz [N·m]

A background thread receives: :meth:`state` is the latest ``state`` message, :attr:`errors` the error replies,
:meth:`ping` a round trip through the haptic loop. With ``auto_heartbeat`` the client sends a heartbeat when it has
sent nothing for a third of the lifetime (an application whose frame loop stalls should rather let the force fade:
pass False and send from the frame loop).
"""

from __future__ import annotations

import collections
import json
import threading
import time

from origami_haptics.bridge.schema import SCHEMA_VERSION
from origami_haptics.errors import OrigamiHapticsError

__all__ = ["Client", "BridgeClientError"]


class BridgeClientError(OrigamiHapticsError, RuntimeError):
    """The bridge refused the connection, did not answer in time, or closed it."""


class Client:
    """A connection to a bridge server.

    Parameters
    ----------
    address : str
        ``ws://host:port`` of the server.
    token : str, optional
        Shared token (servers on a network require one).
    rate : float
        State messages per second the server should send [Hz].
    heartbeat : float
        Command lifetime [s]: with no message within it the server fades the force to zero.
    name : str
        Shown in the server's log.
    timeout : float
        Seconds to wait for the welcome, a pong or a state.
    auto_heartbeat : bool
        Send heartbeats from a background thread while nothing else is sent.
    """

    def __init__(self, address: str = "ws://127.0.0.1:8765", *, token: str | None = None, rate: float = 90.0,
                 heartbeat: float = 0.25, name: str = "python", timeout: float = 5.0,
                 auto_heartbeat: bool = True, version: int = SCHEMA_VERSION, origin: str | None = None) -> None:
        self.address, self.token, self.rate, self.heartbeat_s = address, token, float(rate), float(heartbeat)
        self.name, self.timeout, self.auto_heartbeat, self.version = name, float(timeout), auto_heartbeat, version
        self.origin = origin
        self.welcome: dict | None = None
        self.errors: collections.deque = collections.deque(maxlen=1000)
        self.states = 0
        self._state: dict | None = None
        self._cv = threading.Condition()
        self._pongs: dict[int, float] = {}
        self._next_ping = 1
        self._ws = None
        self._threads: list[threading.Thread] = []
        self._closed = threading.Event()
        self._last_sent = 0.0
        self._send_lock = threading.Lock()
        self.close_code: int | None = None

    # ------------------------------------------------------------------------------------------- connection

    def connect(self) -> "Client":
        """Connect, say hello, and wait for the welcome (BridgeClientError if the server refuses)."""
        from websockets.exceptions import InvalidHandshake
        from websockets.sync.client import connect

        try:
            self._ws = connect(self.address, open_timeout=self.timeout, compression=None, max_size=None,
                               close_timeout=1.0, origin=self.origin)
        except (OSError, TimeoutError, InvalidHandshake) as exc:
            raise BridgeClientError(f"cannot connect to the bridge at {self.address}: {exc}") from None
        hello = {"type": "hello", "version": self.version, "client": self.name, "rate": self.rate,
                 "heartbeat": self.heartbeat_s}
        if self.token:
            hello["token"] = self.token
        self.send(hello)
        t = threading.Thread(target=self._receive, name="ohd-bridge-client-rx", daemon=True)
        t.start()
        self._threads.append(t)
        with self._cv:
            self._cv.wait_for(lambda: self.welcome is not None or self._closed.is_set() or self.errors,
                              self.timeout)
        if self.welcome is None:
            why = self.errors[-1]["message"] if self.errors else "no welcome"
            self.close()
            raise BridgeClientError(f"the bridge at {self.address} refused the hello: {why}")
        if self.auto_heartbeat:
            h = threading.Thread(target=self._beat, name="ohd-bridge-client-heartbeat", daemon=True)
            h.start()
            self._threads.append(h)
        return self

    def close(self) -> None:
        """Say bye and close (the server fades the force to zero)."""
        if self._ws is None:
            return
        try:
            if not self._closed.is_set():
                self.send({"type": "bye"})
        except BridgeClientError:
            pass
        self._closed.set()
        try:
            self._ws.close()
        finally:
            for t in self._threads:
                if t is not threading.current_thread():
                    t.join(2.0)

    def __enter__(self) -> "Client":
        return self.connect()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _receive(self) -> None:
        from websockets.exceptions import ConnectionClosed

        try:
            for frame in self._ws:
                try:
                    m = json.loads(frame)
                except ValueError:
                    continue
                kind = m.get("type") if isinstance(m, dict) else None
                with self._cv:
                    if kind == "state":
                        self._state = m
                        self.states += 1
                    elif kind == "pong":
                        self._pongs[m.get("id")] = time.perf_counter()
                    elif kind == "welcome":
                        self.welcome = m
                    elif kind == "error":
                        self.errors.append(m)
                    self._cv.notify_all()
        except ConnectionClosed as exc:
            self.close_code = exc.rcvd.code if exc.rcvd is not None else None
        finally:
            self._closed.set()
            with self._cv:
                self._cv.notify_all()

    def _beat(self) -> None:
        period = self.heartbeat_s / 3.0
        while not self._closed.wait(period / 2):
            if time.perf_counter() - self._last_sent >= period:
                try:
                    self.send({"type": "heartbeat"})
                except BridgeClientError:
                    return

    # ------------------------------------------------------------------------------------------- sending

    def send(self, msg: dict) -> None:
        """Send one message (a dict in the schema)."""
        self.send_raw(json.dumps(msg, separators=(",", ":")))

    def send_raw(self, frame: str | bytes) -> None:
        """Send one frame as it is (for conformance tests of bad input)."""
        if self._ws is None or self._closed.is_set():
            raise BridgeClientError("the connection to the bridge is closed")
        from websockets.exceptions import ConnectionClosed

        try:
            with self._send_lock:
                self._ws.send(frame)
                self._last_sent = time.perf_counter()
        except ConnectionClosed:
            raise BridgeClientError("the bridge closed the connection") from None

    def send_scene(self, objects: list, gravity: float = 9.81) -> None:
        """The whole scene (a list of object dicts: see docs/bridge.md), replacing the one before."""
        self.send({"type": "scene", "objects": list(objects), "gravity": gravity})

    def send_pose(self, oid: str, pose: object, velocity: object | None = None, t: float | None = None) -> None:
        """Move kinematic object ``oid`` to ``pose`` (x, y, z [m], qw, qx, qy, qz) with an optional twist (vx, vy, vz
        [m/s], wx, wy, wz [rad/s]); ``t`` the application's time stamp [s]."""
        u = {"id": oid, "pose": [float(v) for v in pose]}
        if velocity is not None:
            u["velocity"] = [float(v) for v in velocity]
        msg = {"type": "pose", "objects": [u]}
        if t is not None:
            msg["t"] = float(t)
        self.send(msg)

    def send_fingers(self, poses: list) -> None:
        """Finger poses in the tracker frame (x, y, z [m], qw, qx, qy, qz), None for a finger not seen; the
        simulated device's tracker (a real device reads its own)."""
        self.send({"type": "fingers", "fingers": [None if p is None else [float(v) for v in p] for p in poses]})

    def send_frame(self, rotation: object, translation: object) -> None:
        """The world-from-tracker frame: rotation (3 × 3) and translation [m]."""
        self.send({"type": "frame", "rotation": [[float(v) for v in r] for r in rotation],
                   "translation": [float(v) for v in translation]})

    def set_mode(self, mode: str) -> None:
        """``"render"`` (the bridge renders the scene) or ``"wrench"`` (direct wrench mode)."""
        self.send({"type": "mode", "mode": mode})

    def send_wrench(self, wrench: object) -> None:
        """Direct wrench mode: the wrench ON the finger, device frame (Fx, Fy, Fz [N], Mz [N·m]); it lives one
        heartbeat lifetime."""
        self.send({"type": "wrench", "wrench": [float(v) for v in wrench]})

    def heartbeat(self) -> None:
        self.send({"type": "heartbeat"})

    # ------------------------------------------------------------------------------------------- receiving

    def state(self, timeout: float | None = None) -> dict:
        """The latest state message (waits for the first one)."""
        with self._cv:
            if not self._cv.wait_for(lambda: self._state is not None or self._closed.is_set(),
                                     self.timeout if timeout is None else timeout) or self._state is None:
                raise BridgeClientError("no state message from the bridge")
            return self._state

    def wait_state(self, predicate, timeout: float | None = None) -> dict:  # noqa: ANN001 - callable(dict) -> bool
        """Wait until a state message satisfies ``predicate`` and return it (BridgeClientError on timeout)."""
        end = time.perf_counter() + (self.timeout if timeout is None else timeout)
        with self._cv:
            while True:
                s = self._state
                if s is not None and predicate(s):
                    return s
                left = end - time.perf_counter()
                if left <= 0 or self._closed.is_set():
                    raise BridgeClientError("no state message from the bridge met the condition in time")
                self._cv.wait(left)

    def wait_error(self, code: str, timeout: float | None = None, after: int = 0) -> dict:
        """Wait for an error reply with ``code`` among those after the first ``after`` received."""
        end = time.perf_counter() + (self.timeout if timeout is None else timeout)
        with self._cv:
            while True:
                for e in list(self.errors)[after:]:
                    if e.get("code") == code:
                        return e
                left = end - time.perf_counter()
                if left <= 0 or self._closed.is_set():
                    raise BridgeClientError(f"no '{code}' error reply from the bridge")
                self._cv.wait(left)

    def ping(self, timeout: float | None = None) -> float:
        """Round trip [s]: ping → the haptic loop sees it on its next tick → pong (BridgeClientError if none comes
        within ``timeout``, e.g. because the ping was over the rate limit and dropped)."""
        pid = self._next_ping
        self._next_ping += 1
        t0 = time.perf_counter()
        self.send({"type": "ping", "id": pid})
        with self._cv:
            if not self._cv.wait_for(lambda: pid in self._pongs or self._closed.is_set(),
                                     self.timeout if timeout is None else timeout) or \
                    pid not in self._pongs:
                raise BridgeClientError("no pong from the bridge")
            return self._pongs.pop(pid) - t0
