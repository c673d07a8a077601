"""The bridge's network side, in a process of its own: the WebSocket server, the limits, the checks of every frame,
the state stream and the pongs (started by :class:`~origami_haptics.bridge.server.BridgeServer`).

Why a process and not a thread: a Python thread shares the haptic loop's GIL, so every frame it parses and every
state it encodes is time the 1900 Hz loop may wait for (measured: a 90 Hz application made 15–56 % of the ticks
overrun when the network ran as a thread of the loop's process). In its own process the network side costs the loop
nothing but the pipe: what reaches the loop's process is only checked messages, at most the rate limit's worth.

The process talks to the loop's process over two one-way pipes, one tuple a message:

* to the loop: ``("msg", cid, message, arrival)`` (a checked message of :mod:`messages`, arrival on
  ``time.perf_counter``: CLOCK_MONOTONIC, one clock for every process on Linux), ``("bye", cid, t)`` (the
  controlling application left), ``("want", rid)`` (a state, please), ``("counts", rid, counts)`` and
  ``("trace", rid, rows)`` (answers to the loop's queries), ``("ready", port)`` / ``("failed", text)`` once;
* from the loop: ``("pongs", [(cid, ping id)], t, tick, seen)``, ``("state", rid, state)`` (a ``state`` message
  without ``seq`` and ``errors``, which are this side's), ``("error", cid, code, text)`` (a message the loop's
  side refused), ``("counts?", rid)``, ``("trace?", rid, on)``, ``("stop",)``.

Nothing here blocks the event loop on the loop's process: both pipes are non-blocking (framing: :mod:`pipe`); what
goes to the loop is written at once while the pipe has room, else kept in a bounded buffer written as room appears
(:meth:`asyncio.AbstractEventLoop.add_writer`; full: the message is refused, ``rate_limited``, and counted), and the
loop's pipe is read when it has data (``add_reader``). When the loop's process ends, its pipe reads as closed and
this process ends too.

Security: binds 127.0.0.1 unless told another host, which needs a token (checked by the server before it starts
this process); the token is compared in constant time; only the first authenticated application controls the
device, later ones may watch; web pages are refused unless their origin is allowed.
"""

from __future__ import annotations

import asyncio
import collections
import hmac
import os
import select
import signal
import time
from dataclasses import dataclass, field

from origami_haptics.bridge.netlog import clip as _clip, log_line as _log_line, one_line_logger as _one_line_logger
from origami_haptics.bridge.pipe import AsyncWriter, FrameReader, frame, write_all
from origami_haptics.bridge.schema import (SCHEMA_VERSION, Bye, ErrorCode, Heartbeat, Hello, Limits, Ping, SceneMsg,
                                           decode, encode, error_message)
from origami_haptics.errors import BridgeProtocolError

__all__ = ["NetConfig", "NetServer", "main", "MAX_STATE_RATE"]

_HARD_CAP = 4  # frames over this × the size limit close the connection (1009) instead of being buffered
_ERROR_REPLIES_PER_S = 50.0  # error replies are themselves limited: a flood must not make the server flood back
_SCENES_PER_S = 5.0          # a scene builds a pipeline (milliseconds of work): far fewer of them than messages
_HELLO_TIMEOUT = 5.0         # s: a connection that says nothing holds no client slot for longer
_STATE_FRESH = 5e-4          # s: a state this young serves every stream that asks (one request for all of them)
_STATE_WAIT = 0.25           # s: a state request the loop's side has not answered by then is skipped
_TO_LOOP = 16 << 20          # bytes waiting for the pipe to the loop at most (then messages are refused)
MAX_STATE_RATE = 250.0  #: Hz: most states a second granted (the welcome's ``rate``): more shows an application nothing


@dataclass(frozen=True)
class NetConfig:
    """What the network process needs to know (picklable: it crosses into the spawned process).

    Attributes
    ----------
    host : str
        Address to bind.
    port : int
        TCP port (0: a free one).
    token : str or None
        Shared secret an application's hello must carry.
    limits : Limits
    allow_origins : tuple of str
        Web origins whose pages may connect.
    welcome : dict
        The loop's side of the welcome message (``loop_rate``, ``fade``, ``n_fingers``, ``finger_source``).
    """

    host: str
    port: int
    token: str | None
    limits: Limits
    allow_origins: tuple
    welcome: dict


