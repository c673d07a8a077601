"""Time-stamped, crash-safe run logs in Parquet, written off the real-time thread.

The loop hands each record to a bounded queue (``put_nowait``: never blocks; when the writer falls behind, records
are counted as dropped rather than stalling the loop). A writer thread collects them and every ``flush_interval``
seconds writes one complete Parquet file ``part-NNNNNN.parquet`` into the log folder (written under a temporary
name, then renamed, so a file is either whole or absent). A run killed at any moment therefore leaves every part
written so far readable — at most ``flush_interval`` seconds (0.2 s by default) plus what was in the queue are lost.
Open a log with ``pandas.read_parquet(folder)`` or :func:`read_log`.
"""

from __future__ import annotations

import os
import queue
import threading
import time
from pathlib import Path

import numpy as np

__all__ = ["RunLogger", "read_log", "LogError"]


class LogError(OSError):
    """The log folder cannot be created or written."""


class RunLogger:
    """Log rows of floats with named columns; the first column should be the time stamp [s].

    Parameters
    ----------
    folder : path
        Created if needed; must be writable (checked at once, before any run starts).
    columns : sequence of str
    flush_interval : float
        Seconds between part files.
    capacity : int
        Queue length (records) before records are dropped.
    """

    def __init__(self, folder: str | Path, columns: list[str], *, flush_interval: float = 0.2, capacity: int = 200_000) -> None:
        import pyarrow  # noqa: F401 - fail here, not in the writer thread, if it is missing

        self.folder = Path(folder)
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            probe = self.folder / ".write-test"
            probe.write_bytes(b"")
            probe.unlink()
        except OSError as exc:
            raise LogError(f"log folder {self.folder} cannot be written: {exc.strerror or exc}") from None
        if not columns:
            raise ValueError("a log needs at least one column")
        self.columns = list(columns)
        self.flush_interval = flush_interval
        self._q: queue.Queue = queue.Queue(maxsize=capacity)
        self.dropped = 0
        self.written = 0
        self._part = 0
        self._stop = threading.Event()
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="ohd-log-writer", daemon=True)
        self._thread.start()

    def log(self, row: tuple | list | np.ndarray) -> None:
        """Queue one record (called from the real-time loop: never blocks)."""
        try:
            self._q.put_nowait(row)
        except queue.Full:
            self.dropped += 1

    def _flush(self, rows: list) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        if not rows:
            return
        a = np.asarray(rows, dtype=float)
        if a.ndim != 2 or a.shape[1] != len(self.columns):
            raise ValueError(f"log rows must have {len(self.columns)} values, got shape {a.shape}")
        table = pa.table({c: a[:, k] for k, c in enumerate(self.columns)})
        self._part += 1
        final = self.folder / f"part-{self._part:06d}.parquet"
        tmp = final.with_suffix(".tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, final)  # atomic: a part is whole or absent
        self.written += len(rows)

    def _run(self) -> None:
        rows: list = []
        next_flush = time.monotonic() + self.flush_interval
        try:
            while not (self._stop.is_set() and self._q.empty()):
                try:
                    rows.append(self._q.get(timeout=0.02))
                except queue.Empty:
                    pass
                if time.monotonic() >= next_flush:
                    self._flush(rows)
                    rows = []
                    next_flush = time.monotonic() + self.flush_interval
            self._flush(rows)
        except BaseException as exc:  # noqa: BLE001 - reported by close()
            self.error = exc

    def close(self) -> None:
        """Write what is queued and stop the writer; raises what the writer met, if anything."""
        self._stop.set()
        self._thread.join()
        if self.error is not None:
            raise LogError(f"writing the log in {self.folder} failed: {self.error}") from self.error

    def __enter__(self) -> "RunLogger":
        return self

    def __exit__(self, *exc) -> None:  # noqa: ANN002
        self.close()


def read_log(folder: str | Path):  # noqa: ANN201 - pyarrow.Table
    """All complete parts of a log, in order, as one pyarrow Table (``.to_pandas()`` for a DataFrame)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = sorted(Path(folder).glob("part-*.parquet"))
    if not parts:
        raise LogError(f"no log parts in {folder}")
    return pa.concat_tables([pq.read_table(p) for p in parts])
