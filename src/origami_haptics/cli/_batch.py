"""Batch input and output of the ``ohd`` commands: the one exit-code rule (:data:`BATCH_RULE`), CSV and JSON
output (:func:`emit_batch`), CSV input by column name (:func:`read_batch`). Only the standard library is imported
here at import time."""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

from origami_haptics.errors import OrigamiHapticsError

if TYPE_CHECKING:
    import numpy as np

__all__ = ["BATCH_RULE", "emit_batch", "read_batch"]


def _emit(args: argparse.Namespace, data: Any, text: str) -> None:
    print(json.dumps(data, indent=2) if getattr(args, "json", False) else text)


def _write_csv(path: str, header: Sequence[str], rows: list[list[Any]]) -> None:
    try:
        with open(path, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            w.writerows(rows)
    except OSError as exc:
        raise OrigamiHapticsError(f"cannot write {path}: {exc.strerror or exc}") from None


#: The exit-code rule of every batch, for the commands' --help.
BATCH_RULE = ("Batches: every input row gives one output row, marked ok = 1 or 0 with the reason; the number of "
              "failed rows is printed and the exit status is 1 if any row failed (0 if all succeeded).")


def emit_batch(args: argparse.Namespace, header: Sequence[str], rows: list[list[Any]], ok: Sequence[bool],
               what: str) -> int:
    """Write a batch's rows (CSV to ``--output`` or standard output; with ``--json`` a JSON object) and return the
    exit status of :data:`BATCH_RULE`. The count line goes to standard error when the table itself goes to
    standard output, so that the output stays a clean CSV or JSON document.

    Parameters
    ----------
    args : argparse.Namespace
        The command's arguments (``output``, ``json``).
    header : sequence of str
        Column names (they carry the unit, e.g. ``q1_deg``).
    rows : list of list
        The result rows: floats, ints, strings; None for a value a failed row lacks (empty in CSV, null in JSON).
    ok : sequence of bool
        Per row, whether it succeeded.
    what : str
        What the rows are, for the count line (e.g. "poses").

    Returns
    -------
    int
        The exit status: 1 if any row failed, else 0.
    """
    n, failed = len(rows), sum(1 for v in ok if not v)
    csv_rows = [[_cell(c) for c in r] for r in rows]
    line = f"{n - failed} of {n} {what} ok, {failed} failed"
    out_path = getattr(args, "output", None)
    if getattr(args, "json", False):
        doc = {"rows": [dict(zip(header, r)) for r in rows], "count": n, "failed": failed}
        if out_path:
            _write_csv(out_path, header, csv_rows)
            doc = {"output": str(Path(out_path).resolve()), "count": n, "failed": failed,
                   "failed_rows": [i + 1 for i, v in enumerate(ok) if not v]}
        print(json.dumps(doc, indent=2))
    elif out_path:
        _write_csv(out_path, header, csv_rows)
        print(f"{line}; wrote {out_path}")
    else:
        w = csv.writer(sys.stdout)
        w.writerow(header)
        w.writerows(csv_rows)
    if not out_path or getattr(args, "json", False):
        print(f"ohd: {line}", file=sys.stderr)
    return 1 if failed else 0


def _cell(value: Any) -> Any:
    """A batch value as a CSV cell: floats with 9 decimals (nm, µ°), None empty."""
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.9f}"
    return value


def read_batch(path: str, columns: Sequence[str | tuple[str, ...]]) -> np.ndarray:
    """The numbers of a batch CSV: columns by name when it has a header (any order; unknown, missing or repeated
    names are errors), by position without one. Errors name the file, the row and the column.

    Parameters
    ----------
    path : str
        The CSV file.
    columns : sequence of str or tuple of str
        The columns wanted, each a name or the accepted spellings of one (the name carries the unit).

    Returns
    -------
    numpy.ndarray, shape (n, len(columns))
        The values, in the file's (the command line's) units.
    """
    from origami_haptics._util.tables import read_table

    return read_table(path, columns, what="input").data


def _read_csv(path: str, names: Sequence[str]) -> np.ndarray:
    """Kept for the command modules that import it: :func:`read_batch`."""
    return read_batch(path, names)


def _emit_rows(args: argparse.Namespace, header: Sequence[str], rows: list[list[Any]], summary: str) -> None:
    """Rows to --output (with a one-line summary) or as CSV on standard output (kept for older modules; batches
    use :func:`emit_batch`)."""
    if getattr(args, "output", None):
        _write_csv(args.output, header, rows)
        print(f"{summary}; wrote {args.output}")
    else:
        w = csv.writer(sys.stdout)
        w.writerow(header)
        w.writerows(rows)
