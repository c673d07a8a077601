"""The bounded channel between the haptic loop and the view: one shared-memory slot per direction, newest wins.

The haptic loop must never wait for the view. So the view does not run in the loop's thread, nor in its process
(a Python thread would share the GIL with the loop, and the GIL's 5 ms switch interval alone is ten 1900 Hz
periods): it runs in a child process, and the two sides share two small blocks of memory.

- :class:`FrameChannel` (loop → view): :meth:`FrameChannel.offer` is called every tick and costs one clock read
  unless a frame is due (30–60 Hz); a due frame is packed into a fixed-size float64 vector and written under a
  sequence lock. The slot holds one frame: a frame the view has not read when the next one is written is dropped
  (the channel's capacity is one, and old frames are the ones that go). The writer never blocks or allocates more
  than the packed vector; the reader retries on a torn read.
- :class:`InputChannel` (view → loop): the finger target the page asks for, already sanitised by
  :class:`origami_haptics.view.guard.HandleGuard`, with the guard's counters; the loop reads it each tick.

Both work in-process too (``create=True`` and no second process), which the tests use.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field
from multiprocessing import shared_memory

import numpy as np
from origami_haptics.control.loopstats import LoopStats
from origami_haptics.errors import InputError

__all__ = ["SeqSlot", "FrameLayout", "ViewFrame", "LoopStats", "FrameChannel", "InputChannel", "ContactState",
           "FAULT_CHARS"]

FAULT_CHARS = 64  # the fault text travels as up to 64 character codes (the safety rules' names are short)


_NO_FAULT = np.zeros(FAULT_CHARS)
_IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _rows(a: object, n: int, width: int, fill: float | None) -> np.ndarray:
    """``a`` as n rows of ``width`` values, flattened: the rows it has, then ``fill`` (None: the identity
    quaternion). A record of the right shape passes through without a copy."""
    if a is not None:
        a = np.asarray(a)
        if a.size == n * width:
            return a.reshape(-1)
        a = a.reshape(-1, width)[:n]
    blk = np.tile(_IDENTITY, (n, 1)) if fill is None else np.full((n, width), fill)
    if a is not None:
        blk[:a.shape[0]] = a
    return blk.reshape(-1)


class ContactState(enum.IntEnum):
    """Contact of one finger as the pipeline reports it (``TickRecord.contact``)."""

    FREE = 0
    STICK = 1
    SLIP = 2


class SeqSlot:
    """A float64 vector in shared memory written by one writer under a sequence lock (seqlock).

    Parameters
    ----------
    size : int
        Number of payload values.
    name : str or None
        Attach to an existing block of that name (the reader side in another process); None creates one.
    """

    def __init__(self, size: int, name: str | None = None) -> None:
        if not (isinstance(size, int) and size > 0):
            raise InputError(f"slot size must be a positive int, got {size!r}")
        self.size = size
        nbytes = 8 * (size + 1)
        self._owner = name is None
        self._shm = shared_memory.SharedMemory(name=name, create=name is None, size=nbytes)
        self._buf = np.ndarray((size + 1,), dtype=np.float64, buffer=self._shm.buf)
        # the sequence number read as a Python float (a memoryview item): the loop polls it every tick, and a numpy
        # scalar read and compare costs several times more
        self._seq = self._shm.buf.cast("d")
        if self._owner:
            self._buf[:] = 0.0
        self._last_seq = 0.0

    @property
    def name(self) -> str:
        """Name of the shared block (pass it to the other process)."""
        return self._shm.name

    def write(self, values: np.ndarray) -> None:
        """Publish ``values``; never blocks.

        Parameters
        ----------
        values : numpy.ndarray, shape (size,)
            The payload (any unit: the channel does not interpret it).
        """
        seq = self._buf[0]
        self._buf[0] = seq + 1.0  # odd: a write is in progress
        self._buf[1:] = values
        self._buf[0] = seq + 2.0

    def read(self, *, only_new: bool = True, tries: int = 20) -> tuple[int, np.ndarray] | None:
        """The latest values, if any.

        Parameters
        ----------
        only_new : bool
            Return None when nothing was written since the last successful read.
        tries : int
            Reads attempted before giving up on torn reads.

        Returns
        -------
        tuple of (int, numpy.ndarray) or None
            (number of writes so far, copy of the values), or None if nothing (new) was written or every try tore.
        """
        seq = self._seq
        for _ in range(tries):
            s1 = seq[0]
            if s1 % 2.0:
                continue
            if s1 == 0.0 or (only_new and s1 == self._last_seq):
                return None
            data = self._buf[1:].copy()
            if seq[0] == s1:
                self._last_seq = s1
                return int(s1 // 2), data
        return None

    def close(self) -> None:
        """Detach; the creating side also frees the block."""
        self._buf = None  # type: ignore[assignment]  # drop the views before closing the mapping
        if self._seq is not None:
            self._seq.release()
            self._seq = None
        try:
            self._shm.close()
        except BufferError:  # a view of it is still alive: the mapping goes with the process, the name must not wait
            pass
        if self._owner:
            try:
                self._shm.unlink()
            except FileNotFoundError:
                pass


@dataclass(frozen=True)
class ViewFrame:
    """One picture of the loop, as the view draws it. Wrenches ON the finger in the device frame [N, N, N, N·m].

    Attributes
    ----------
    t : float [s] pipeline time
    finger, proxy : (n_fingers, 3) [m] world; NaN where no finger
    finger_quat : (n_fingers, 4) finger orientation (qw, qx, qy, qz) in the world
    contact : (n_fingers,) int, :class:`ContactState` values (shear)
    torsion_slip : (n_fingers,) bool — the finger's torsional proxy slips (twist past the torsional friction bound)
    finger_wrench : (n_fingers, 6) wrench ON each finger, world frame: force [N], torque [N·m] (zeros: not seen)
    wrench_desired, wrench_command, wrench_achieved : (4,)
    pose_target, pose_measured : (4,) [m, m, m, rad] tactor pose in the device base frame
    currents : (4,) [A]
    bodies : (n_bodies, 7) dynamic body poses (x, y, z, qw, qx, qy, qz)
    fault : str or None
    stats : LoopStats
    seq : int — frames written into the channel so far (gaps in it are frames the view dropped)
    """

    t: float
    finger: np.ndarray
    finger_quat: np.ndarray
    proxy: np.ndarray
    contact: np.ndarray
    wrench_desired: np.ndarray
    wrench_command: np.ndarray
    wrench_achieved: np.ndarray
    pose_target: np.ndarray
    pose_measured: np.ndarray
    currents: np.ndarray
    bodies: np.ndarray
    fault: str | None = None
    stats: LoopStats = field(default_factory=LoopStats)
    seq: int = 0
    torsion_slip: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    finger_wrench: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))


@dataclass(frozen=True)
class FrameLayout:
    """Where each field of a :class:`ViewFrame` sits in the packed vector (sizes fixed by the scene).

    Attributes
    ----------
    n_fingers : int
        Fingers in a frame (0-16).
    n_bodies : int
        Dynamic bodies in a frame (0-16).
    """

    n_fingers: int
    n_bodies: int

    def __post_init__(self) -> None:
        for k in ("n_fingers", "n_bodies"):
            v = getattr(self, k)
            if not (isinstance(v, int) and 0 <= v <= 16):
                raise InputError(f"{k} must be an int in [0, 16], got {v!r}")

    @property
    def size(self) -> int:
        """Length of the packed vector."""
        return 1 + 6 * 4 + 18 * self.n_fingers + 7 * self.n_bodies + 5 + FAULT_CHARS

    def pack(self, record: object, finger_quat: np.ndarray | None, stats: LoopStats, out: np.ndarray) -> np.ndarray:
        """Pack a TickRecord-like object (attributes of :class:`ViewFrame`; ``finger_quat`` given apart because
        the pipeline's record carries finger centres only) into ``out``.

        Parameters
        ----------
        record : TickRecord or similar
            ``t`` [s], wrenches [N, N, N, N·m], poses [m, m, m, rad], currents [A], finger and proxy centres [m],
            contact states, body poses (x, y, z [m], quaternion), fault; ``torsion_slip`` and ``finger_wrench``
            (world frame [N, N·m]) when it has them (a record without them packs no slip and zero wrench).
        finger_quat : numpy.ndarray, shape (n, 4), or None
            Finger orientations (qw, qx, qy, qz), dimensionless; None: identity.
        stats : LoopStats
        out : numpy.ndarray, shape (size,)
            Receives the packed frame.

        Returns
        -------
        numpy.ndarray, shape (size,)
            ``out``.
        """
        nf, nb = self.n_fingers, self.n_bodies
        fault = record.fault
        codes = _NO_FAULT
        if fault:
            raw = str(fault).encode("utf-8", "replace")[:FAULT_CHARS]
            codes = np.zeros(FAULT_CHARS)
            codes[:len(raw)] = np.frombuffer(raw, dtype=np.uint8)
        # one concatenate into ``out``: this runs in the haptic loop's thread, where each small numpy call costs
        # about a microsecond (a field-by-field copy took ~40 µs on the loaded 2-core machine)
        np.concatenate((
            (record.t,), record.wrench_desired, record.wrench_command, record.wrench_achieved, record.pose_target,
            record.pose_measured, record.currents,
            # the pipeline's record grows its finger rows as fingers are first seen: rows it lacks are NaN / zero
            _rows(record.finger, nf, 3, np.nan), _rows(record.proxy, nf, 3, np.nan),
            _rows(finger_quat, nf, 4, None), _rows(record.contact, nf, 1, 0.0),
            # records of older pipelines (and the replayed logs) have no torsional state: none slips, no wrench
            _rows(getattr(record, "torsion_slip", None), nf, 1, 0.0),
            _rows(getattr(record, "finger_wrench", None), nf, 6, 0.0),
            _rows(record.bodies, nb, 7, np.nan), stats.as_array(), codes), out=out, casting="unsafe")
        return out

    def unpack(self, vec: np.ndarray, seq: int = 0) -> ViewFrame:
        """The :class:`ViewFrame` packed in ``vec``.

        Parameters
        ----------
        vec : numpy.ndarray, shape (size,)
            A vector written by :meth:`pack`.
        seq : int
            Sequence number to put in the frame.

        Returns
        -------
        ViewFrame
        """
        nf, nb = self.n_fingers, self.n_bodies
        w = [vec[1 + 4 * k:5 + 4 * k].copy() for k in range(6)]
        i = 25
        finger = vec[i:i + 3 * nf].reshape(nf, 3).copy()
        i += 3 * nf
        proxy = vec[i:i + 3 * nf].reshape(nf, 3).copy()
        i += 3 * nf
        quat = vec[i:i + 4 * nf].reshape(nf, 4).copy()
        i += 4 * nf
        contact = vec[i:i + nf].astype(int)
        i += nf
        twist = vec[i:i + nf] != 0.0
        i += nf
        fw = vec[i:i + 6 * nf].reshape(nf, 6).copy()
        i += 6 * nf
        bodies = vec[i:i + 7 * nb].reshape(nb, 7).copy()
        i += 7 * nb
        s = vec[i:i + 5]
        stats = LoopStats.from_array(s)
        i += 5
        codes = vec[i:i + FAULT_CHARS].astype(np.uint8)
        text = bytes(codes[codes > 0]).decode("utf-8", "replace") or None
        return ViewFrame(float(vec[0]), finger, quat, proxy, contact, w[0], w[1], w[2], w[3], w[4], w[5], bodies,
                         text, stats, seq, twist, fw)


class FrameChannel:
    """Loop → view frames at ``rate`` Hz through one :class:`SeqSlot` (see the module docstring).

    Parameters
    ----------
    layout : FrameLayout
    rate : float [Hz] frames per second offered to the view, in [1, 120] (30–60 is the useful range)
    name : str or None — attach to an existing slot (the view's side)
    """

    def __init__(self, layout: FrameLayout, rate: float = 60.0, name: str | None = None) -> None:
        if not (np.isfinite(rate) and 1.0 <= rate <= 120.0):
            raise InputError(f"view frame rate must be in [1, 120] Hz, got {rate!r}")
        self.layout = layout
        self.period = 1.0 / float(rate)
        self.slot = SeqSlot(layout.size, name)
        self._vec = np.zeros(layout.size)
        self._next = 0.0
        self.offered = 0  # ticks offered (loop side)
        self.sent = 0     # frames written (loop side)
        self.received = 0  # frames read (view side)
        self.last_seq = 0

    def due(self, now: float | None = None) -> bool:
        """Whether a frame is due (one clock read): lets a caller build the record only when it will be sent.

        Parameters
        ----------
        now : float, optional
            ``time.perf_counter()`` time [s]; default: read the clock.

        Returns
        -------
        bool
        """
        return (time.perf_counter() if now is None else now) >= self._next

    def offer(self, record: object, finger_quat: np.ndarray | None = None, stats: LoopStats | None = None,
              now: float | None = None) -> bool:
        """Called by the loop every tick; writes a frame only when one is due.

        Parameters
        ----------
        record : TickRecord or similar
            See :meth:`FrameLayout.pack`.
        finger_quat : numpy.ndarray, shape (n, 4), optional
            Finger orientations (qw, qx, qy, qz), dimensionless.
        stats : LoopStats, optional
        now : float, optional
            ``time.perf_counter()`` time [s]; default: read the clock.

        Returns
        -------
        bool
            True if a frame was written.
        """
        self.offered += 1
        now = time.perf_counter() if now is None else now
        if now < self._next:
            return False
        # the next frame is due one period after this one, not after the missed schedule: no bursts after a stall
        self._next = now + self.period
        self.slot.write(self.layout.pack(record, finger_quat, stats or LoopStats(), self._vec))
        self.sent += 1
        return True

    def poll(self) -> ViewFrame | None:
        """The newest frame not read before (view side).

        Returns
        -------
        ViewFrame or None
        """
        got = self.slot.read()
        if got is None:
            return None
        seq, vec = got
        self.received += 1
        self.last_seq = seq
        return self.layout.unpack(vec, seq)

    @property
    def dropped(self) -> int:
        """Frames written that the reader never saw (reader side: from the gaps in the sequence numbers)."""
        return max(0, self.last_seq - self.received)

    def close(self) -> None:
        """Release the shared memory."""
        self.slot.close()


# finger target (x, y, z, qw, qx, qy, qz), grip aperture [m], then the guard's counters
INPUT_FIELDS = ("x", "y", "z", "qw", "qx", "qy", "qz", "grip", "events", "accepted", "nonfinite", "clipped",
                "flooded")


class InputChannel:
    """View → loop: the sanitised finger target and the guard's counters, newest wins (see the module docstring).

    Parameters
    ----------
    name : str or None
        Attach to an existing slot (the other side); None creates one.
    """

    size = len(INPUT_FIELDS)

    def __init__(self, name: str | None = None) -> None:
        self.slot = SeqSlot(self.size, name)
        self.counters = dict.fromkeys(INPUT_FIELDS[8:], 0)

    def publish(self, pose: np.ndarray, grip: float, counters: dict) -> None:
        """Write a target pose and grip with the guard's counters (view side).

        Parameters
        ----------
        pose : numpy.ndarray, shape (7,)
            Finger target x, y, z [m], qw, qx, qy, qz (dimensionless).
        grip : float
            Grip aperture [m].
        counters : dict of str to int
            The guard's counters (``events``, ``accepted``, ``nonfinite``, ``clipped``, ``flooded``).
        """
        v = np.zeros(self.size)
        v[0:7] = pose
        v[7] = grip
        for k, name in enumerate(INPUT_FIELDS[8:]):
            v[8 + k] = counters.get(name, 0)
        self.slot.write(v)

    def latest(self) -> tuple[np.ndarray, float] | None:
        """(pose (7,), grip) if the page sent a new target since the last call (loop side), else None.

        A non-finite value here would mean the guard was bypassed: it is refused again, so nothing the page sends
        reaches the pipeline unchecked.

        Returns
        -------
        tuple of (numpy.ndarray, float) or None
            Pose (7,) (x, y, z [m], quaternion) and grip [m], or None.
        """
        got = self.slot.read()
        if got is None:
            return None
        v = got[1]
        self.counters = {name: int(v[8 + k]) for k, name in enumerate(INPUT_FIELDS[8:])}
        if not np.all(np.isfinite(v[:8])):
            return None
        return v[0:7], float(v[7])

    def close(self) -> None:
        """Release the shared memory."""
        self.slot.close()