@dataclass
class _Conn:
    """What the network process knows of one connection."""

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


class NetServer:
    """The WebSocket side of the bridge (see the module docstring); runs in :func:`main`.

    Parameters
    ----------
    config : NetConfig
    to_loop : int, optional
        Non-blocking write end of the pipe to the loop's process (None: limiter tests only, nothing is sent).
    from_loop : int, optional
        Non-blocking read end of the pipe from the loop's process.
    """

    def __init__(self, config: NetConfig, to_loop: int | None = None, from_loop: int | None = None) -> None:
        self.config = config
        self.limits = config.limits
        self.to_loop, self.from_loop = to_loop, from_loop
        self._reader = FrameReader(from_loop) if from_loop is not None else None
        self._writer: AsyncWriter | None = None  # made once the event loop runs
        self._conns: dict[int, _Conn] = {}
        self._next_cid = 1
        self._controller: int | None = None
        self.counts: collections.Counter = collections.Counter()  # refused messages by code, all connections
        self._aloop: asyncio.AbstractEventLoop | None = None
        self._done: asyncio.Event | None = None
        self._state: dict | None = None
        self._state_t = -1e9
        self._state_wait: asyncio.Future | None = None
        self._next_rid = 1
        self._trace: list | None = None
        self._ping_recv: dict = {}

    # ------------------------------------------------------------------------------------------- limits

    def admit(self, c: _Conn, now: float) -> bool:
        """Token bucket: sustained ``max_rate`` messages per second, ``burst`` at once.

        Parameters
        ----------
        c : _Conn
            The connection.
        now : float
            Its clock [s].

        Returns
        -------
        bool
            The message may be read.
        """
        lim = self.limits
        c.tokens = min(float(lim.burst), c.tokens + (now - c.refill_t) * lim.max_rate)
        c.err_tokens = min(10.0, c.err_tokens + (now - c.refill_t) * _ERROR_REPLIES_PER_S)
        c.refill_t = now
        if c.tokens >= 1.0:
            c.tokens -= 1.0
            return True
        return False

    def refuse(self, c: _Conn, code: str, text: str, seq: object = None) -> str | None:
        """Count a refused message; the error reply's text, unless error replies are over their own limit.

        Parameters
        ----------
        c : _Conn
            The connection.
        code : str
            An :class:`ErrorCode` value.
        text : str
            What was wrong.
        seq : object, optional
            The refused message's ``seq``.

        Returns
        -------
        str or None
            The frame to send back, or None (error replies over their limit).
        """
        c.errors[code] += 1
        c.refused += 1
        self.counts[code] += 1
        n = c.errors[code]
        if n & (n - 1) == 0:  # one line at the 1st, 2nd, 4th, 8th... of a kind: counted, and a flood stays a few lines
            _log_line(f"client {c.cid}: refused {code} ({n} so far on this connection): {text[:160]}")
        if c.err_tokens >= 1.0:
            c.err_tokens -= 1.0
            return encode(error_message(code, text, c.refused, seq))
        return None

    # ------------------------------------------------------------------------------------------- the pipes

    def _send(self, item: tuple) -> bool:
        """Send a tuple to the loop's process without blocking; False when too much already waits for the pipe
        (the loop's side is not reading) or it is closed."""
        return self._writer is not None and self._writer.send(item)

    def _readable(self) -> None:
        """Event loop callback: everything the loop's process has sent."""
        try:
            while True:
                items = self._reader.read()
                if not items:
                    return
                for item in items:
                    self._from_loop(item)
        except (EOFError, OSError):
            self._aloop.remove_reader(self.from_loop)
            self._done.set()  # the loop's process has ended: so does this one

    def _from_loop(self, item: tuple) -> None:  # noqa: C901 - one branch per kind
        kind = item[0]
        if kind == "pongs":
            _, pings, t, tick, seen = item
            for cid, pid in pings:
                c = self._conns.get(cid)
                if c is not None and c.ws is not None:
                    self._aloop.create_task(self._pong(c, pid, t, tick, seen))
        elif kind == "acks":
            for cid, msg in item[1]:
                c = self._conns.get(cid)
                if c is not None and c.ws is not None:
                    self._aloop.create_task(self._send_ws(c.ws, encode(msg)))
        elif kind == "state":
            _, rid, state = item
            self._state, self._state_t = state, time.perf_counter()
            w, self._state_wait = self._state_wait, None
            if w is not None and not w.done():
                w.set_result(state)
        elif kind == "error":
            _, cid, code, text = item
            c = self._conns.get(cid)
            if c is not None:
                reply = self.refuse(c, code, text)
                if reply and c.ws is not None:
                    self._aloop.create_task(self._send_ws(c.ws, reply))
        elif kind == "counts?":
            self._send(("counts", item[1], dict(self.counts)))
        elif kind == "trace?":
            rows, self._trace = self._trace or [], ([] if item[2] else None)
            self._ping_recv.clear()
            self._send(("trace", item[1], rows))
        elif kind == "stop":
            self._done.set()

    async def _send_ws(self, ws: object, frame: str) -> None:
        from websockets.exceptions import ConnectionClosed

        try:
            await ws.send(frame)
        except ConnectionClosed:
            pass

    async def _pong(self, c: _Conn, pid: int, t: float, tick: int, seen: float) -> None:
        from websockets.exceptions import ConnectionClosed

        started = time.perf_counter()
        try:
            await c.ws.send(encode({"type": "pong", "id": pid, "t": t, "tick": tick}))
        except ConnectionClosed:
            return
        if self._trace is not None:
            self._trace.append((pid, self._ping_recv.pop((c.cid, pid), float("nan")), seen, started,
                                time.perf_counter()))

    async def latest_state(self) -> dict | None:
        """The loop's newest state (one request to the loop's side serves every stream asking at once).

        Returns
        -------
        dict or None
            A ``state`` message without ``seq`` and ``errors``; None: the loop's side did not answer in time.
        """
        if time.perf_counter() - self._state_t <= _STATE_FRESH:
            return self._state
        if self._state_wait is None:
            rid, self._next_rid = self._next_rid, self._next_rid + 1
            self._state_wait = self._aloop.create_future()
            if not self._send(("want", rid)):
                self._state_wait = None
                return None
        try:
            return await asyncio.wait_for(asyncio.shield(self._state_wait), _STATE_WAIT)
        except asyncio.TimeoutError:
            self._state_wait = None
            return None

    # ------------------------------------------------------------------------------------------- serving

    async def serve(self) -> None:
        """Listen, tell the loop's process the port, serve until told to stop or the loop's process ends."""
        from websockets.asyncio.server import serve

        self._aloop = asyncio.get_running_loop()
        self._done = asyncio.Event()
        cfg = self.config
        cap = _HARD_CAP * self.limits.max_message_bytes
        # no compression: it costs time on every frame and a compressed frame can expand far past the size limit
        origins = [None, *cfg.allow_origins]  # None: no Origin header (a native client)
        try:
            server = await serve(self._handle, cfg.host, cfg.port, max_size=cap, compression=None, max_queue=64,
                                 origins=origins, ping_interval=5.0, ping_timeout=5.0, close_timeout=1.0,
                                 server_header=None, logger=_one_line_logger(self.counts))
        except OSError as exc:
            write_all(self.to_loop, frame(("failed", f"{type(exc).__name__}: {exc}")))
            return
        async with server:
            write_all(self.to_loop, frame(("ready", server.sockets[0].getsockname()[1])))
            self._writer = AsyncWriter(self.to_loop, self._aloop, _TO_LOOP, self._done.set)
            self._aloop.add_reader(self.from_loop, self._readable)
            await self._done.wait()
            server.close()
        self._writer.drain(0.5)  # what waits for the loop still goes (a departure among it), for a moment

    async def _reply(self, c: _Conn, ws: object, code: str, text: str) -> None:
        reply = self.refuse(c, code, text)
        if reply:
            await ws.send(reply)

    async def _handle(self, ws: object) -> None:  # noqa: C901 - the connection's life, in order
        from websockets.exceptions import ConnectionClosed

        lim = self.limits
        if len(self._conns) >= lim.max_clients:
            # one answer, always the same: the close code (an error message before it could be lost in the race
            # with the close, so a client would see one or the other)
            self.counts["too_many_clients"] += 1
            _log_line(f"refused a connection: {lim.max_clients} clients already ({self.counts['too_many_clients']} "
                      "so far)")
            await ws.close(1013, f"too many clients: the bridge takes {lim.max_clients} at once")
            return
        c = _Conn(self._next_cid, tokens=float(lim.burst), refill_t=time.perf_counter())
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
            async for text in ws:
                now = time.perf_counter()
                c.received += 1
                if not self.admit(c, now):
                    await self._reply(c, ws, ErrorCode.RATE_LIMITED.value,
                                      f"over the rate limit of {lim.max_rate:g} messages/s: dropped")
                    # stop reading until half the bucket has refilled: the flood waits in the sender's socket (TCP
                    # backpressure) instead of costing this process per message
                    await asyncio.sleep(0.5 * lim.burst / lim.max_rate)
                    continue
                try:
                    msg = decode(text, lim)
                except BridgeProtocolError as exc:
                    await self._reply(c, ws, exc.code, str(exc))
                    continue
                except Exception as exc:  # noqa: BLE001 - a frame the checks did not foresee: refused, not a 1011
                    _log_line(f"client {c.cid}: unforeseen frame refused ({type(exc).__name__}: {_clip(exc)})")
                    await self._reply(c, ws, ErrorCode.MALFORMED.value, f"message refused: {type(exc).__name__}")
                    continue
                if c.hello is None:
                    if not isinstance(msg, Hello):
                        await self._reply(c, ws, ErrorCode.UNAUTHORISED.value, "the first message must be a hello")
                        continue
                    token = self.config.token
                    if token is not None and not hmac.compare_digest(msg.token.encode(), token.encode()):
                        self.refuse(c, ErrorCode.UNAUTHORISED.value, "wrong token")
                        await ws.send(encode(error_message(ErrorCode.UNAUTHORISED.value, "wrong token", c.refused)))
                        await ws.close(1008, "wrong token")
                        return
                    c.hello, c.rate = msg, min(msg.rate, MAX_STATE_RATE)  # the welcome says the rate granted
                    controls = self._controller is None
                    if controls:
                        self._controller = c.cid
                        self._send(("msg", c.cid, msg, now))
                    await ws.send(encode(self._welcome(c, controls)))
                    sender = asyncio.create_task(self._stream(ws, c))
                    continue
                if isinstance(msg, Bye):
                    break
                if isinstance(msg, Hello):
                    continue  # a second hello: the session is the first one's (docs/bridge.md)
                if isinstance(msg, Ping):
                    if self._trace is not None:
                        self._ping_recv[(c.cid, msg.id)] = now
                    # answered once the loop has seen it: a true round trip
                    if not self._send(("msg", c.cid, msg, now)):
                        await self._reply(c, ws, ErrorCode.RATE_LIMITED.value, "the haptic loop is not keeping up")
                    continue
                if c.cid != self._controller:
                    if not isinstance(msg, Heartbeat):
                        await self._reply(c, ws, ErrorCode.UNAUTHORISED.value,
                                          "another application controls the device: this connection only watches")
                    continue
                if isinstance(msg, SceneMsg):
                    if now - c.last_scene < 1.0 / _SCENES_PER_S:
                        await self._reply(c, ws, ErrorCode.RATE_LIMITED.value,
                                          f"at most {_SCENES_PER_S:g} scenes per second: dropped")
                        continue
                    c.last_scene = now
                # checked against the scene and built (scenes) by the loop's process, off its loop thread
                if not self._send(("msg", c.cid, msg, now)):
                    await self._reply(c, ws, ErrorCode.RATE_LIMITED.value, "the haptic loop is not keeping up")
        except ConnectionClosed as exc:
            if exc.rcvd is None and exc.sent is not None and exc.sent.code == 1009:
                self.refuse(c, ErrorCode.OVERSIZED.value, "frame over the hard size cap: connection closed")
        finally:
            deadline.cancel()
            if sender is not None:
                sender.cancel()
            self._conns.pop(c.cid, None)
            if self._controller == c.cid:
                self._controller = None
                # a disconnect never leaves force on: the loop fades to zero at once, whatever the heartbeat; this
                # one must reach the loop, so it waits for room rather than be dropped
                item = ("bye", c.cid, time.perf_counter())
                while not self._send(item) and not self._done.is_set():
                    await asyncio.sleep(0.001)

    def _welcome(self, c: _Conn, controls: bool) -> dict:
        return {"type": "welcome", "version": SCHEMA_VERSION, "server": "origami-haptics bridge",
                "client_id": c.cid, "controls": controls, "rate": c.rate,
                "rate_asked": c.hello.rate if c.hello else None, **self.config.welcome,
                "heartbeat": c.hello.heartbeat if c.hello else None, "limits": self.limits.to_dict()}

    async def _stream(self, ws: object, c: _Conn) -> None:
        """State messages at the connection's rate (pongs go out on their own: :meth:`_pong`)."""
        from websockets.exceptions import ConnectionClosed

        period = 1.0 / c.rate
        nxt = time.perf_counter()
        seq = 0
        sent: collections.deque = collections.deque()  # send times of the last second: the rate delivered
        try:
            while True:
                await asyncio.sleep(max(0.0, nxt - time.perf_counter()))
                state = await self.latest_state()
                if state is not None:
                    seq += 1
                    now = time.perf_counter()
                    sent.append(now)
                    while now - sent[0] > 1.0:  # what this stream delivers: fewer than granted when loaded
                        sent.popleft()
                    await ws.send(encode({**state, "seq": seq, "errors": dict(c.errors), "stream_rate": len(sent)}))
                nxt += period
                if nxt < time.perf_counter():
                    nxt = time.perf_counter() + period
        except ConnectionClosed:
            pass
        except Exception as exc:  # noqa: BLE001 - a bug here must not pass silently: the stream is the app's view
            await ws.close(1011, f"bridge state stream failed: {type(exc).__name__}: {exc}")


