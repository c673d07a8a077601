"""The one CSV reader of the package: numeric tables, columns read by name when the file has a header.

Files a user gives are untrusted input, so every error names the file, the row (1-based line of the file) and, where
there is one, the column. Rules:

* Blank lines and lines whose first cell starts with ``#`` are skipped (comments, e.g. units in an example file).
* A header row is detected (``header="auto"``: the first row has a cell that is not a number), required
  (``"required"``) or refused (``"none"``). Header names are compared stripped and, by default, case-insensitively.
* With a header, the requested columns are found by name in any order; a column may have aliases (``("t", "time")``).
  A missing column, a name that appears twice (or two aliases of one column) and, unless ``extra="ignore"``, a name
  the caller does not know, are errors. Without a header, columns are taken by position and the row width must
  match exactly.
* Every cell must be a finite number (unless ``finite=False``).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from origami_haptics.errors import InputError, TableError

__all__ = ["Table", "read_table", "TableError"]

Column = str | tuple[str, ...]


@dataclass(frozen=True)
class Table:
    """A numeric table read from a CSV file.

    Attributes
    ----------
    path : Path
        The file.
    names : tuple of str
        Column names of ``data``: the canonical names asked for (first alias), or the file's header names when no
        columns were asked for.
    data : ndarray, shape (n, len(names))
        The values, in the order of ``names``.
    rows : ndarray of int, shape (n,)
        The 1-based line number in the file of each data row (for error messages of later checks).
    has_header : bool
        Whether the file had a header row.
    """

    path: Path
    names: tuple[str, ...]
    data: np.ndarray
    rows: np.ndarray
    has_header: bool

    def column(self, name: str) -> np.ndarray:
        """The values of one column.

        Parameters
        ----------
        name : str
            A column name (one of :attr:`names`).

        Returns
        -------
        numpy.ndarray
            Its values, in the file's unit.
        """
        try:
            return self.data[:, self.names.index(name)]
        except ValueError:
            raise KeyError(f"{self.path}: no column {name!r}; columns are {list(self.names)}") from None


def _number(cell: str) -> float | None:
    try:
        return float(cell)
    except ValueError:
        return None


def read_table(
    path: str | Path,
    columns: Sequence[Column] | None = None,
    *,
    header: str = "auto",
    extra: str = "error",
    case_sensitive: bool = False,
    finite: bool = True,
    min_rows: int = 1,
    what: str = "",
) -> Table:
    """Read a numeric CSV table.

    Parameters
    ----------
    path : str or Path
        The CSV file (UTF-8, a byte-order mark is allowed).
    columns : sequence of str or tuple of str, optional
        The columns wanted, in the order wanted; a tuple gives a column's aliases (the first is its name in the
        result). ``None``: every column of the header (a header is then required).
    header : {"auto", "required", "none"}
        Whether the first row is a header: detected (a cell that is not a number), required, or never.
    extra : {"error", "ignore"}
        What to do with header names not among ``columns``.
    case_sensitive : bool
        Compare header names case-sensitively (default: not; ``names`` are then lower-case when no columns are
        asked for).
    finite : bool
        Refuse NaN and infinite values.
    min_rows : int
        Fewer data rows is an error.
    what : str
        What the file is, for messages (e.g. "tracker file").

    Returns
    -------
    Table

    Raises
    ------
    TableError
        Unreadable file, not UTF-8, a missing/unknown/duplicate column, a row of the wrong width, a cell that is not
        a (finite) number, too few rows; the message names the file, the row and the column.
    """
    if header not in ("auto", "required", "none"):
        raise InputError(f"header must be 'auto', 'required' or 'none', got {header!r}")
    if extra not in ("error", "ignore"):
        raise InputError(f"extra must be 'error' or 'ignore', got {extra!r}")
    if columns is None and header == "none":
        raise InputError("columns are needed when the file has no header")
    p = Path(path)
    label = f"{what} {p}" if what else str(p)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise TableError(f"{label} is not UTF-8 text (byte {exc.start}): is it a CSV file?") from None
    except OSError as exc:
        raise TableError(f"cannot read {label}: {exc.strerror or exc}") from None

    fold = (lambda s: s.strip()) if case_sensitive else (lambda s: s.strip().lower())
    wanted: list[tuple[str, ...]] = [((c,) if isinstance(c, str) else tuple(c)) for c in (columns or ())]
    records: list[tuple[int, list[str]]] = []
    for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or all(not c.strip() for c in row) or row[0].lstrip().startswith("#"):
            continue
        records.append((lineno, row))
    if not records:
        raise TableError(f"{label}: no data rows" + (f" (expected columns {_show(wanted)})" if wanted else ""))

    first_line, first = records[0]
    looks_like_header = any(_number(c) is None for c in first)
    has_header = header == "required" or (header == "auto" and looks_like_header)
    if header == "required" and not looks_like_header:
        raise TableError(f"{label}, row {first_line}: needs a header row (column names), got {first}")

    if has_header:
        names = [fold(c) for c in first]
        for k, n in enumerate(names):
            if not n:
                raise TableError(f"{label}, row {first_line}, column {k + 1}: empty column name in the header")
            if n in names[:k]:
                raise TableError(f"{label}, row {first_line}: column {n!r} appears twice "
                                 f"(columns {names.index(n) + 1} and {k + 1})")
        if wanted:
            index, missing = [], []
            known: set[str] = set()
            for aliases in wanted:
                folded = [fold(a) for a in aliases]
                known.update(folded)
                hits = [n for n in names if n in folded]
                if len(hits) > 1:
                    raise TableError(f"{label}, row {first_line}: columns {hits} are the same column "
                                     f"{aliases[0]!r}; keep one")
                if not hits:
                    alt = f" (or {', '.join(repr(a) for a in aliases[1:])})" if len(aliases) > 1 else ""
                    missing.append(f"{aliases[0]!r}{alt}")
                    continue
                index.append(names.index(hits[0]))
            unknown = [n for n in names if n not in known] if extra == "error" else []
            if missing or unknown:
                parts = ([f"missing column(s) {', '.join(missing)}"] if missing else []) + (
                    [f"unknown column(s) {unknown}"] if unknown else [])
                raise TableError(f"{label}, row {first_line}: {'; '.join(parts)}; the header has {names}, "
                                 f"expected {_show(wanted)}")
            out_names = tuple(a[0] for a in wanted)
        else:
            index = list(range(len(names)))
            out_names = tuple(names)
        width = len(names)
        body = records[1:]
        col_names = names
    else:
        width = len(wanted)
        index = list(range(width))
        out_names = tuple(a[0] for a in wanted)
        body = records
        col_names = list(out_names)

    values: list[list[float]] = []
    lines: list[int] = []
    for lineno, row in body:
        if len(row) != width:
            cols = f" ({', '.join(col_names)})" if col_names else ""
            raise TableError(f"{label}, row {lineno}: expected {width} values{cols}, got {len(row)}")
        vals = []
        for k in index:
            v = _number(row[k])
            if v is None:
                raise TableError(f"{label}, row {lineno}, column {col_names[k]!r}: {row[k].strip()!r} is not a number")
            if finite and not math.isfinite(v):
                raise TableError(f"{label}, row {lineno}: NaN or infinite value {row[k].strip()!r} in column "
                                 f"{col_names[k]!r} (values must be finite)")
            vals.append(v)
        values.append(vals)
        lines.append(lineno)
    if len(values) < min_rows:
        raise TableError(f"{label}: {len(values)} data row(s), at least {min_rows} needed"
                         + (f" (columns {_show(wanted)})" if wanted else ""))
    data = np.array(values, dtype=float).reshape(len(values), len(index))
    return Table(path=p, names=out_names, data=data, rows=np.array(lines, dtype=int), has_header=has_header)


def _show(wanted: list[tuple[str, ...]]) -> str:
    return ", ".join(a[0] for a in wanted)
