"""A design results folder (:class:`ResultStore`): ``space.json``, ``base_model.toml`` and Parquet part files.

Each part is written to a temporary name, flushed to disk (fsync) and renamed into place, so a reader never sees half
a part and a crash leaves the old or the new file. A part that cannot be read all the same (a disk that filled up,
a copy cut short) is moved to ``quarantine/`` with a message, and its designs count as not evaluated. Split from
:mod:`origami_haptics.design.sweep`, which re-exports it.
"""

from __future__ import annotations

import json
import os
import sys
import time
import uuid
from pathlib import Path
from typing import TYPE_CHECKING, Any

from origami_haptics.errors import InputError

if TYPE_CHECKING:
    import pandas as pd

    from origami_haptics.design.space import DesignSpace

__all__ = ["ResultStore", "computed_keys"]


def computed_keys(space_dict: dict[str, Any]) -> dict[str, Any]:
    """What in a space (as :meth:`DesignSpace.to_dict`) changes a computed number: the parameters, the home rule
    and the requirement's analysis settings (not its thresholds, which :mod:`design.results` applies when reading).

    Parameters
    ----------
    space_dict : dict

    Returns
    -------
    dict
        ``parameters``, ``home`` and ``requirement`` (without its ``min_*`` and ``max_*`` thresholds).
    """
    req = {k: v for k, v in space_dict["requirement"].items() if not k.startswith(("min_", "max_"))}
    return {"parameters": space_dict["parameters"], "home": space_dict["home"], "requirement": req}


def _fsync_replace(tmp: Path, dst: Path) -> None:
    """Flush ``tmp`` to disk, rename it to ``dst`` and flush the folder: a crash leaves the old or the new file,
    never a renamed file whose data did not reach the disk."""
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, dst)
    try:
        dfd = os.open(dst.parent, os.O_RDONLY)
    except OSError:  # a folder cannot be opened on some systems (Windows): the rename is still atomic
        return
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)


def _atomic_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    _fsync_replace(tmp, path)


class ResultStore:
    """A results folder: ``space.json`` (the space it belongs to) and ``part-*.parquet`` (rows of finished chunks).

    Parameters
    ----------
    path : str or Path
        The folder (created if missing).
    space : DesignSpace, optional
        When given, the folder must be new or belong to the same space (same parameters, requirement, home).

    Raises
    ------
    ValueError
        The folder holds the results of a different space.
    """

    def __init__(self, path: str | Path, space: "DesignSpace | None" = None) -> None:
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)
        self.quarantined: list[Path] = []
        if space is not None:
            meta = self.path / "space.json"
            if meta.exists():
                theirs = json.loads(meta.read_text(encoding="utf-8"))
                old = computed_keys(theirs)
                diff = [k for k, v in computed_keys(space.to_dict()).items() if json.loads(json.dumps(v)) != old[k]]
                if diff:
                    raise InputError(f"{self.path} holds results of a different design space ({', '.join(diff)} differ; "
                                     "thresholds, objectives and sampling may change, they alter no stored number): "
                                     "use another --out folder")
                # the sampling of the latest run (what 'show' counts as asked for); thresholds stay the folder's own
                _atomic_text(meta, json.dumps({**theirs, "sampling": space.to_dict()["sampling"]}, indent=2))
            else:
                from origami_haptics.model.io import save_model

                save_model(space.base, self.path / "base_model.toml")
                _atomic_text(meta, json.dumps(space.to_dict(), indent=2))
        self._ids: set[str] | None = None

    def note(self, **items: Any) -> None:
        """Add ``items`` to ``space.json``.

        Parameters
        ----------
        **items
            Keys and JSON-ready values (e.g. ``asked``: the designs the latest sweep asked for, a count).
        """
        meta = self.path / "space.json"
        _atomic_text(meta, json.dumps({**json.loads(meta.read_text(encoding="utf-8")), **items}, indent=2))

    def parts(self) -> list[Path]:
        """The part files, in the order they were written.

        Returns
        -------
        list of Path
            ``part-*.parquet`` files of the folder, sorted by name (the name starts with the time written).
        """
        return sorted(self.path.glob("part-*.parquet"))

    def _quarantine(self, part: Path, exc: BaseException) -> None:
        """Move an unreadable part (cut short by a full disk, a crash without fsync) into ``quarantine/`` and say
        so on standard error; its designs are then missing and a re-run evaluates them again."""
        q = self.path / "quarantine"
        q.mkdir(exist_ok=True)
        os.replace(part, q / part.name)
        self.quarantined.append(q / part.name)
        print(f"warning: {part} is unreadable ({type(exc).__name__}: {str(exc)[:120]}); moved to {q / part.name}; "
              "its designs count as not evaluated (re-run the sweep to evaluate them again)", file=sys.stderr)

    def _read(self, part: Path, columns: list[str] | None = None):  # noqa: ANN202 - a pyarrow Table or None
        import pyarrow.parquet as pq

        try:
            return pq.read_table(part, columns=columns)
        except (OSError, ValueError) as exc:  # pyarrow's ArrowInvalid is a ValueError, ArrowIOError an OSError
            self._quarantine(part, exc)
            return None

    def done_ids(self) -> set[str]:
        """Ids of the designs already in the store.

        Returns
        -------
        set of str
            The ``design_id`` of every stored row (read once, then kept up to date by :meth:`write`).
        """
        if self._ids is None:
            ids: set[str] = set()
            for p in self.parts():
                t = self._read(p, ["design_id"])
                if t is not None:
                    ids.update(t.column("design_id").to_pylist())
            self._ids = ids
        return self._ids

    def write(self, rows: list[dict[str, Any]], tag: str = "") -> Path | None:
        """Write rows as one part (atomically); rows whose design is already stored are left out.

        Parameters
        ----------
        rows : list of dict
            Result rows (each with a ``design_id``).
        tag : str
            End of the part's file name (default: random hexadecimal digits).

        Returns
        -------
        Path or None
            The part written, or None when every row was already stored.
        """
        import pandas as pd

        done = self.done_ids()
        rows = [r for r in rows if r["design_id"] not in done]
        if not rows:
            return None
        name = f"part-{time.time_ns():020d}-{tag or uuid.uuid4().hex[:8]}.parquet"
        tmp = self.path / f".{name}.tmp"
        pd.DataFrame(rows).to_parquet(tmp, index=False)
        _fsync_replace(tmp, self.path / name)
        done.update(r["design_id"] for r in rows)
        return self.path / name

    def load(self) -> "pd.DataFrame":
        """Every stored row (one per design; a part re-written by a crash between write and rename is dropped).

        Returns
        -------
        pandas.DataFrame
            One row per design (empty when the store has no part).
        """
        import pandas as pd

        tables = [t for t in (self._read(p) for p in self.parts()) if t is not None]
        if not tables:
            return pd.DataFrame()
        df = pd.concat([t.to_pandas() for t in tables], ignore_index=True)
        return df.drop_duplicates("design_id", keep="first").reset_index(drop=True)
