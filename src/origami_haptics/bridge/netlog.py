"""The network process's log: one line per event, counted, never a traceback (a port scanner, a plain HTTP request
or a wrong path fails the WebSocket handshake; websockets logs each with a full traceback, which buries the lines
that matter).
"""

from __future__ import annotations

import collections
import logging
import sys

__all__ = ["clip", "log_line", "one_line_logger"]


def clip(exc: BaseException) -> str:
    """The first line of an exception's text, at most 120 characters.

    Parameters
    ----------
    exc : BaseException

    Returns
    -------
    str
    """
    text = str(exc).splitlines()[0] if str(exc) else ""
    return text if len(text) <= 120 else text[:117] + "..."


def log_line(text: str) -> None:
    """One line on the network process's stderr (the bridge's log).

    Parameters
    ----------
    text : str
    """
    print(f"ohd bridge: {text}", file=sys.stderr, flush=True)


class _OneLine(logging.Filter):
    """A record with a traceback becomes one counted line (``handshake_failed`` or ``connection_failed`` in the
    counts); websockets' INFO and DEBUG chatter is dropped."""

    def __init__(self, counts: collections.Counter) -> None:
        super().__init__()
        self.counts = counts

    def filter(self, record: logging.LogRecord) -> bool:  # noqa: A003 - logging's name
        if record.exc_info:
            exc = record.exc_info[1]
            cause = exc.__cause__ or exc.__context__ or exc
            key = "handshake_failed" if "handshake" in record.getMessage() else "connection_failed"
            self.counts[key] += 1
            record.msg = f"{record.getMessage()}: {type(cause).__name__}: {clip(cause)} ({self.counts[key]} so far)"
            record.args, record.exc_info, record.exc_text = (), None, None
        return record.levelno >= logging.WARNING


def one_line_logger(counts: collections.Counter) -> logging.Logger:
    """The logger to give websockets' server: one line per failure, counted in ``counts``.

    Parameters
    ----------
    counts : collections.Counter
        The network process's counts (refused messages by code; these add ``handshake_failed``,
        ``connection_failed``).

    Returns
    -------
    logging.Logger
    """
    log = logging.getLogger("origami_haptics.bridge.net")
    if not log.handlers:
        h = logging.StreamHandler(sys.stderr)
        h.setFormatter(logging.Formatter("ohd bridge: %(message)s"))
        log.addHandler(h)
        log.propagate = False
        log.setLevel(logging.INFO)
    for f in list(log.filters):
        log.removeFilter(f)
    log.addFilter(_OneLine(counts))
    return log
