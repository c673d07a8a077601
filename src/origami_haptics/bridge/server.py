"""The bridge server: the haptic loop in a thread of this process, the network side (WebSockets on loopback, JSON
frames, :mod:`schema`) in a process of its own (:mod:`netproc`), the two joined by pipes.

Why two processes: Python threads share one GIL, so a network thread parsing frames and encoding states makes the
1900 Hz loop wait for it. With the network in its own process, this process runs only what the loop needs:

* the **loop thread** paces :meth:`BridgeCore.tick` at the pipeline's rate against absolute deadlines (sleeping
  to the last 0.1 ms, then busy-waiting, so that a tick starts on time). At the start of each tick it reads what
  the network process has sent, without blocking (:meth:`pump`: one ``read`` call), checks each message against the
  scene (:meth:`BridgeCore.prepare`, microseconds), applies at most ``inbox_per_tick`` of them, answers the pings
  among them by writing the pong straight into the pipe (a pong says the loop has everything sent before it; if
  the frame does not fit at once, the sender writes it), steps the pipeline and publishes the tick's snapshot by
  assigning one reference. No message waits for a thread to be scheduled;
* the **builder thread** prepares what is heavy, off the loop: a scene and its pipeline, a mode switch (milliseconds,
  an overrun in the loop); while one is pending, the messages after it go the same way, in order;
* the **sender thread** builds the states the network process asks for (from the latest snapshot, woken after the
  loop's step so that it runs while the loop sleeps) and writes them and the refusals to the pipe, so the loop never
  waits for a write. Small frames go in one atomic write without a lock, so a sender that waits for the GIL never
  holds a pong back.

The loop thread sets the interpreter's switch interval to 0.1 ms while it waits and reads the pipe (a thread that
takes the GIL during a system call is forced out within 0.1 ms), and to 5 ms while it steps, so that no other thread
forces it out mid-tick. The compiled kernels of the step keep the GIL (``origami_haptics._util.jit``).

Everything that reaches this process is bounded: the network process drops floods unparsed (rate limit), refuses
oversized and malformed frames and passes on only checked messages, at most the rate limit's worth per second.
When the network process ends (crash, killed), the pipe reads as closed: the controlling application is treated as
gone (the force fades to zero) and :meth:`serve_forever` returns with the error. When this process ends, the network
process reads its pipe as closed and ends too.

Security: binds 127.0.0.1 unless given another host, which needs a token (:class:`BridgeServer`); see
:mod:`netproc` for the rest.
"""

from __future__ import annotations

import collections
import itertools
import math
import os
import queue
import subprocess
import sys
import threading
import time

from origami_haptics.bridge.inbound import Inbound
from origami_haptics.bridge.netproc import NetConfig
from origami_haptics.bridge.pipe import ATOMIC, frame, spawn, try_write, write_all
from origami_haptics.bridge.schema import Limits
from origami_haptics.control.loop import PacedLoop
from origami_haptics.errors import InputError, OrigamiHapticsError

__all__ = ["BridgeServer", "LOOPBACK"]

LOOPBACK = ("127.0.0.1", "::1", "localhost")
_WAKE_SWITCH = 1e-4   # s: the interpreter's switch interval while the loop sleeps ...
_TICK_SWITCH = 5e-3   # s: ... and while it ticks (see BridgeServer._run_loop)
_START_TIMEOUT = 60.0  # s: for the network process to import and listen (a loaded CI machine is slow)
_QUERY_TIMEOUT = 10.0  # s: for the network process to answer a query (counts, trace)


