"""Helpers shared by the ``ohd`` command modules: unit conversion, model loading, output, CSV batches, and the
options every command shares. Only the standard library is imported here at import time."""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

from origami_haptics.errors import OrigamiHapticsError

if TYPE_CHECKING:
    import numpy as np

    from origami_haptics.model import DeviceModel

__all__ = ["common", "hardware_opts"]


def common(sp: argparse.ArgumentParser, json_opt: bool = True) -> None:
    """The options every command shares: --model and (optionally) --json."""
    sp.add_argument("--model", metavar="FILE", help="device model TOML (default: the paper's device)")
    if json_opt:
        sp.add_argument("--json", action="store_true", help="machine-readable output")


def hardware_opts(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("--backend", choices=("sim", "s826"), default="sim",
                    help="sim: the simulated device (default); s826: the real device on a Sensoray 826 board")
    sp.add_argument("--board", type=int, default=0, help="826 board number (its ID switches; default 0)")
    sp.add_argument("--s826-lib", metavar="PATH", help="the 826 library (default $OHD_S826_LIB, then lib826_64.so)")
    sp.add_argument("--device-id", metavar="ID", help="the physical device's label; must match the calibration")
    sp.add_argument("--yes", action="store_true", help="do not wait for the operator at the fixture steps")

_MM = 1e3


def _pose_si(x: float, y: float, z: float, th: float) -> np.ndarray:
    import numpy as np

    return np.array([x / _MM, y / _MM, z / _MM, math.radians(th)])


def _pose_paper(p: np.ndarray) -> list[float]:
    import numpy as np

    return [float(p[0] * _MM), float(p[1] * _MM), float(p[2] * _MM), float(np.degrees(p[3]))]


def _load(args: argparse.Namespace) -> DeviceModel:
    from origami_haptics.mechanism.compiled import load_model
    from origami_haptics.model import default_model

    return load_model(args.model) if getattr(args, "model", None) else default_model()


def _emit(args: argparse.Namespace, data: Any, text: str) -> None:
    print(json.dumps(data, indent=2) if args.json else text)


def _read_csv(path: str, names: Sequence[str]) -> np.ndarray:
    """Read rows of len(names) numbers; a first row that is not numeric is a header. Errors name the row."""
    import numpy as np

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise OrigamiHapticsError(f"cannot read {p}: {exc.strerror or exc}") from None
    rows = []
    for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or all(not c.strip() for c in row):
            continue
        try:
            vals = [float(c) for c in row]
        except ValueError:
            if not rows and lineno == 1:
                continue  # header
            raise OrigamiHapticsError(f"{p}, row {lineno}: expected {len(names)} numbers ({', '.join(names)}), got {row}") from None
        if len(vals) != len(names):
            raise OrigamiHapticsError(f"{p}, row {lineno}: expected {len(names)} values ({', '.join(names)}), got {len(vals)}")
        if not all(math.isfinite(v) for v in vals):
            raise OrigamiHapticsError(f"{p}, row {lineno}: values must be finite, got {row}")
        rows.append(vals)
    if not rows:
        raise OrigamiHapticsError(f"{p}: no data rows (expected columns {', '.join(names)})")
    return np.array(rows)


def _write_csv(path: str, header: Sequence[str], rows: list[list[Any]]) -> None:
    try:
        with open(path, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            w.writerows(rows)
    except OSError as exc:
        raise OrigamiHapticsError(f"cannot write {path}: {exc.strerror or exc}") from None


def _emit_rows(args: argparse.Namespace, header: Sequence[str], rows: list[list[Any]], summary: str) -> None:
    """Batch results to --output (with a one-line summary) or as CSV on standard output."""
    if args.output:
        _write_csv(args.output, header, rows)
        print(f"{summary}; wrote {args.output}")
    else:
        w = csv.writer(sys.stdout)
        w.writerow(header)
        w.writerows(rows)


