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
from origami_haptics.errors import BridgeClientError

__all__ = ["Client", "BridgeClientError"]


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
    version : int
        Schema version the hello announces (another than the server's is refused: for conformance tests).
    origin : str, optional
        An ``Origin`` header to send, as a browser would (servers refuse it unless allowed: for tests).
    """

    def __init__(self, address: str = "ws://127.0.0.1:8765", *, token: str | None = None, rate: float = 90.0,
                 heartbeat: float = 0.25, name: str = "python", timeout: float = 5.0,
                 auto_heartbeat: bool = True, version: int = SCHEMA_VERSION, origin: str | None = None) -> None:
        self.address, self.token, self.rate, self.heartbeat_s = address, token, float(rate), float(heartbeat)
        self.name, self.timeout, self.auto_heartbeat, self.version = name, float(timeout), auto_heartbeat, version
        self.origin = origin
        self.welcome: dict | None = None
        self.errors: collections.deque = collections.deque(maxlen=1000)
        self.acks: collections.deque = collections.deque(maxlen=100)  # scene_ack messages (a scene is live)
        self._scene_seq = 0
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
        """Connect, say hello, and wait for the welcome (kept in :attr:`welcome`).

        Returns
        -------
        Client
            This client, connected.

        Raises
        ------
        BridgeClientError
            No connection, or the server refused the hello (its error message is quoted).
        """
        from websockets.exceptions import InvalidHandshake, InvalidURI
        from websockets.sync.client import connect

        try:
            self._ws = connect(self.address, open_timeout=self.timeout, compression=None, max_size=None,
                               close_timeout=1.0, origin=self.origin)
        except (OSError, TimeoutError, InvalidHandshake, InvalidURI) as exc:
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
                    elif kind == "scene_ack":
                        self.acks.append(m)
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
        """Send one message.

        Parameters
        ----------
        msg : dict
            A message of the schema (docs/bridge-schema.json).
        """
        self.send_raw(json.dumps(msg, separators=(",", ":")))

    def send_raw(self, frame: str | bytes) -> None:
        """Send one frame as it is (for conformance tests of bad input).

        Parameters
        ----------
        frame : str or bytes
            Sent as a text frame (str) or a binary frame (bytes).
        """
        if self._ws is None or self._closed.is_set():
            raise BridgeClientError("the connection to the bridge is closed")
        from websockets.exceptions import ConnectionClosed

        try:
            with self._send_lock:
                self._ws.send(frame)
                self._last_sent = time.perf_counter()
        except ConnectionClosed:
            raise BridgeClientError("the bridge closed the connection") from None

    def send_scene(self, objects: list, gravity: float = 9.81) -> int:
        """Send the whole scene, replacing the one before.

        Parameters
        ----------
        objects : list of dict
            Object specs (docs/bridge.md: id, type, motion, geometry [m], materials).
        gravity : float
            Along −z [m/s²], for dynamic bodies.

        Returns
        -------
        int
            The scene's ``seq``: :meth:`wait_scene` waits for its ``scene_ack``.
        """
        self._scene_seq += 1
        self.send({"type": "scene", "seq": self._scene_seq, "objects": list(objects), "gravity": gravity})
        return self._scene_seq

    def wait_scene(self, seq: int, timeout: float | None = None) -> dict:
        """Wait until the scene sent with ``seq`` is live.

        Parameters
        ----------
        seq : int
            From :meth:`send_scene`.
        timeout : float, optional
            [s]; default the client's.

        Returns
        -------
        dict
            Its ``scene_ack`` (``fade_in`` [s]: to full force for a finger seen throughout).

        Raises
        ------
        BridgeClientError
            None in time (the scene was refused: see :attr:`errors`), or the connection closed.
        """
        end = time.perf_counter() + (self.timeout if timeout is None else float(timeout))
        with self._cv:
            while True:
                for a in self.acks:
                    if a.get("seq") == seq:
                        return a
                left = end - time.perf_counter()
                if left <= 0 or self._closed.is_set():
                    raise BridgeClientError(f"scene {seq} was not acknowledged: last error "
                                            f"{self.errors[-1] if self.errors else None}")
                self._cv.wait(left)

    def send_pose(self, oid: str, pose: object, velocity: object | None = None, t: float | None = None) -> None:
        """Move a kinematic object.

        Parameters
        ----------
        oid : str
            The object's id.
        pose : array_like (7,)
            x, y, z [m], qw, qx, qy, qz, world frame.
        velocity : array_like (6,), optional
            vx, vy, vz [m/s], wx, wy, wz [rad/s] (send it when you have it: the bridge moves the object on with it).
        t : float, optional
            The application's time stamp [s].
        """
        u = {"id": oid, "pose": [float(v) for v in pose]}
        if velocity is not None:
            u["velocity"] = [float(v) for v in velocity]
        msg = {"type": "pose", "objects": [u]}
        if t is not None:
            msg["t"] = float(t)
        self.send(msg)

    def send_fingers(self, poses: list) -> None:
        """Send finger poses (the simulated device's tracker; a real device reads its own).

        Parameters
        ----------
        poses : list
            Per finger (finger 0 wears the device): x, y, z [m], qw, qx, qy, qz in the tracker frame, or None.
        """
        self.send({"type": "fingers", "fingers": [None if p is None else [float(v) for v in p] for p in poses]})

    def send_frame(self, rotation: object, translation: object) -> None:
        """Send the world-from-tracker frame: p_world = R p_tracker + t.

        Parameters
        ----------
        rotation : array_like (3, 3)
            R, orthonormal with determinant +1.
        translation : array_like (3,)
            t [m].
        """
        self.send({"type": "frame", "rotation": [[float(v) for v in r] for r in rotation],
                   "translation": [float(v) for v in translation]})

    def set_mode(self, mode: str) -> None:
        """Switch the mode.

        Parameters
        ----------
        mode : str
            ``"render"`` (the bridge renders the scene) or ``"wrench"`` (direct wrench mode).
        """
        self.send({"type": "mode", "mode": mode})

    def send_wrench(self, wrench: object) -> None:
        """Direct wrench mode: the wrench to apply; it lives one heartbeat lifetime.

        Parameters
        ----------
        wrench : array_like (4,)
            Fx, Fy, Fz [N], Mz [N·m], ON the finger in the device frame.
        """
        self.send({"type": "wrench", "wrench": [float(v) for v in wrench]})

    def heartbeat(self) -> None:
        """Send a heartbeat (keeps the command alive when nothing else is sent)."""
        self.send({"type": "heartbeat"})

    # ------------------------------------------------------------------------------------------- receiving

    def state(self, timeout: float | None = None) -> dict:
        """The latest state message (waits for the first one).

        Parameters
        ----------
        timeout : float, optional
            Seconds to wait (default the client's timeout).

        Returns
        -------
        dict
        """
        with self._cv:
            if not self._cv.wait_for(lambda: self._state is not None or self._closed.is_set(),
                                     self.timeout if timeout is None else timeout) or self._state is None:
                raise BridgeClientError("no state message from the bridge")
            return self._state

    def wait_state(self, predicate, timeout: float | None = None) -> dict:  # noqa: ANN001 - callable(dict) -> bool
        """Wait for a state message that satisfies a condition.

        Parameters
        ----------
        predicate : callable
            ``predicate(state) -> bool``.
        timeout : float, optional
            Seconds to wait (default the client's timeout).

        Returns
        -------
        dict
            The first state message (as seen by this client) that satisfies it.

        Raises
        ------
        BridgeClientError
            None did within the timeout.
        """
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
        """Wait for an error reply.

        Parameters
        ----------
        code : str
            Its error code.
        timeout : float, optional
            Seconds to wait (default the client's timeout).
        after : int
            Look only at the replies after the first ``after`` received.

        Returns
        -------
        dict
            The error reply.
        """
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
        """Time a round trip: ping → the haptic loop applies it at the start of its next tick → pong.

        Parameters
        ----------
        timeout : float, optional
            Seconds to wait for the pong (default the client's timeout).

        Returns
        -------
        float
            The round trip [s].

        Raises
        ------
        BridgeClientError
            No pong in time (e.g. the ping was over the rate limit and dropped).
        """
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
