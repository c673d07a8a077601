"""What comes from the bridge's network process on its way to the haptic loop (used by
:class:`~origami_haptics.bridge.server.BridgeServer`): read without blocking at the start of a tick, checked against
the scene, built off the loop when heavy, queued in order.

* :meth:`Inbound.pump` (the loop thread, or a query waiting for its answer when no loop runs) reads whatever the
  pipe holds (one ``read`` call, never waiting) and dispatches it: a checked message is prepared at once
  (:meth:`BridgeCore.prepare`, microseconds) and queued for :meth:`Inbound.take`; a scene or a mode switch (each
  builds a pipeline: milliseconds, an overrun in the loop) goes to the **builder thread**, and while one is pending
  every message behind it goes the same way, so that each is checked against the scene before it, in order;
* state requests wait for :meth:`Inbound.release_wants` (the loop calls it after its step, so that the sender
  thread wakes to build the state while the loop sleeps, not mid-tick); refusals go to the sender's queue; answers to the server's queries (counts, trace) are kept
  for :meth:`Inbound.answer`;
* the pipe read as closed (the network process ended) counts as the controlling application leaving: the force
  fades to zero at once.
"""

from __future__ import annotations

import collections
import queue
import threading
import time

from origami_haptics.bridge.pipe import FrameReader
from origami_haptics.bridge.schema import Hello, ModeMsg, SceneMsg
from origami_haptics.errors import BridgeProtocolError, OrigamiHapticsError

__all__ = ["Inbound"]

# prepared by the builder thread (they build pipelines or set worlds: milliseconds); a hello starts a session, which
# in a run sets the run's own world back
_HEAVY = (SceneMsg, ModeMsg, Hello)


class Inbound:
    """The loop's side of the pipe from the network process (see the module docstring).

    Parameters
    ----------
    core : BridgeCore
        Prepares the messages (:meth:`BridgeCore.prepare`).
    reader : FrameReader
        On the pipe's non-blocking read end.
    out : queue.SimpleQueue
        The sender thread's queue (state requests, refusals).
    most : int
        Most frames dispatched by one :meth:`pump`.
    on_error : callable
        ``on_error(exc)``: something failed here (a build, the pipe); the server reports it.
    """

    def __init__(self, core: object, reader: FrameReader, out: queue.SimpleQueue, most: int,
                 on_error: object) -> None:
        self.core, self.reader, self.out, self.most, self.on_error = core, reader, out, int(most), on_error
        self.closed = False
        self.lock = threading.Lock()  # one reader of the pipe at a time (the loop, or a query with no loop)
        self._inbox: collections.deque = collections.deque()
        self._backlog: collections.deque = collections.deque()  # frames read but not yet dispatched
        self._build_q: queue.SimpleQueue = queue.SimpleQueue()
        self._routed = 0  # messages handed to the builder (written by whoever pumps, under the lock) ...
        self._built = 0   # ... and done by it (written by the builder only): equal, nothing is pending
        self._controller: int | None = None  # the controlling client, as the network process last said
        self._answers: dict = {}
        self._answered = threading.Condition()
        self._wants: list = []  # state requests held until the loop's step is done
        self.builder = threading.Thread(target=self._build, name="ohd-bridge-builder", daemon=True)

    def pump(self) -> None:
        """Read and dispatch what has come, without blocking (see the module docstring)."""
        if self.closed or not self.lock.acquire(blocking=False):
            return
        self.release_wants()  # any a caller's loop did not release after its step (ohd run's tick hook)
        backlog = self._backlog
        try:
            try:
                if len(backlog) < self.most:
                    backlog.extend(self.reader.read())  # one read() syscall: whatever has come, never waiting
            except (EOFError, OSError):
                if not backlog:
                    raise
            for _ in range(min(len(backlog), self.most)):
                self._dispatch(backlog.popleft())
        except (EOFError, OSError):
            self._lost(None)
        except Exception as exc:  # noqa: BLE001 - a failure here must not pass silently
            self._lost(exc)
        finally:
            self.lock.release()

    def release_wants(self) -> None:
        """Hand the state requests read so far to the sender thread (the loop thread, after its step)."""
        wants = self._wants
        while wants:
            self.out.put(wants.pop(0))

    def take(self) -> tuple | None:
        """The oldest prepared message.

        Returns
        -------
        tuple or None
            (client id, prepared message or None for a departure, arrival [s, time.perf_counter]); None: none waits.
        """
        try:
            return self._inbox.popleft()
        except IndexError:
            return None

    def answer(self, rid: int, timeout: float) -> object:
        """Wait for the answer to a query (pumping meanwhile: no loop may be reading).

        Parameters
        ----------
        rid : int
            The query's id.
        timeout : float
            [s]

        Returns
        -------
        object
            The answer.

        Raises
        ------
        OrigamiHapticsError
            None in time, or the pipe is closed.
        """
        end = time.monotonic() + timeout
        while True:
            self.pump()
            with self._answered:
                if self._answered.wait_for(lambda: rid in self._answers, 0.01):
                    return self._answers.pop(rid)
            if time.monotonic() > end or self.closed:
                raise OrigamiHapticsError(f"the bridge's network process did not answer within {timeout:g} s")

    def close(self) -> None:
        """Stop the builder (after what it has) and stop reading."""
        self._build_q.put(None)
        with self.lock:
            self.closed = True

    def _dispatch(self, item: tuple) -> None:
        kind = item[0]
        if kind == "msg" or kind == "bye":
            if kind == "msg" and isinstance(item[2], Hello):
                self._controller = item[1]
            elif kind == "bye" and self._controller == item[1]:
                self._controller = None
            self._route(item, kind == "msg" and isinstance(item[2], _HEAVY))
        elif kind == "want":
            self._wants.append(item)
        elif kind in ("counts", "trace"):
            with self._answered:
                self._answers[item[1]] = item[2]
                self._answered.notify_all()

    def _route(self, item: tuple, heavy: bool) -> None:
        if heavy or self._routed != self._built:
            self._routed += 1  # heavy, or behind a heavy one: the builder keeps the order
            self._build_q.put(item)
        else:
            self._prepare(item)

    def _prepare(self, item: tuple) -> None:
        """Check a message against the scene and build what it needs, then queue it (a departure as None)."""
        if item[0] == "bye":
            self._inbox.append((item[1], None, item[2]))
            return
        _, cid, msg, t_arr = item
        try:
            prepared = self.core.prepare(msg)
        except BridgeProtocolError as exc:
            self.out.put(("error", cid, exc.code, str(exc)))
            return
        self._inbox.append((cid, prepared, t_arr))

    def _build(self) -> None:
        """Builder thread: the heavy messages, and those queued behind them, in order."""
        while True:
            item = self._build_q.get()
            if item is None:
                return
            try:
                self._prepare(item)
            except Exception as exc:  # noqa: BLE001 - a bug in a build must not pass silently, nor stall the rest
                self.on_error(exc)
            finally:
                self._built += 1

    def _lost(self, exc: BaseException | None) -> None:
        """The pipe reads as closed (or failed): no application reaches the device any more."""
        self.closed = True
        self.on_error(exc if exc is not None else OrigamiHapticsError("the bridge's network process ended"))
        if self._controller is not None:  # as a disconnect: the force fades to zero at once
            item = ("bye", self._controller, time.perf_counter())
            self._controller = None
            self._route(item, False)
