"""The framing of the two pipes between the bridge's loop process and its network process: one pickled tuple a frame,
after its length (4 bytes, big-endian), on non-blocking file descriptors.

Why not :class:`multiprocessing.connection.Connection`: its reads and writes block, and the haptic loop must neither
wait for a message (it reads whatever has come at the start of a tick, :class:`FrameReader`) nor for a write (it
writes a pong only if the whole frame fits in the pipe at once, :func:`try_write`; else the sender thread writes it).
A write of at most ``PIPE_BUF`` bytes (4096 on Linux) to a pipe is atomic, all or nothing: two threads of a process
writing such frames never interleave their bytes. Pickle is safe here: both ends are this program, and the network
process pickles only checked messages (:mod:`messages`), never an application's bytes.
"""

from __future__ import annotations

import os
import pickle
import select
import struct
import subprocess
import sys
import time

from origami_haptics.errors import OrigamiHapticsError

__all__ = ["frame", "FrameReader", "AsyncWriter", "spawn", "try_write", "write_all", "ATOMIC", "MAX_FRAME"]

_HEAD = struct.Struct("!I")
#: Largest frame written with one atomic write (POSIX PIPE_BUF; Linux: 4096 bytes).
ATOMIC = getattr(select, "PIPE_BUF", 512)
#: Largest frame either end accepts [bytes] (a scene of the largest allowed size pickles to a few MiB).
MAX_FRAME = 64 << 20


def frame(obj: object) -> bytes:
    """One frame: the pickled object after its length.

    Parameters
    ----------
    obj : object
        A tuple of plain data and checked messages.

    Returns
    -------
    bytes
    """
    body = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    return _HEAD.pack(len(body)) + body


def try_write(fd: int, data: bytes) -> bool:
    """Write a whole frame at once, or nothing, without blocking (frames up to :data:`ATOMIC` bytes).

    Parameters
    ----------
    fd : int
        A non-blocking pipe's write end.
    data : bytes
        One frame.

    Returns
    -------
    bool
        True: written whole. False: too large to write atomically, or the pipe has no room now.

    Raises
    ------
    OSError
        The other end is closed (``BrokenPipeError``) or the descriptor is bad.
    """
    if len(data) > ATOMIC:
        return False
    try:
        os.write(fd, data)  # all or nothing: a non-blocking pipe write of <= PIPE_BUF bytes
    except BlockingIOError:
        return False
    return True


def write_all(fd: int, data: bytes, timeout: float = 0.1, stop: object = None) -> None:
    """Write all of ``data`` to a non-blocking pipe, waiting for room (a thread that may block: the sender's).

    Parameters
    ----------
    fd : int
        A non-blocking pipe's write end.
    data : bytes
        One or more frames.
    timeout : float
        How long one wait for room lasts before ``stop`` is checked again [s].
    stop : threading.Event, optional
        Set: give up (the rest is dropped).

    Raises
    ------
    OSError
        The other end is closed (``BrokenPipeError``).
    """
    view = memoryview(data)
    while view:
        try:
            n = os.write(fd, view)
        except BlockingIOError:
            n = 0
        view = view[n:]
        if view:
            if stop is not None and stop.is_set():
                return
            select.select([], [fd], [], timeout)


class FrameReader:
    """Read whatever frames have arrived on a non-blocking pipe, never waiting for more.

    Parameters
    ----------
    fd : int
        A non-blocking pipe's read end.
    chunk : int
        Most bytes read by one :meth:`read` [bytes] (bounds the work of one call).
    """

    def __init__(self, fd: int, chunk: int = 1 << 16) -> None:
        self.fd = fd
        self.chunk = int(chunk)
        self._buf = bytearray()
        self.closed = False

    def read(self) -> list:
        """The frames completed by what the pipe holds now (none if nothing came).

        Returns
        -------
        list
            The unpickled objects, oldest first.

        Raises
        ------
        EOFError
            The write end is closed and every whole frame has been returned.
        OrigamiHapticsError
            A frame's length is over :data:`MAX_FRAME` (not this program's framing).
        """
        if not self.closed:
            try:
                data = os.read(self.fd, self.chunk)
                if not data:
                    self.closed = True
                else:
                    self._buf += data
            except BlockingIOError:
                pass
        out = []
        buf = self._buf
        while len(buf) >= _HEAD.size:
            (n,) = _HEAD.unpack_from(buf)
            if n > MAX_FRAME:
                raise OrigamiHapticsError(f"bridge pipe: a frame of {n} bytes is over the {MAX_FRAME}-byte limit")
            if len(buf) < _HEAD.size + n:
                break
            out.append(pickle.loads(bytes(buf[_HEAD.size:_HEAD.size + n])))
            del buf[:_HEAD.size + n]
        if not out and self.closed:
            raise EOFError("the other end of the bridge pipe is closed")
        return out

    def pending(self) -> bool:
        """Whether bytes of an incomplete frame wait for the rest.

        Returns
        -------
        bool
        """
        return bool(self._buf)