def main(config: NetConfig, to_loop: int, from_loop: int) -> None:
    """Serve until the loop's process says stop or ends.

    Parameters
    ----------
    config : NetConfig
    to_loop, from_loop : int
        The pipes' non-blocking file descriptors, to and from the loop's process.
    """
    # Ctrl-C reaches every process of the terminal's group: the loop's process stops this one (through "stop" or
    # by ending, which closes the pipe), so that the loop decides the order: zero current first
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    asyncio.run(NetServer(config, to_loop, from_loop).serve())


def _entry(argv: list) -> int:
    """``python -m origami_haptics.bridge.netproc FD_FROM_LOOP FD_TO_LOOP``: the pipes' file descriptors, inherited;
    the first frame from the loop is the :class:`NetConfig` (not the command line: the token is a secret, and the
    command line of a process is visible to every user of the machine)."""
    from_loop, to_loop = int(argv[0]), int(argv[1])
    os.set_blocking(from_loop, False)
    os.set_blocking(to_loop, False)
    reader = FrameReader(from_loop)
    config = None
    try:
        while config is None:
            select.select([from_loop], [], [], 1.0)
            got = reader.read()
            config = got[0] if got else None
    except EOFError:
        return 1
    if not isinstance(config, NetConfig):
        write_all(to_loop, frame(("failed", f"expected the configuration first, got {type(config).__name__}")))
        return 2
    main(config, to_loop, from_loop)
    return 0


if __name__ == "__main__":
    import sys

    # run as the package's module, not as __main__: the configuration unpickles as that module's NetConfig
    from origami_haptics.bridge import netproc

    sys.exit(netproc._entry(sys.argv[1:]))