class BridgeServer:
    """Serve a :class:`~origami_haptics.bridge.core.BridgeCore` over WebSockets (see the module docstring).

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
        Lab Streaming Layer outlets (:class:`origami_haptics.bridge.lsl.LabStreams`), fed at ``lsl_rate`` from a
        thread of this process.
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
    spin : float
        The last part of each wait for the next tick [s] that the loop busy-waits instead of sleeping, so that the
        tick starts on time rather than when the scheduler wakes the thread (50–150 µs late on this project's VM).
        The GIL is held meanwhile (the builder and sender threads run in the rest of the wait). Measured with a
        90 Hz client: overruns 4–6 % with 0, 2.5 % with 0.1 ms.
    record_rate : float
        Records of the tick (the snapshot the states are built from) per second [Hz], besides every tick that
        answers a ping or acknowledges a scene (``BridgeCore.record_every``); at least the fastest state stream
        (250 Hz).
    loop_setup : callable, optional
        Called first in the loop thread, e.g. to ask for real-time scheduling for that thread alone
        (``origami_haptics.device.loop.realtime``: on Linux SCHED_FIFO and CPU affinity are per thread, so the
        builder and sender threads and the network process stay on the normal scheduler); what it returns is
        :attr:`loop_report` once :meth:`start` returns.
    """

    def __init__(self, core: object, *, host: str = "127.0.0.1", port: int = 0, token: str | None = None,
                 limits: Limits = Limits(), lsl: object | None = None, lsl_rate: float = 250.0,
                 inbox_per_tick: int = 16, allow_origins: tuple = (), loop: bool = True, spin: float = 1e-4,
                 loop_setup: object | None = None, record_rate: float = 250.0) -> None:
        if not (isinstance(record_rate, (int, float)) and math.isfinite(record_rate) and record_rate > 0):
            raise InputError(f"record_rate must be a finite number > 0 Hz, got {record_rate!r}")
        if host not in LOOPBACK and not token:
            raise OrigamiHapticsError(f"serving on {host!r} (not loopback) needs a shared token (--token)")
        if token is not None and len(token) < 16:
            raise OrigamiHapticsError(f"the bridge token must have at least 16 characters, it has {len(token)}")
        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise InputError(f"port must be an integer in [0, 65535], got {port!r}")
        if not (isinstance(inbox_per_tick, int) and inbox_per_tick >= 1):
            raise InputError(f"inbox_per_tick must be an integer >= 1, got {inbox_per_tick!r}")
        if not (isinstance(spin, (int, float)) and 0.0 <= spin <= 1e-3):
            raise InputError(f"spin must be a number of seconds in [0, 0.001], got {spin!r}")
        self.core = core
        core.record_every = max(1, int(core.rate // record_rate))
        core.on_ack = self.post_acks  # scene acknowledgements go out as the tick that swapped the scene in publishes
        self.host, self.port, self.token, self.limits = host, port, token, limits
        self.lsl, self.lsl_rate = lsl, float(lsl_rate)
        self.inbox_per_tick = inbox_per_tick
        self.allow_origins = tuple(str(o) for o in allow_origins)
        self.loop = bool(loop)
        self.loop_setup = loop_setup
        self.spin = float(spin)
        #: what ``loop_setup`` returned (None without one)
        self.loop_report: object | None = None
        self._loop_started = threading.Event()
        self._out: queue.SimpleQueue = queue.SimpleQueue()  # to the sender thread (put: one C call, never blocks)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._proc: object | None = None
        self._rx = self._tx = None  # the pipes' file descriptors (non-blocking): from and to the network process
        self._in: Inbound | None = None  # the loop's side of the pipe from the network process
        self._paced: PacedLoop | None = None  # the one paced loop, while it runs
        self._wlock = threading.Lock()  # one writer of a frame at a time (the sender, or the loop's direct pongs)
        self._switch: float | None = None
        self._error: BaseException | None = None
        self._rids = itertools.count(1)
        self._counts: collections.Counter = collections.Counter()

    # ------------------------------------------------------------------------------------------- lifecycle

    @property
    def address(self) -> str:
        """``ws://host:port`` once started."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    @property
    def network_pid(self) -> int | None:
        """The network process's id once started (None before)."""
        return None if self._proc is None else self._proc.pid

    @property
    def error(self) -> BaseException | None:
        """What ended the loop or the network process, if anything did (None while all is well)."""
        return self._error

    def net_config(self) -> NetConfig:
        """What the network process is started with (its part of the welcome comes from :attr:`core`).

        Returns
        -------
        NetConfig
        """
        core = self.core
        welcome = {"loop_rate": core.rate, "fade": core.fade, "n_fingers": core.n_fingers,
                   "finger_source": core.finger_source}
        return NetConfig(self.host, self.port, self.token, self.limits, self.allow_origins, welcome)

    def start(self) -> str:
        """Start the network process, then (once it listens) this process's threads.

        Returns
        -------
        str
            :attr:`address`.

        Raises
        ------
        OrigamiHapticsError
            It could not listen (port in use, bad host) or did not start.
        """
        self._proc, self._tx, self._rx, reader, first = spawn("origami_haptics.bridge.netproc", self.net_config(),
                                                              _START_TIMEOUT)
        self._in = Inbound(self.core, reader, self._out, max(32, 2 * self.inbox_per_tick), self._failed)
        if first is None or first[0] != "ready":
            why = first[1] if first else f"no answer within {_START_TIMEOUT:g} s"
            self._kill()
            raise OrigamiHapticsError(f"the bridge could not listen on {self.host}:{self.port}: {why}")
        self.port = int(first[1])
        self._threads = [self._in.builder, threading.Thread(target=self._send, name="ohd-bridge-sender", daemon=True)]
        if self.lsl is not None:
            self._threads.append(threading.Thread(target=self._lsl_feed, name="ohd-bridge-lsl", daemon=True))
        if self.loop:  # the caller's loop sets its own switch interval (device.loop.RealTimeLoop does)
            self._switch = sys.getswitchinterval()
            sys.setswitchinterval(_WAKE_SWITCH)
            self._threads.append(threading.Thread(target=self._run_loop, name="ohd-bridge-haptic-loop", daemon=True))
        for t in self._threads:
            t.start()
        if self.loop and self.loop_setup is not None:
            self._loop_started.wait(10.0)
            if self._error is not None:
                exc = self._error
                self.stop()
                raise OrigamiHapticsError(f"the bridge's loop setup failed: {type(exc).__name__}: {exc}") from exc
        return self.address

    def pump(self) -> None:
        """Read what the network process has sent, without blocking (the loop thread, at the start of a tick; with
        ``loop=False`` the caller's loop calls it before :meth:`take`): :meth:`Inbound.pump`."""
        if self._in is not None:
            self._in.pump()

    def take(self) -> tuple | None:
        """The oldest message waiting for the loop (with ``loop=False``: the caller's loop thread, between ticks,
        after :meth:`pump`).

        Returns
        -------
        tuple or None
            (client id, prepared message or None for a departure, arrival [s, time.perf_counter]); None: none waits.
        """
        return None if self._in is None else self._in.take()

    def _failed(self, exc: BaseException) -> None:
        """From :class:`Inbound`: a build failed or the network process ended (not news while stopping)."""
        if self._error is None and not self._stop.is_set():
            self._error = exc

    def answer(self, snap: object) -> None:
        """Hand the pings a published snapshot has seen to the network process (from the loop thread; never blocks).

        Parameters
        ----------
        snap : Snapshot
            Its ``pings`` get their pongs.
        """
        if snap.pings:
            self._post(("pongs", list(snap.pings), snap.t, snap.tick, time.perf_counter()))

    def post_acks(self, acks: tuple, t: float) -> None:
        """Hand the scene acknowledgements of a tick to the network process (the core's ``on_ack``, from the loop
        thread; never blocks).

        Parameters
        ----------
        acks : tuple
            :attr:`Snapshot.acks`.
        t : float
            The loop's clock at the swap [s].
        """
        from origami_haptics.bridge.snapshot import ack_message

        self._post(("acks", [(a[0], ack_message(a, t)) for a in acks]))

    def _post(self, item: tuple) -> None:
        """From the loop thread: write a small frame straight into the pipe if it fits now and no other thread is
        writing (no wake-up of the sender, which would wait for the GIL until the tick ends); else queue it for the
        sender. Never blocks."""
        if self._tx is not None and self._wlock.acquire(blocking=False):
            try:
                if try_write(self._tx, frame(item)):
                    return
            except OSError:
                return  # the network process has gone: the pump sees its pipe closed
            finally:
                self._wlock.release()
        self._out.put(item)

    def stop(self) -> None:
        """Stop the loop at zero current (:meth:`BridgeCore.close`), then the network process and the threads."""
        self._stop.set()
        paced = self._paced
        if paced is not None:
            paced.stop("bridge stopped")
        loop_t = [t for t in self._threads if t.name == "ohd-bridge-haptic-loop"]
        for t in loop_t:
            if t.is_alive() and t is not threading.current_thread():
                t.join(5.0)
        self.core.close()
        if self._alive():
            try:
                self._counts = collections.Counter(self._query("counts?", timeout=2.0))
            except OrigamiHapticsError:
                pass
        self._out.put(("stop",))
        self._out.put(None)
        if self._proc is not None:
            try:
                self._proc.wait(5.0)
            except subprocess.TimeoutExpired:
                pass
        self._kill()
        if self._switch is not None:
            sys.setswitchinterval(self._switch)
            self._switch = None

    def _alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def _kill(self) -> None:
        """End the network process (if it has not ended), then the threads, then close this side's pipes."""
        if self._alive():
            self._proc.terminate()
            try:
                self._proc.wait(5.0)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait(5.0)
        self._out.put(None)
        if self._in is not None:
            self._in.close()
        for t in self._threads:
            if t.is_alive() and t is not threading.current_thread():
                t.join(5.0)
        with self._wlock:
            for fd in (self._rx, self._tx):
                if fd is not None:
                    os.close(fd)
            self._rx = self._tx = None

    def __enter__(self) -> "BridgeServer":
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def request_stop(self) -> None:
        """Ask :meth:`serve_forever` to return (safe from a signal handler); the caller then calls :meth:`stop`."""
        self._stop.set()

    def serve_forever(self) -> None:
        """Run until interrupted (Ctrl-C), :meth:`stop`, or the loop or the network process fails.

        Raises
        ------
        OrigamiHapticsError
            The loop or the network process failed (the force has been brought to zero).
        """
        try:
            while not self._stop.wait(0.5):
                if self._error is not None:
                    raise OrigamiHapticsError(f"the bridge stopped: {self._error}")
        except KeyboardInterrupt:
            pass

    # ------------------------------------------------------------------------------------------- queries

    @property
    def counts(self) -> collections.Counter:
        """Refused messages by error code, all connections (asked of the network process; after :meth:`stop`,
        its last answer)."""
        if self._alive() and not self._stop.is_set():
            self._counts = collections.Counter(self._query("counts?"))
        return self._counts

    def trace(self, on: bool) -> list:
        """Time every ping through the server (benchmarks/bridge.py).

        Parameters
        ----------
        on : bool
            Keep timing after this call.

        Returns
        -------
        list
            Rows (ping id, received, seen by the loop, pong task started, pong written) [s, time.perf_counter]
            since the last call.
        """
        return self._query("trace?", on)

    def _query(self, kind: str, *args: object, timeout: float = _QUERY_TIMEOUT) -> object:
        if self._in is None:
            raise OrigamiHapticsError("the bridge is not started")
        rid = next(self._rids)
        self._out.put((kind, rid, *args))
        return self._in.answer(rid, timeout)  # read here if no loop is reading (a run that ended)

    # ------------------------------------------------------------------------------------------- the threads

    def _send(self) -> None:
        """Sender thread: the queue to the pipe (a blocking write here holds up no other thread); a state request
        is answered from the latest snapshot here (building a state takes ~60 µs: not the loop's time)."""
        core = self.core
        while True:
            item = self._out.get()
            if item is None:
                return
            if item[0] == "want":
                snap = core.snapshot
                item = ("state", item[1], None if snap is None else core.state_message(snap, 0, {}))
            data = frame(item)
            tx = self._tx
            if tx is None:
                return
            try:
                if len(data) <= ATOMIC:
                    # one atomic write (all or nothing, retried while the pipe is full): it cannot interleave with
                    # the loop's pongs, so no lock; a lock held here while this thread waits for the GIL (a loop
                    # that spins holds it for seconds) would hold every pong back
                    write_all(tx, data, stop=self._stop)
                else:
                    with self._wlock:  # a large frame goes in parts: the loop's pongs wait in the queue meanwhile
                        write_all(tx, data, stop=self._stop)
            except OSError:
                return

    def _lsl_feed(self) -> None:
        period = 1.0 / self.lsl_rate
        last = -1
        while not self._stop.wait(period):
            snap = self.core.snapshot
            if snap is not None and snap.tick != last:
                last = snap.tick
                self.lsl.push(snap)

    def _run_loop(self) -> None:
        try:
            if self.loop_setup is not None:
                self.loop_report = self.loop_setup()
        except BaseException as exc:  # noqa: BLE001 - reported by start(); no loop runs, at zero current
            self._error = exc
            self.core.close()
            return
        finally:
            self._loop_started.set()
        core = self.core

        def step(t: float, late: float) -> None:
            core.tick(t, late=late)

        # the pipe is read under the short switch interval (a thread that takes the GIL during the read's system
        # call is forced out within 0.1 ms), the step under the long one (no thread forces the loop out mid-tick;
        # they wait at most one tick, ~0.2 ms, since the loop releases the GIL when it sleeps again)
        loop = PacedLoop(core.rate, step, hooks=(_Inbound(self),), spin=self.spin, switch_wait=_WAKE_SWITCH,
                         switch_tick=_TICK_SWITCH, meter=core.stats, gc_off=False)  # it runs without end while
        # the builder makes a pipeline (reference cycles) per scene: collection stays on, as it always was here
        self._paced = loop
        try:
            if self._stop.is_set():
                return
            loop.run()
        except BaseException as exc:  # noqa: BLE001 - any failure of the loop ends at zero current
            self._error = exc
            core.fault(f"bridge loop error: {type(exc).__name__}: {exc}")
        finally:
            core.close()


class _Inbound:
    """The bridge's hook on the one paced loop (:mod:`control.loop`), in the loop thread.

    ``before``: read what the network process has sent, without blocking (one ``read``; a system call, so the GIL
    is released and a thread that takes it is forced out within the short wait interval), apply at most
    ``inbox_per_tick`` messages, and answer the pings among them before the step (a pong says the loop has everything
    sent before it; written straight into the pipe when it fits). ``after``: let the sender build the states asked
    for while the loop sleeps.
    """

    name = "bridge inbound"
    budget = 100e-6  # s: a pump, a few checked messages and a pong

    def __init__(self, server: "BridgeServer") -> None:
        self.server, self.core, self.inbound = server, server.core, server._in
        self.most = server.inbox_per_tick
        self.t0: float | None = None  # the loop's start on time.perf_counter (arrivals are put on the loop's clock)

    def before(self, t: float) -> None:
        core, inbound = self.core, self.inbound
        if self.t0 is None:
            self.t0 = time.perf_counter() - t
        inbound.pump()
        for _ in range(self.most):
            item = inbound.take()
            if item is None:
                break
            core.apply(item[0], item[1], item[2] - self.t0)
        pings = core.take_pings()
        if pings:  # answered before the step: the loop has what came before them (BridgeCore.take_pings)
            self.server._post(("pongs", pings, time.perf_counter() - self.t0, core.ticks + 1, time.perf_counter()))

    def after(self, t: float) -> None:
        self.inbound.release_wants()  # the sender builds the states asked for while the loop sleeps