class AsyncWriter:
    """Frames to a non-blocking pipe from an asyncio event loop, never blocking it: written at once while the pipe
    has room, else kept, in order, in a bounded buffer that the event loop writes out as room appears.

    Parameters
    ----------
    fd : int
        A non-blocking pipe's write end.
    loop : asyncio.AbstractEventLoop
        The running event loop (its ``add_writer``).
    cap : int
        Most bytes kept waiting [bytes]; a frame that would go over it is refused (one frame is always taken
        when nothing waits, however large).
    on_closed : callable
        Called once the other end is found closed.
    """

    def __init__(self, fd: int, loop: object, cap: int, on_closed: object) -> None:
        self.fd, self.loop, self.cap, self.on_closed = fd, loop, int(cap), on_closed
        self._buf = bytearray()
        self._watching = False

    def send(self, obj: object) -> bool:
        """Send one object.

        Parameters
        ----------
        obj : object
            A tuple of plain data and checked messages.

        Returns
        -------
        bool
            False: refused (too much waits: the other end is not reading) or the other end is closed.
        """
        data = frame(obj)
        if self._buf:
            if len(self._buf) + len(data) > self.cap:
                return False
            self._buf += data  # behind what waits: the order is kept
            return True
        try:
            n = os.write(self.fd, data)
        except BlockingIOError:
            n = 0
        except OSError:
            self.on_closed()
            return False
        if n < len(data):
            self._buf += data[n:]
            self._watch(True)
        return True

    def _watch(self, on: bool) -> None:
        if on and not self._watching:
            self.loop.add_writer(self.fd, self._writable)
        elif not on and self._watching:
            self.loop.remove_writer(self.fd)
        self._watching = on

    def _writable(self) -> None:
        try:
            n = os.write(self.fd, self._buf)
        except BlockingIOError:
            return
        except OSError:
            self._watch(False)
            self.on_closed()
            return
        del self._buf[:n]
        if not self._buf:
            self._watch(False)

    def drain(self, timeout: float) -> None:
        """Write out what waits, blocking for at most about ``timeout`` (at shutdown, outside the event loop).

        Parameters
        ----------
        timeout : float
            [s]
        """
        self._watch(False)
        stop = _Deadline(timeout)
        try:
            write_all(self.fd, bytes(self._buf), timeout=min(0.05, timeout), stop=stop)
        except OSError:
            pass
        self._buf.clear()


class _Deadline:
    """A stop flag that sets itself after ``seconds`` (for :func:`write_all`)."""

    def __init__(self, seconds: float) -> None:
        self._end = time.monotonic() + seconds

    def is_set(self) -> bool:
        return time.monotonic() > self._end


def spawn(module: str, first: object, timeout: float) -> tuple:
    """Start ``python -m module FD_IN FD_OUT`` joined to this process by two pipes, send it ``first`` and wait for
    its first frame.

    A fresh interpreter, not :mod:`multiprocessing`: its fork is unsafe in a process with threads (and one that may
    hold a device), and its spawn imports the caller's main script again (a script without a main guard would start
    a second server). The child inherits only its two ends; this process keeps only its own, so that either one
    ending reads as a closed pipe on the other side.

    Parameters
    ----------
    module : str
        The child's module (it reads its first frame from ``FD_IN`` and answers on ``FD_OUT``).
    first : object
        The first frame to send (a configuration: never on the command line, which every user can read).
    timeout : float
        How long to wait for the child's first frame [s].

    Returns
    -------
    proc : subprocess.Popen
    to_child, from_child : int
        This side's non-blocking file descriptors.
    reader : FrameReader
        On ``from_child``.
    answer : tuple or None
        The child's first frame; ``("failed", why)`` if it ended first; None if it did not answer in time.

    Raises
    ------
    OrigamiHapticsError
        Not a POSIX system.
    """
    from pathlib import Path

    import origami_haptics

    if os.name != "posix":
        raise OrigamiHapticsError("the bridge server needs a POSIX system (Linux, macOS: non-blocking pipes handed to "
                                  "a child process); run it there and let the application connect over the network "
                                  "(--listen with a token)")
    child_in, to_child = os.pipe()
    from_child, child_out = os.pipe()
    env = dict(os.environ)
    here = str(Path(origami_haptics.__file__).resolve().parents[1])  # the package wherever this one came from
    env["PYTHONPATH"] = os.pathsep.join([here, *filter(None, [env.get("PYTHONPATH")])])
    try:
        proc = subprocess.Popen([sys.executable, "-m", module, str(child_in), str(child_out)],
                                pass_fds=(child_in, child_out), stdin=subprocess.DEVNULL, env=env)
    except BaseException:
        for fd in (to_child, from_child):
            os.close(fd)
        raise
    finally:
        os.close(child_in)
        os.close(child_out)
    os.set_blocking(to_child, False)
    os.set_blocking(from_child, False)
    reader = FrameReader(from_child)
    answer = None
    end = time.monotonic() + timeout
    try:
        write_all(to_child, frame(first))
        while answer is None and time.monotonic() < end:
            select.select([from_child], [], [], 0.1)
            got = reader.read()
            answer = got[0] if got else None
    except (EOFError, OSError) as exc:
        answer = ("failed", f"the process ended while starting ({exc or type(exc).__name__})")
    return proc, to_child, from_child, reader, answer
