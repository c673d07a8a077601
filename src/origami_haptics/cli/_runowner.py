"""Who owns an ``ohd run`` output folder: the run's pid file (for ``ohd stop``) and its log folder.

A run owns ``DIR/log``: a new log numbers its parts from 1, so written over an earlier log it would interleave with
that log's higher-numbered parts and ``ohd replay`` would find time running backwards. So a folder that holds an
earlier log is refused unless ``--overwrite`` (which deletes that log's parts first), and the log of a run that is
still running is never touched."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from origami_haptics.errors import OrigamiHapticsError

__all__ = ["proc_identity", "write_pid_file", "live_run", "claim_log"]


def proc_identity(pid: int) -> tuple[str, list[str]] | None:
    """(start time in clock ticks since boot, command line) of process ``pid`` from /proc.

    Parameters
    ----------
    pid : int

    Returns
    -------
    tuple (str, list of str) or None
        None if the process is gone.
    """
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2:].split()
    return fields[19], [c.decode(errors="replace") for c in cmd if c]


def write_pid_file(path: Path) -> None:
    """Write this process's id, start time and command line to ``path`` (atomically: ``ohd stop`` reads it).

    Parameters
    ----------
    path : pathlib.Path
    """
    ident = proc_identity(os.getpid())
    start, cmd = ident if ident is not None else ("", [])
    tmp = path.with_name("." + path.name + ".tmp")
    tmp.write_text(json.dumps({"pid": os.getpid(), "start": start, "cmdline": cmd}) + "\n")
    os.replace(tmp, path)


def live_run(pid_file: Path) -> int | None:
    """The process id of the run that wrote ``pid_file`` if that very process still runs (same start time and
    command line: a reused process id does not count).

    Parameters
    ----------
    pid_file : pathlib.Path

    Returns
    -------
    int or None
        None if no such run is alive.
    """
    try:
        info = json.loads(pid_file.read_text())
        pid = int(info["pid"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    ident = proc_identity(pid)
    return pid if ident is not None and ident[0] == info.get("start") and ident[1] == info.get("cmdline") else None


def claim_log(out: Path, pid_file: Path, *, overwrite: bool) -> None:
    """Make ``out/log`` this run's: refuse it while another run writes there, refuse an earlier log in it unless
    ``overwrite`` (then delete that log's parts and say so on stderr).

    Parameters
    ----------
    out : Path
        The run's ``--out`` folder.
    pid_file : Path
        The run's pid file in it.
    overwrite : bool
        ``--overwrite``: delete an earlier log's parts.

    Raises
    ------
    OrigamiHapticsError
        Another run is still writing there, or an earlier log is there without ``overwrite``.
    """
    from origami_haptics.device.runlog import LogError, clear_log_folder, log_parts

    live = live_run(pid_file)
    if live is not None and live != os.getpid():
        raise OrigamiHapticsError(f"ohd run (process {live}) is still writing into {out}: give another --out, or "
                                  f"end that run first (ohd stop --out {out})")
    log = out / "log"
    parts = log_parts(log)
    if parts and not overwrite:
        raise OrigamiHapticsError(f"{log} already holds a run's log ({len(parts)} parts): give another --out, or "
                                  "--overwrite to delete that log and write the new one there")
    if parts:
        try:
            clear_log_folder(log)
        except LogError as exc:
            raise OrigamiHapticsError(str(exc)) from None
        print(f"ohd run: --overwrite: deleted the earlier log in {log} ({len(parts)} parts)", file=sys.stderr)
