"""The bridge server: WebSockets on loopback (JSON frames, :mod:`schema`), the haptic loop in its own thread.

Two threads, and the loop never waits for the network:

* the **loop thread** paces :meth:`BridgeCore.tick` at the pipeline's rate (1900 Hz) against absolute deadlines;
  each tick it takes at most ``inbox_per_tick`` checked messages from a lock-free deque and publishes the tick's
  snapshot by assigning one reference;
* the **network thread** runs an asyncio event loop with the WebSocket server: it reads, size- and rate-limits,
  parses and checks every frame (:func:`schema.decode`), builds scenes (:func:`scene.build_scene`), and streams
  ``state`` messages at each application's rate from the latest snapshot.

Both are Python threads of one process, so they share the GIL. The loop thread sets the interpreter's switch
interval to 0.1 ms before it sleeps, so that when it wakes it gets the GIL back from a busy network thread within
0.1 ms, and to 5 ms while it ticks, so that the network thread cannot force it out mid-tick (a tick takes ~0.2 ms,
then the loop sleeps and releases the GIL). Every piece of network-side work is bounded (frames by size, messages
by rate, scenes by objects and triangles and per second).
A flood of messages is dropped unparsed by the rate limiter once over the limit, and while over it the connection
is read no faster than the limit, so that the rest of the flood waits in the sender's socket (TCP backpressure)
instead of costing the process CPU per message (benchmarks/bridge.py measures the loop's overruns idle, with a
90 Hz client and with a flooding client).

Security: binds 127.0.0.1 unless given another host, which needs a token (:class:`BridgeServer`); the token is
compared in constant time; only the first authenticated application controls the device, later ones may watch.
"""

from __future__ import annotations

import asyncio
import collections
import hmac
import sys
import threading
import time
from dataclasses import dataclass, field

from origami_haptics.bridge.schema import (SCHEMA_VERSION, Bye, ErrorCode, Heartbeat, Hello, Limits, Ping, SceneMsg,
                                           decode, encode, error_message)
from origami_haptics.errors import BridgeProtocolError, InputError, OrigamiHapticsError

__all__ = ["BridgeServer", "LOOPBACK"]

LOOPBACK = ("127.0.0.1", "::1", "localhost")
_HARD_CAP = 4  # frames over this × the size limit close the connection (1009) instead of being buffered
_ERROR_REPLIES_PER_S = 50.0  # error replies are themselves limited: a flood must not make the server flood back
_SCENES_PER_S = 5.0          # a scene builds a pipeline (milliseconds of work): far fewer of them than messages
_HELLO_TIMEOUT = 5.0         # s: a connection that says nothing holds no client slot for longer
_WAKE_SWITCH = 1e-4          # s: the interpreter's switch interval while the loop sleeps ...
_TICK_SWITCH = 5e-3          # s: ... and while it ticks (see BridgeServer._run_loop)


@dataclass
class _Conn:
    """What the server knows of one connection (touched by the network thread only, except ``last_seen``)."""

    cid: int
    rate: float = 90.0
    hello: Hello | None = None
    tokens: float = 0.0
    refill_t: float = 0.0
    err_tokens: float = 10.0
    errors: collections.Counter = field(default_factory=collections.Counter)
    refused: int = 0
    received: int = 0
    last_scene: float = -1e9
    ws: object | None = None


