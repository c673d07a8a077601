"""Helpers shared by the ``ohd`` command modules: the parser class, numbers, unit conversion, model loading, output
locations, output, CSV batches, progress, and the options every command shares. Only the standard library is
imported here at import time.

The rules every command follows (so a careless user cannot get a wrong answer with exit 0):

* numbers: ``-2.1e1``, ``-21.`` and ``-21`` are numbers, not options; NaN and infinities are refused by name;
* output locations (``--out`` folders, ``--output`` and ``model save`` files) are checked before any work
  (:func:`check_out_dir`, :func:`check_out_file`), with a one-line error;
* batches (:func:`emit_batch`): every input row gives one output row, marked ``ok`` = 1 or 0 with the reason;
  the count of failed rows is printed and the exit status is 1 if any row failed (:data:`BATCH_RULE`);
* progress (:class:`Progress`): one bar at a time on a terminal; plain lines when the output is not a terminal.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence, TextIO

from origami_haptics.cli._batch import (  # noqa: F401 - re-exported for the command modules
    BATCH_RULE, _emit, _emit_rows, _read_csv, _write_csv, emit_batch, read_batch,
)
from origami_haptics.cli._units import _MM, _pose_paper, _pose_si, metre_hint, pose_problem  # noqa: F401 - re-exported
from origami_haptics.errors import OrigamiHapticsError

if TYPE_CHECKING:
    import numpy as np

    from origami_haptics.model import DeviceModel

__all__ = ["common", "hardware_opts", "Parser", "number", "count", "PoseArgs", "check_out_dir", "check_out_file",
           "emit_batch", "BATCH_RULE", "RUN_LOG_HINT", "Progress", "read_batch", "load_model_arg"]

# ------------------------------------------------------------------------------------------------ the parser

#: Every spelling of a negative number: -21, -21., -.5, -2.1e1, -2.1E+1, -inf, -infinity, -nan. argparse's own
#: pattern (``-\d+$|-\d*\.\d+$``) takes -21. and -2.1e1 for options.
_NEGATIVE = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)


class _Formatter(argparse.HelpFormatter):
    """Usage lines that show a pose as ``X Y Z THETA`` (or ``[X Y Z THETA]`` when it may be left out)."""

    def _format_args(self, action: argparse.Action, default_metavar: str) -> str:
        if isinstance(action, PoseArgs):
            return f"[{action.names}]" if 0 in action.counts else action.names
        return super()._format_args(action, default_metavar)


class Parser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` that reads every spelling of a negative number as a value.

    Sub-parsers are made of the same class (argparse uses the parent's class), so the rule holds for every
    command; and a sub-command's usage error prints that sub-command's usage line (argparse's own behaviour,
    kept by checking argument counts inside the sub-parser, see :class:`PoseArgs`).

    Parameters
    ----------
    *args, **kwargs
        Those of ``argparse.ArgumentParser`` (``formatter_class`` defaults to the pose-aware one).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE


def number(text: str) -> float:
    """argparse type: a finite float, in its option's unit (mm, degrees, N, N·mm...: not converted); ``-2.1e1`` and
    ``-21.`` are accepted, ``nan`` and ``inf`` refused by name.

    Parameters
    ----------
    text : str

    Returns
    -------
    float
    """
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number (NaN and infinities are refused)")
    return v


def count(text: str) -> int:
    """argparse type: a whole number >= 1 (a count, dimensionless).

    Parameters
    ----------
    text : str

    Returns
    -------
    int
    """
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {v}")
    return v


class PoseArgs(argparse.Action):
    """A positional of ``nargs="*"`` numbers whose count must be one of ``counts``; a wrong count is a usage error
    of the sub-command (its own usage line), naming the values expected. Used instead of ``nargs=4, metavar=(...)``,
    whose tuple metavar breaks argparse's help and error messages for positionals.

    Parameters
    ----------
    option_strings, dest, **kwargs
        As for ``argparse.Action`` (``metavar`` defaults to ``names``).
    counts : tuple of int
    names, units : str
        The values' names and units, for usage and errors (default ``X Y Z THETA``; mm, mm, mm, degrees).
    """

    def __init__(self, option_strings: Sequence[str], dest: str, counts: tuple[int, ...] = (0, 4),
                 names: str = "X Y Z THETA", units: str = "mm, mm, mm, degrees", **kwargs: Any) -> None:
        self.counts, self.names, self.units = counts, names, units
        kwargs.setdefault("metavar", names)
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        values = list(values or [])
        if len(values) not in self.counts:
            n = len(self.names.split())
            parser.error(f"expected {n} numbers {self.names} ({self.units}), got {len(values)}")
        setattr(namespace, self.dest, values if values else None)


def common(sp: argparse.ArgumentParser, json_opt: bool = True) -> None:
    """The options every command shares: --model and (optionally) --json.

    Parameters
    ----------
    sp : argparse.ArgumentParser
    json_opt : bool
    """
    sp.add_argument("--model", metavar="FILE", help="device model TOML (default: the paper's device)")
    if json_opt:
        sp.add_argument("--json", action="store_true", help="machine-readable output")


def hardware_opts(sp: argparse.ArgumentParser) -> None:
    """The options of the commands that drive the device: --backend and each backend's own (the registry,
    :mod:`device.backends`), --device-id, --yes.

    Parameters
    ----------
    sp : argparse.ArgumentParser
    """
    from origami_haptics.device.backends import add_backend_options  # the registry (light: no driver imported)

    add_backend_options(sp)
    sp.add_argument("--device-id", metavar="ID", help="the physical device's label; must match the calibration")
    sp.add_argument("--yes", action="store_true", help="do not wait for the operator at the fixture steps")


# ---------------------------------------------------------------------------------------------------- model

#: A length or angle in a model file beyond these is a unit slip (mm for m, degrees for rad), not a device.
_MAX_LENGTH_M = 0.2
_MAX_ANGLE_RAD = 2 * math.pi


def _unit_hints(path: str) -> list[str]:
    """Fields of the model file at ``path`` whose values look like a unit slip (lengths in mm, angles in degrees)."""
    import dataclasses

    from origami_haptics.model import io as mio

    try:
        model = mio.read_model(path)  # field rules only: a file with rod_length = 18 parses
    except Exception:  # noqa: BLE001 - the hint is a courtesy; the original error is reported anyway
        return []
    hints = []
    for key in mio._SECTIONS:
        sec = getattr(model, key)
        for f in dataclasses.fields(sec):
            unit = f.metadata.get("unit", "")
            if unit not in ("m", "rad", "m, m, m, rad"):
                continue
            flat: list[tuple[float, str]] = []
            v = getattr(sec, f.name)
            items = v if isinstance(v, tuple) else (v,)
            for k, it in enumerate(items):
                for c in (it if isinstance(it, tuple) else (it,)):
                    if isinstance(c, (int, float)):
                        u = unit if unit != "m, m, m, rad" else ("rad" if k == 3 else "m")
                        flat.append((float(c), u))
            for c, u in flat:
                if u == "m" and abs(c) > _MAX_LENGTH_M:
                    hints.append(f"{key}.{f.name} = {c:g} m is longer than any device of this kind; lengths in a "
                                 f"model file are in metres (did you mean {c / 1e3:g} for {c:g} mm?)")
                    break
                if u == "rad" and abs(c) > _MAX_ANGLE_RAD:
                    hints.append(f"{key}.{f.name} = {c:g} rad is more than a turn; angles in a model file are in "
                                 f"radians (did you mean {math.radians(c):.6g} for {c:g}°?)")
                    break
    return hints


def load_model_arg(path: str | None) -> DeviceModel:
    """The model of ``--model PATH`` (the paper's device without it). Errors name the file; a not-UTF-8 file and
    values that look like millimetres or degrees get a hint.

    Parameters
    ----------
    path : str or None
        A model TOML file (SI units), or None for the paper's device.

    Returns
    -------
    DeviceModel
        The fully checked model.
    """
    from origami_haptics.model import default_model

    if not path:
        return default_model()
    from origami_haptics.mechanism.compiled import load_model

    try:
        return load_model(path)
    except UnicodeDecodeError as exc:
        raise OrigamiHapticsError(f"model file {path} is not UTF-8 text (byte {exc.start}): a model is a TOML "
                                  "text file (write one with: ohd model save FILE)") from None
    except OrigamiHapticsError as exc:
        hints = _unit_hints(path)
        if not hints:
            raise
        raise OrigamiHapticsError(f"{exc}\nhint: " + "\nhint: ".join(hints)) from None


def _load(args: argparse.Namespace) -> DeviceModel:
    return load_model_arg(getattr(args, "model", None))


# ------------------------------------------------------------------------------------------ output locations


def _why(exc: OSError) -> str:
    return exc.strerror or str(exc)


def check_out_dir(path: str | os.PathLike[str], option: str = "--out") -> Path:
    """Make sure the folder ``path`` exists (created with its parents) and can be written; return it.

    Called before any work, so that a bad location costs nothing. A one-line :class:`OrigamiHapticsError` names the
    option, the path and the reason (a file where a folder is needed, no permission, a read-only or virtual FS).

    Parameters
    ----------
    path : str or os.PathLike
    option : str

    Returns
    -------
    pathlib.Path
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OrigamiHapticsError(f"{option} {p}: exists and is not a folder")
    for parent in p.parents:
        if parent.exists() and not parent.is_dir():
            raise OrigamiHapticsError(f"{option} {p}: {parent} is a file, not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OrigamiHapticsError(f"{option} {p}: cannot create the folder: {_why(exc)}") from None
    _probe(p, option, p)
    return p


def check_out_file(path: str | os.PathLike[str], option: str = "--output") -> Path:
    """Make sure the file ``path`` can be written (its folder exists and is writable; it is not a folder; an
    existing file is writable). Nothing is created. One-line :class:`OrigamiHapticsError` otherwise.

    Parameters
    ----------
    path : str or os.PathLike
        The output file.
    option : str
        The option that named it, for the message.

    Returns
    -------
    Path
        The file's path.
    """
    p = Path(path)
    if p.is_dir():
        raise OrigamiHapticsError(f"{option} {p}: is a folder; give a file name")
    parent = p.parent
    if not parent.exists():
        raise OrigamiHapticsError(f"{option} {p}: the folder {parent} does not exist")
    if not parent.is_dir():
        raise OrigamiHapticsError(f"{option} {p}: {parent} is a file, not a folder")
    if p.exists():
        try:
            with open(p, "a", encoding="utf-8"):
                pass
        except OSError as exc:
            raise OrigamiHapticsError(f"{option} {p}: cannot write it: {_why(exc)}") from None
    else:
        _probe(parent, option, p)
    return p


def _probe(folder: Path, option: str, shown: Path) -> None:
    """Create and remove a file in ``folder`` (permissions alone do not tell: root, read-only mounts, /proc)."""
    import tempfile

    try:
        fd, name = tempfile.mkstemp(prefix=".ohd-probe-", dir=folder)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise OrigamiHapticsError(f"{option} {shown}: cannot write into {folder}: {_why(exc)}") from None


# ---------------------------------------------------------------------------------------------------- output


#: How to open a run log with what the package installs (pyarrow; pandas is not a dependency), for ``ohd run``.
#: ``pyarrow.parquet.read_table`` alone trips over the temporary part a killed run can leave; read_log skips it.
RUN_LOG_HINT = ("read it with origami_haptics.device.runlog.read_log(folder), a pyarrow Table (complete parts "
                "only), or pyarrow.parquet.read_table(folder) after a clean end; plot with ohd replay")


# -------------------------------------------------------------------------------------------------- progress


class Progress:
    """Progress of a command's stages on standard error, one display at a time.

    On a terminal each stage gets a tqdm bar, opened when the stage reports its first step and closed when the
    next stage starts (so bars never overwrite each other). When standard error is not a terminal (a log file, a
    pipe, CI) there are no bars and no escape codes: one plain line per quarter of each stage.

    Parameters
    ----------
    enabled : bool
        False: nothing at all (``--quiet``).
    stream : file, optional
        Where to write (default: standard error).
    """

    def __init__(self, enabled: bool = True, stream: TextIO | None = None) -> None:
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        isatty = getattr(self.stream, "isatty", None)
        self.terminal = bool(isatty and isatty())
        self._bar: Any = None
        self._active: str | None = None

    def stage(self, desc: str, total: int, unit: str) -> Callable[[int], None]:
        """A callable ``update(n)`` for one stage of ``total`` steps; the stage's display opens at its first call.

        Parameters
        ----------
        desc, total, unit : str, int, str
            The stage's label, its number of steps, what a step is (e.g. "pose").

        Returns
        -------
        callable
        """
        state = {"done": 0, "quarter": 0}

        def update(n: int = 1) -> None:
            if not self.enabled:
                return
            if self._active != desc:
                self._switch(desc, total, unit)
            state["done"] += int(n)
            if self._bar is not None:
                self._bar.update(n)
            elif total > 0:
                q = min(4, state["done"] * 4 // total)
                if q > state["quarter"]:
                    state["quarter"] = q
                    print(f"{desc}: {q * 25}% ({state['done']:,} of {total:,} {unit}s)", file=self.stream,
                          flush=True)

        return update

    def _switch(self, desc: str, total: int, unit: str) -> None:
        self.close()
        self._active = desc
        if self.terminal:
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit=unit, unit_scale=total > 10_000, desc=desc, file=self.stream,
                             leave=True, dynamic_ncols=True)
        else:
            print(f"{desc}: {total:,} {unit}s", file=self.stream, flush=True)

    def close(self) -> None:
        """Close the open bar (if any)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        self._active = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
