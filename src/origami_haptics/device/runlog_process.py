"""A run log written by a process of its own, fed through shared memory: no log work ever holds the loop's GIL.

Under SCHED_FIFO a writer *thread* in the loop's process is a priority inversion: while it holds the GIL (building
a Parquet table takes milliseconds) the loop waits for it, and when the writer is itself preempted by other work the
loop waits longer still (measured: 6.7 ms gaps every few seconds with the thread writer, see benchmarks/realtime.py).
:class:`ProcessRunLogger` has the interface of :class:`runlog.RunLogger`; the loop writes each record into a ring of
rows in shared memory and advances a counter (no lock, no system call, no allocation); a child process on the normal
scheduler copies out what is new every ``flush_interval`` and writes the same ``part-NNNNNN.parquet`` files
(temporaries dot-named). A writer failure (disk full, folder deleted) is reported through the shared header:
:attr:`ProcessRunLogger.error` is then the message, and the loop stops safely on it.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from multiprocessing import shared_memory
from pathlib import Path

import numpy as np

from origami_haptics.device.runlog import LogError, prepare_log_folder

__all__ = ["ProcessRunLogger"]

# header (int64): records in, records out (written), status (0 running, 1 failed, 2 stop asked, 3 stopped), length
# of the error message; then the message (1 KiB), then the ring
_IN, _OUT, _STATUS, _MSGLEN = range(4)
_HDR, _MSG = 4 * 8, 1024


def _write_part(folder: Path, columns: list[str], a: np.ndarray, part: int) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({c: a[:, k] for k, c in enumerate(columns)})
    final = folder / f"part-{part:06d}.parquet"
    tmp = folder / f".part-{part:06d}.parquet.tmp"  # a leading dot: pyarrow's dataset reader skips it
    pq.write_table(table, tmp)
    os.replace(tmp, final)


def _writer(name: str, folder: str, columns: list[str], capacity: int, flush_interval: float, parent: int) -> None:
    """The child: normal scheduler, any CPU; flush what is new, until asked to stop or the parent is gone."""
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        os.sched_setaffinity(0, range(os.cpu_count() or 1))
    except (OSError, AttributeError):
        pass
    shm = shared_memory.SharedMemory(name=name)
    try:
        hdr = np.ndarray((4,), dtype=np.int64, buffer=shm.buf[:_HDR])
        ring = np.ndarray((capacity, len(columns)), dtype=np.float64, buffer=shm.buf[_HDR + _MSG:])
        part = 0
        while True:
            stopping = hdr[_STATUS] == 2 or os.getppid() != parent
            lo, hi = int(hdr[_OUT]), int(hdr[_IN])
            if hi > lo:
                i, j = lo % capacity, hi % capacity
                a = ring[i:j].copy() if i < j else np.concatenate([ring[i:], ring[:j]])
                part += 1
                try:
                    _write_part(Path(folder), columns, a, part)
                except Exception as exc:  # noqa: BLE001 - reported to the loop through the header
                    msg = f"{type(exc).__name__}: {exc}".encode()[:_MSG]
                    shm.buf[_HDR:_HDR + len(msg)] = msg
                    hdr[_MSGLEN] = len(msg)
                    hdr[_STATUS] = 1
                    return
                hdr[_OUT] = hi
            if stopping:
                hdr[_STATUS] = 3
                return
            time.sleep(flush_interval)
    finally:
        del hdr, ring
        shm.close()


class ProcessRunLogger:
    """:class:`runlog.RunLogger`'s interface, with the writer in a child process (see the module docstring).

    Parameters
    ----------
    folder : path
    columns : sequence of str
    flush_interval : float [s]
    capacity : int
        Ring length [records]; beyond it records are dropped and counted (never blocks).
    """

    def __init__(self, folder: str | Path, columns: list[str], *, flush_interval: float = 0.2,
                 capacity: int = 200_000) -> None:
        self.folder = prepare_log_folder(folder, columns)
        self.columns = list(columns)
        self.capacity = int(capacity)
        self.dropped = 0
        n = len(self.columns)
        self._shm = shared_memory.SharedMemory(create=True, size=_HDR + _MSG + 8 * self.capacity * n)
        self._hdr = np.ndarray((4,), dtype=np.int64, buffer=self._shm.buf[:_HDR])
        self._hdr[:] = 0
        self._ring = np.ndarray((self.capacity, n), dtype=np.float64, buffer=self._shm.buf[_HDR + _MSG:])
        self._n_in = 0
        ctx = mp.get_context("spawn")  # a clean interpreter: no fork of the loop's threads or locks
        self._proc = ctx.Process(target=_writer, name="ohd-log-writer", daemon=True,
                                 args=(self._shm.name, str(self.folder), self.columns, self.capacity,
                                       float(flush_interval), os.getpid()))
        self._proc.start()
        self._closed = False

    def log(self, row: tuple | list | np.ndarray) -> None:
        """Queue one record (never blocks: beyond ``capacity`` waiting records it is dropped and counted).

        Parameters
        ----------
        row : sequence of float
            One value per column, in the columns' units (SI: ``t_s`` [s] first).
        """
        k = self._n_in
        if k - self._hdr[_OUT] >= self.capacity:
            self.dropped += 1
            return
        self._ring[k % self.capacity] = row
        self._n_in = k + 1
        self._hdr[_IN] = k + 1

    @property
    def error(self) -> str | None:
        """None, or what made the writer fail (the loop stops on it)."""
        if self._hdr[_STATUS] == 1:
            return bytes(self._shm.buf[_HDR:_HDR + int(self._hdr[_MSGLEN])]).decode(errors="replace")
        if not self._closed and not self._proc.is_alive() and self._hdr[_STATUS] != 3:
            return f"the log writer process ended unexpectedly (exit code {self._proc.exitcode})"
        return None

    @property
    def written(self) -> int:
        """Records written to parts so far."""
        return self._written if self._closed else int(self._hdr[_OUT])

    def close(self) -> None:
        """Write what is queued, stop the writer; raises :class:`LogError` with what the writer met, if anything."""
        if self._closed:
            return
        if self._hdr[_STATUS] == 0:
            self._hdr[_STATUS] = 2
        self._proc.join(timeout=60)
        err = self.error
        self._written = int(self._hdr[_OUT])
        self._closed = True
        if self._proc.is_alive():
            self._proc.kill()
            err = err or "the log writer did not finish within 60 s"
        del self._hdr, self._ring
        self._shm.close()
        self._shm.unlink()
        if err is not None:
            raise LogError(f"writing the log in {self.folder} failed: {err}")

    def __enter__(self) -> "ProcessRunLogger":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