class BridgeServer:
    """Serve a :class:`~origami_haptics.bridge.core.BridgeCore` over WebSockets.

    Parameters
    ----------
    core : BridgeCore
        The haptic side (pipeline, scene, heartbeat); its :meth:`tick` runs in this server's loop thread.
    host : str
        Address to bind; loopback by default. Anything else is a network and needs ``token``.
    port : int
        TCP port; 0 picks a free one (see :attr:`address`).
    token : str, optional
        Shared secret the application's hello must carry (required off loopback; at least 16 characters).
    limits : Limits
    lsl : object, optional
        Lab Streaming Layer outlets (:class:`origami_haptics.bridge.lsl.LabStreams`), fed at ``lsl_rate``.
    lsl_rate : float
        Samples per second pushed to the outlets [Hz].
    inbox_per_tick : int
        Most messages the loop applies in one tick (the rest wait for the next ticks).
    loop : bool
        Run the haptic loop in a thread of this server (default). False: the caller's real-time loop ticks the core
        and drains the inbox between its ticks (:meth:`take`, :meth:`answer`; ``ohd run --bridge``,
        :mod:`origami_haptics.bridge.run`).
    allow_origins : sequence of str
        Web origins (``"https://lab.example"``) whose pages may connect. By default none: a connection that carries
        an ``Origin`` header (every browser sends one, native clients do not) is refused with HTTP 403, so that a
        web page open in the user's browser cannot reach the device through loopback.
    """

    def __init__(self, core: object, *, host: str = "127.0.0.1", port: int = 0, token: str | None = None,
                 limits: Limits = Limits(), lsl: object | None = None, lsl_rate: float = 250.0,
                 inbox_per_tick: int = 16, allow_origins: tuple = (), loop: bool = True) -> None:
        if host not in LOOPBACK and not token:
            raise OrigamiHapticsError(f"serving on {host!r} (not loopback) needs a shared token (--token)")
        if token is not None and len(token) < 16:
            raise OrigamiHapticsError(f"the bridge token must have at least 16 characters, it has {len(token)}")
        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise InputError(f"port must be an integer in [0, 65535], got {port!r}")
        if not (isinstance(inbox_per_tick, int) and inbox_per_tick >= 1):
            raise InputError(f"inbox_per_tick must be an integer >= 1, got {inbox_per_tick!r}")
        self.core = core
        self.host, self.port, self.token, self.limits = host, port, token, limits
        self.lsl, self.lsl_rate = lsl, float(lsl_rate)
        self.inbox_per_tick = inbox_per_tick
        self.allow_origins = tuple(str(o) for o in allow_origins)
        self.loop = bool(loop)
        self._inbox: collections.deque = collections.deque()
        self._conns: dict[int, _Conn] = {}
        self._next_cid = 1
        self._controller: int | None = None
        self.counts: collections.Counter = collections.Counter()  # refused messages by code, all connections
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._aloop: asyncio.AbstractEventLoop | None = None
        self._threads: list[threading.Thread] = []
        self._switch: float | None = None
        self._error: BaseException | None = None
        #: set to a list to time every ping through the server: (ping id, received, seen by the loop, pong task
        #: started, pong written) [s, time.perf_counter] (benchmarks/bridge.py); None: no timing (the default)
        self.trace: list | None = None
        self._ping_recv: dict = {}

    # ------------------------------------------------------------------------------------------- lifecycle

    @property
    def address(self) -> str:
        """``ws://host:port`` once started."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def start(self) -> str:
        """Start the network thread, then (once it listens) the loop thread.

        Returns
        -------
        str
            :attr:`address`.

        Raises
        ------
        OrigamiHapticsError
            It could not listen (port in use, bad host).
        """
        net_t = threading.Thread(target=self._run_network, name="ohd-bridge-network", daemon=True)
        self._threads = [net_t]
        if self.loop:  # the caller's loop sets its own switch interval (device.loop.RealTimeLoop does)
            self._switch = sys.getswitchinterval()
            sys.setswitchinterval(_WAKE_SWITCH)
        net_t.start()
        if not self._ready.wait(10.0) or self._error is not None:
            self.stop()
            raise OrigamiHapticsError(f"the bridge could not listen on {self.host}:{self.port}: {self._error}")
        if self.loop:
            loop_t = threading.Thread(target=self._run_loop, name="ohd-bridge-haptic-loop", daemon=True)
            self._threads.append(loop_t)
            loop_t.start()
        return self.address

    def take(self) -> tuple | None:
        """The oldest message waiting for the loop (with ``loop=False``: the caller's loop thread, between ticks).

        Returns
        -------
        tuple or None
            (client id, prepared message or None for a departure, arrival [s, time.perf_counter]); None: none waits.
        """
        try:
            return self._inbox.popleft()
        except IndexError:
            return None

    def answer(self, snap: object) -> None:
        """Hand the pings a published snapshot has seen back to the network thread (from the loop thread).

        Parameters
        ----------
        snap : Snapshot
            Its ``pings`` get their pongs.
        """
        if snap.pings:
            self._answer(snap)

    def stop(self) -> None:
        """Stop both threads; the loop ends at zero current (:meth:`BridgeCore.close`)."""
        self._stop.set()
        if self._aloop is not None and self._aloop.is_running():
            self._aloop.call_soon_threadsafe(lambda: None)
        for t in self._threads:
            if t.is_alive() and t is not threading.current_thread():
                t.join(5.0)
        self.core.close()
        if self._switch is not None:
            sys.setswitchinterval(self._switch)
            self._switch = None

    def __enter__(self) -> "BridgeServer":
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def request_stop(self) -> None:
        """Ask :meth:`serve_forever` to return (safe from a signal handler); the caller then calls :meth:`stop`."""
        self._stop.set()

    def serve_forever(self) -> None:
        """Run until interrupted (Ctrl-C) or :meth:`stop`."""
        try:
            while not self._stop.wait(0.5):
                pass
        except KeyboardInterrupt:
            pass

    # ------------------------------------------------------------------------------------------- the loop thread

    def _run_loop(self) -> None:
        core, inbox, most = self.core, self._inbox, self.inbox_per_tick
        period = 1.0 / core.rate
        t0 = time.perf_counter()
        deadline = t0
        setsw = sys.setswitchinterval
        try:
            while not self._stop.is_set():
                now = time.perf_counter()
                if now < deadline:
                    # short while it waits: woken, it gets the GIL back within 0.1 ms of asking for it
                    setsw(_WAKE_SWITCH)
                    time.sleep(deadline - now)
                    now = time.perf_counter()
                # long while it ticks: a busy network thread cannot force it out mid-tick (the network thread waits
                # at most one tick, ~0.2 ms, since the loop releases the GIL when it sleeps again)
                setsw(_TICK_SWITCH)
                for _ in range(most):
                    if not inbox:
                        break
                    cid, msg, t_arr = inbox.popleft()
                    core.apply(cid, msg, t_arr - t0)
                snap = core.tick(now - t0, late=now - deadline)
                if snap.pings:
                    self._answer(snap)
                deadline += period
                done = time.perf_counter()
                core.stats.compute(done - now)
                if done > deadline:  # this tick ran into the next one's slot: an overrun; do not try to catch up
                    core.stats.overrun(done - deadline)
                    deadline = done
        except BaseException as exc:  # noqa: BLE001 - any failure of the loop ends at zero current
            self._error = exc
            core.fault(f"bridge loop error: {type(exc).__name__}: {exc}")
        finally:
            core.close()

    def _answer(self, snap: object) -> None:
        """Hand the pings this tick has seen back to the network thread (one thread-safe wake-up); each pong is
        written at once by a task of its own, not by the state stream (which would add its own wake-up)."""
        loop = self._aloop
        if loop is None:
            return
        pings = list(snap.pings)
        seen = time.perf_counter()

        def deliver() -> None:
            for cid, pid in pings:
                c = self._conns.get(cid)
                if c is not None and c.ws is not None:
                    loop.create_task(self._pong(c, pid, snap.t, snap.tick, seen))

        loop.call_soon_threadsafe(deliver)

    async def _pong(self, c: _Conn, pid: int, t: float, tick: int, seen: float) -> None:
        from websockets.exceptions import ConnectionClosed

        started = time.perf_counter()
        try:
            await c.ws.send(encode({"type": "pong", "id": pid, "t": t, "tick": tick}))
        except ConnectionClosed:
            return
        if self.trace is not None:
            self.trace.append((pid, self._ping_recv.pop((c.cid, pid), float("nan")), seen, started,
                               time.perf_counter()))

    # ------------------------------------------------------------------------------------------- the network thread

    def _run_network(self) -> None:
        try:
            asyncio.run(self._serve())
        except BaseException as exc:  # noqa: BLE001 - reported through start()
            self._error = exc
            self._ready.set()

    async def _serve(self) -> None:
        from websockets.asyncio.server import serve

        self._aloop = asyncio.get_running_loop()
        cap = _HARD_CAP * self.limits.max_message_bytes
        # no compression: it costs time on every frame and a compressed frame can expand far past the size limit
        origins = [None, *self.allow_origins]  # None: no Origin header (a native client)
        async with serve(self._handle, self.host, self.port, max_size=cap, compression=None, max_queue=64,
                         origins=origins,
                         ping_interval=5.0, ping_timeout=5.0, close_timeout=1.0, server_header=None) as server:
            self.port = server.sockets[0].getsockname()[1]
            self._ready.set()
            tasks = set()
            if self.lsl is not None:
                tasks.add(asyncio.create_task(self._lsl_feed()))
            while not self._stop.is_set():
                await asyncio.sleep(0.05)
            for t in tasks:
                t.cancel()
            server.close()

    async def _lsl_feed(self) -> None:
        period = 1.0 / self.lsl_rate
        last = -1
        while True:
            snap = self.core.snapshot
            if snap is not None and snap.tick != last:
                last = snap.tick
                self.lsl.push(snap)
            await asyncio.sleep(period)

    def _refuse(self, c: _Conn, code: str, text: str, seq: object = None) -> str | None:
        """Count a refused message; the error reply's text, unless error replies are over their own limit."""
        c.errors[code] += 1
        c.refused += 1
        self.counts[code] += 1
        if c.err_tokens >= 1.0:
            c.err_tokens -= 1.0
            return encode(error_message(code, text, c.refused, seq))
        return None

    def _admit(self, c: _Conn, now: float) -> bool:
        """Token bucket: sustained ``max_rate`` messages per second, ``burst`` at once."""
        lim = self.limits
        c.tokens = min(float(lim.burst), c.tokens + (now - c.refill_t) * lim.max_rate)
        c.err_tokens = min(10.0, c.err_tokens + (now - c.refill_t) * _ERROR_REPLIES_PER_S)
        c.refill_t = now
        if c.tokens >= 1.0:
            c.tokens -= 1.0
            return True
        return False

    async def _handle(self, ws: object) -> None:  # noqa: C901 - the connection's life, in order
        from websockets.exceptions import ConnectionClosed

        if len(self._conns) >= self.limits.max_clients:
            await ws.send(encode(error_message(ErrorCode.BAD_VALUE.value,
                                               f"the bridge has {self.limits.max_clients} clients already", 1)))
            await ws.close(1013, "too many clients")
            return
        c = _Conn(self._next_cid, tokens=float(self.limits.burst), refill_t=time.perf_counter())
        self._next_cid += 1
        c.ws = ws
        self._conns[c.cid] = c
        sender = None

        async def hello_deadline() -> None:
            await asyncio.sleep(_HELLO_TIMEOUT)
            if c.hello is None:
                await ws.close(1008, f"no hello within {_HELLO_TIMEOUT:g} s")

        deadline = asyncio.create_task(hello_deadline())
        try:
            async for frame in ws:
                now = time.perf_counter()
                c.received += 1
                if not self._admit(c, now):
                    reply = self._refuse(c, ErrorCode.RATE_LIMITED.value,
                                         f"over the rate limit of {self.limits.max_rate:g} messages/s: dropped")
                    if reply:
                        await ws.send(reply)
                    # stop reading until half the bucket has refilled: the flood waits in the sender's socket (TCP
                    # backpressure) instead of costing this process, and the loop's share of the GIL, per message
                    await asyncio.sleep(0.5 * self.limits.burst / self.limits.max_rate)
                    continue
                try:
                    msg = decode(frame, self.limits)
                except BridgeProtocolError as exc:
                    reply = self._refuse(c, exc.code, str(exc))
                    if reply:
                        await ws.send(reply)
                    continue
                if c.hello is None:
                    if not isinstance(msg, Hello):
                        reply = self._refuse(c, ErrorCode.UNAUTHORISED.value, "the first message must be a hello")
                        if reply:
                            await ws.send(reply)
                        continue
                    if self.token is not None and not hmac.compare_digest(msg.token.encode(), self.token.encode()):
                        self._refuse(c, ErrorCode.UNAUTHORISED.value, "wrong token")
                        await ws.send(encode(error_message(ErrorCode.UNAUTHORISED.value, "wrong token", c.refused)))
                        await ws.close(1008, "wrong token")
                        return
                    c.hello, c.rate = msg, msg.rate
                    controls = self._controller is None
                    if controls:
                        self._controller = c.cid
                        self._inbox.append((c.cid, msg, now))
                    await ws.send(encode(self._welcome(c, controls)))
                    sender = asyncio.create_task(self._stream(ws, c))
                    continue
                if isinstance(msg, Bye):
                    break
                if isinstance(msg, Ping):
                    if self.trace is not None:
                        self._ping_recv[(c.cid, msg.id)] = now
                    self._inbox.append((c.cid, msg, now))  # answered once the loop has seen it: a true round trip
                    continue
                if c.cid != self._controller:
                    if not isinstance(msg, Heartbeat):
                        reply = self._refuse(c, ErrorCode.UNAUTHORISED.value,
                                             "another application controls the device: this connection only watches")
                        if reply:
                            await ws.send(reply)
                    continue
                if isinstance(msg, SceneMsg):
                    if now - c.last_scene < 1.0 / _SCENES_PER_S:
                        reply = self._refuse(c, ErrorCode.RATE_LIMITED.value,
                                             f"at most {_SCENES_PER_S:g} scenes per second: dropped")
                        if reply:
                            await ws.send(reply)
                        continue
                    c.last_scene = now
                try:
                    msg = self.core.prepare(msg)  # checked and built here, in the network thread, not in the loop
                except BridgeProtocolError as exc:
                    reply = self._refuse(c, exc.code, str(exc))
                    if reply:
                        await ws.send(reply)
                    continue
                self._inbox.append((c.cid, msg, now))
        except ConnectionClosed as exc:
            if exc.rcvd is None and exc.sent is not None and exc.sent.code == 1009:
                self._refuse(c, ErrorCode.OVERSIZED.value, "frame over the hard size cap: connection closed")
        finally:
            deadline.cancel()
            if sender is not None:
                sender.cancel()
            self._conns.pop(c.cid, None)
            if self._controller == c.cid:
                self._controller = None
                # a disconnect never leaves force on: the core fades to zero at once, whatever the heartbeat
                self._inbox.append((c.cid, None, time.perf_counter()))

    def _welcome(self, c: _Conn, controls: bool) -> dict:
        core = self.core
        return {"type": "welcome", "version": SCHEMA_VERSION, "server": "origami-haptics bridge",
                "client_id": c.cid, "controls": controls, "rate": c.rate, "loop_rate": core.rate,
                "heartbeat": c.hello.heartbeat if c.hello else None, "fade": core.fade,
                "n_fingers": core.n_fingers, "finger_source": core.finger_source, "limits": self.limits.to_dict()}

    async def _stream(self, ws: object, c: _Conn) -> None:
        """State messages at the connection's rate (pongs go out on their own: :meth:`_answer`)."""
        from websockets.exceptions import ConnectionClosed

        try:
            await self._stream_until_closed(ws, c)
        except ConnectionClosed:
            pass
        except Exception as exc:  # noqa: BLE001 - a bug here must not pass silently: the stream is the app's view
            self._error = exc
            await ws.close(1011, f"bridge state stream failed: {type(exc).__name__}")

    async def _stream_until_closed(self, ws: object, c: _Conn) -> None:
        period = 1.0 / c.rate
        nxt = time.perf_counter()
        seq = 0
        while True:
            await asyncio.sleep(max(0.0, nxt - time.perf_counter()))
            snap = self.core.snapshot
            if snap is not None:
                seq += 1
                await ws.send(encode(self.core.state_message(snap, seq, dict(c.errors))))
            nxt += period
            if nxt < time.perf_counter():
                nxt = time.perf_counter() + period
