"""Time-stamped, crash-safe run logs in Parquet, written off the real-time thread.

The loop writes each record into a bounded ring of rows (never blocks, takes no lock; when the writer falls
behind, records are counted as dropped rather than stalling the loop). A writer thread copies out what is new every
``flush_interval`` seconds and writes one complete Parquet file ``part-NNNNNN.parquet`` into the log folder (written under a temporary
name, then renamed, so a file is either whole or absent). The temporary carries a leading dot, which pyarrow's dataset reader skips, so
``pandas.read_parquet(folder)`` never trips over a torn one. A run killed at any moment therefore leaves every part
written so far readable — at most ``flush_interval`` seconds (0.2 s by default) plus what was in the queue are lost.
Open a log with ``pandas.read_parquet(folder)`` or :func:`read_log`.
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from origami_haptics.errors import InputError, LogError  # re-exported: every exception class lives in errors

__all__ = ["RunLog", "RunLogger", "read_log", "LogError", "prepare_log_folder", "clear_log_folder", "log_parts"]


def log_parts(folder: str | Path) -> list[Path]:
    """The part files (whole, then temporary) a log folder holds.

    Parameters
    ----------
    folder : str or Path
        The log folder.

    Returns
    -------
    list of Path
        ``part-*.parquet`` then ``.part-*.parquet.tmp``, each sorted; empty if there are none or no folder.
    """
    path = Path(folder)
    return sorted(path.glob("part-*.parquet")) + sorted(path.glob(".part-*.parquet.tmp"))


def clear_log_folder(folder: str | Path) -> int:
    """Delete an earlier log's parts from ``folder`` (and nothing else), so that a new log can be written there.

    Parameters
    ----------
    folder : str or Path
        The log folder; need not exist.

    Returns
    -------
    int
        The number of part files removed.

    Raises
    ------
    LogError
        A part cannot be removed (names it and the reason).
    """
    parts = log_parts(Path(folder))
    for p in parts:
        try:
            p.unlink()
        except FileNotFoundError:
            pass
        except OSError as exc:
            raise LogError(f"cannot remove the earlier log part {p}: {exc.strerror or exc}") from None
    return len(parts)


def prepare_log_folder(folder: str | Path, columns: object) -> Path:
    """Create the log folder and prove it can be written, before the run starts (both log writers use it).

    A folder that already holds a log's parts is refused: a new log numbers its parts from 1, so it would
    interleave with the old one's higher-numbered parts and :func:`read_log` would find time running backwards
    (remove them first with :func:`clear_log_folder`, or choose another folder).

    Parameters
    ----------
    folder : str or Path
        The log folder.
    columns : sequence of str
        The log's column names; at least one.

    Returns
    -------
    Path
        The folder.

    Raises
    ------
    LogError
        The folder cannot be created or written, or already holds a log (names it and the reason).
    """
    path = Path(folder)
    old = log_parts(path)
    if old:
        raise LogError(f"log folder {path} already holds a log ({len(old)} part files, e.g. {old[0].name}): a new "
                       "log there would mix with it; choose another folder or remove the old parts first "
                       "(ohd run --overwrite; in Python runlog.clear_log_folder)")
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise LogError(f"log folder {path} cannot be written: {exc.strerror or exc}") from None
    if not columns:
        raise InputError("a log needs at least one column")
    return path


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
        import pyarrow.parquet  # noqa: F401 - and import it now: an import in the writer holds the GIL for ~0.1 s

        self.folder = prepare_log_folder(folder, columns)
        self.columns = list(columns)
        self.flush_interval = flush_interval
        self.capacity = capacity
        # Records go into a preallocated ring of rows: the loop writes a row and advances its count, the writer copies
        # the rows between its count and the loop's (one memcpy, so it holds the GIL for microseconds, not the
        # milliseconds a list of tuples takes to convert). No lock: each count has one writer, and a plain int
        # store is atomic under the GIL.
        self._ring = np.zeros((capacity, len(self.columns)))
        self._n_in = 0
        self._n_out = 0
        self.dropped = 0
        self.written = 0
        self._part = 0
        self._stop = threading.Event()
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="ohd-log-writer", daemon=True)
        self._thread.start()

    def log(self, row: tuple | list | np.ndarray) -> None:
        """Queue one record (called from the real-time loop: never blocks; beyond ``capacity`` waiting records
        a record is dropped and counted).

        Parameters
        ----------
        row : sequence of float
            One value per column, in the columns' units (SI: ``t_s`` [s] first).
        """
        k = self._n_in
        if k - self._n_out >= self.capacity:
            self.dropped += 1
            return
        self._ring[k % self.capacity] = row
        self._n_in = k + 1

    def _take(self) -> np.ndarray:
        """The rows logged since the last take (a copy), oldest first."""
        lo, hi = self._n_out, self._n_in
        cap = self.capacity
        i, j = lo % cap, hi % cap
        if hi - lo == 0:
            a = self._ring[:0].copy()
        elif i < j:
            a = self._ring[i:j].copy()
        else:
            a = np.concatenate([self._ring[i:], self._ring[:j]])
        self._n_out = hi
        return a

    def _flush(self, a: np.ndarray) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        if a.shape[0] == 0:
            return
        table = pa.table({c: a[:, k] for k, c in enumerate(self.columns)})
        self._part += 1
        final = self.folder / f"part-{self._part:06d}.parquet"
        tmp = self.folder / f".part-{self._part:06d}.parquet.tmp"  # a leading dot: pyarrow's dataset reader skips it
        pq.write_table(table, tmp)
        os.replace(tmp, final)  # atomic: a part is whole or absent
        self.written += a.shape[0]

    def _run(self) -> None:
        try:
            while True:
                stopping = self._stop.wait(self.flush_interval)
                self._flush(self._take())
                if stopping:
                    self._flush(self._take())
                    return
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


def read_log(folder: str | Path, *, skip_damaged: bool = False):  # noqa: ANN201 - pyarrow.Table
    """All complete parts of a log, in order, as one pyarrow Table (``.to_pandas()`` for a DataFrame).

    Each part must be readable Parquet with the same columns as the first and, if it has a ``t_s`` column, time
    stamps that increase strictly within it and from the part before. A part that is not is an error naming it, or,
    with ``skip_damaged``, left out with a :class:`UserWarning` naming it (``read_log.skipped`` lists them).

    Parameters
    ----------
    folder : str or pathlib.Path
        The log's folder (``part-*.parquet``).
    skip_damaged : bool
        Leave damaged parts out with a warning instead of raising.

    Returns
    -------
    pyarrow.Table
        The columns as logged (SI units).
    """
    import warnings

    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = sorted(Path(folder).glob("part-*.parquet"))
    if not parts:
        raise LogError(f"no log parts in {folder}")
    tables, last, cols = [], -np.inf, None
    for p in parts:
        try:
            tb = pq.read_table(p)
            if cols is None:
                cols = tb.column_names
            if tb.column_names != cols:
                raise InputError(f"columns {tb.column_names} differ from the first part's {cols}")
            if "t_s" in cols and tb.num_rows:
                t = tb.column("t_s").to_numpy()
                if not (t[0] > last and np.all(np.diff(t) > 0)):
                    raise InputError("time does not increase (within it or from the part before)")
                last = float(t[-1])
        except (OSError, ValueError, pa.ArrowException) as exc:
            msg = f"damaged log part {p}: {exc}"
            if not skip_damaged:
                raise LogError(msg + " (pass skip_damaged / ohd replay --skip-damaged to leave it out)") from None
            warnings.warn(msg + "; skipped", UserWarning, stacklevel=2)
            continue
        tables.append(tb)
    if not tables:
        raise LogError(f"no readable log parts in {folder}")
    return pa.concat_tables(tables)


@dataclass(frozen=True)
class RunLog:
    """A run log read back as columns (SI units, as logged), with its summary and figure.

    Attributes
    ----------
    columns : dict of str to numpy.ndarray
        Column name → values (``t_s`` [s], ``x_m`` … [m], ``theta_rad`` [rad], ``i1_A`` … [A], ...).
    source : str
        The log folder it was read from.
    """

    columns: dict
    source: str = ""

    @classmethod
    def read(cls, folder: str | Path, *, skip_damaged: bool = False) -> "RunLog":
        """Read a log folder (:func:`read_log`) into columns; it must have the time column ``t_s``.

        Parameters
        ----------
        folder : str or pathlib.Path
            The log's folder.
        skip_damaged : bool
            Leave damaged parts out with a warning instead of raising.

        Returns
        -------
        RunLog
            The columns.

        Raises
        ------
        LogError
            No readable part, a damaged part (without ``skip_damaged``), or no ``t_s`` column.
        """
        table = read_log(folder, skip_damaged=skip_damaged)
        if "t_s" not in table.column_names:
            raise LogError(f"{folder}: not a run log (no t_s column); columns are {table.column_names}")
        return cls({c: table.column(c).to_numpy() for c in table.column_names}, str(folder))

    @property
    def records(self) -> int:
        """Number of records (rows)."""
        return int(len(self.columns["t_s"]))

    def to_dict(self) -> dict:
        """Summary in the paper's units: records, duration [s], columns, largest |current| [mA], faults logged.

        Returns
        -------
        dict
            ``source``, ``records``, ``duration_s``, ``columns``, ``max_abs_current_mA`` (None without currents)
            and ``fault_records`` (None without a fault column).
        """
        t = self.columns["t_s"]
        cur = [self.columns[c] for c in ("i1_A", "i2_A", "i3_A", "i4_A") if c in self.columns]
        fault = self.columns.get("fault")
        return {"source": self.source, "records": self.records,
                "duration_s": float(t[-1] - t[0]) if len(t) else 0.0, "columns": list(self.columns),
                "max_abs_current_mA": float(np.max(np.abs(cur)) * 1e3) if cur and len(t) else None,
                "fault_records": None if fault is None else int(sum(1 for f in fault if f))}

    def plot(self):  # noqa: ANN201 - matplotlib figure
        """Pose and currents against time (:func:`device.plots.plot_run_log`).

        Returns
        -------
        matplotlib.figure.Figure
            Two panels: pose [mm, deg] and currents [mA] against time [s].
        """
        from origami_haptics.device.plots import plot_run_log

        return plot_run_log(self.columns)
