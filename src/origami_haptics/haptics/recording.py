"""Recorded fingertip motion: the tracker CSV format (t [s], x, y, z [m], qw, qx, qy, qz), read and validated.

Used by the replayed tracker of the device and by the surface demo driven from a recording.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from origami_haptics.errors import InputError

__all__ = ["read_finger_samples", "MAX_TRACKER_RANGE"]

#: [m] A recorded fingertip stays within reach of a tracker (a trakSTAR's range is under 1 m); a position beyond
#: this is a file in millimetres read as metres (z = 20 mm would be 20 m).
MAX_TRACKER_RANGE = 2.0


def read_finger_samples(path: str | Path, *, max_gap: float = math.inf) -> np.ndarray:
    """Rows (t [s], x, y, z [m], qw, qx, qy, qz) of a recorded fingertip CSV, validated.

    A header row is optional. Time stamps must increase strictly (a repeated or backward stamp is an error naming
    its row); a gap longer than ``max_gap`` [s] is an error. Quaternions are normalised; a zero one is an error.
    Positions beyond :data:`MAX_TRACKER_RANGE` are refused as a unit slip (a file in millimetres).

    Parameters
    ----------
    path : str or Path
        The CSV file.
    max_gap : float, optional
        The longest allowed time between samples [s] (default: any).

    Returns
    -------
    numpy.ndarray, shape (n, 8)
        t [s], x, y, z [m], qw, qx, qy, qz (unit quaternions), n ≥ 2.

    Raises
    ------
    ValueError
        Naming the file, the row and the rule.
    """
    from origami_haptics._util.tables import read_table

    p = Path(path)
    # the package's one CSV reader: columns by name when there is a header, by position without one
    table = read_table(p, (("t", "time", "time_s", "t_s", "timestamp"), ("x", "x_m"), ("y", "y_m"), ("z", "z_m"),
                           "qw", "qx", "qy", "qz"), what="tracker file")
    rows: list[list[float]] = []
    for no, vals in zip(table.rows.tolist(), table.data.tolist()):
        if rows:
            dt = vals[0] - rows[-1][0]
            if dt == 0:
                raise InputError(f"{p}, row {no}: repeated time stamp {vals[0]:g} s")
            if dt < 0:
                raise InputError(f"{p}, row {no}: time stamp {vals[0]:g} s goes backward (previous {rows[-1][0]:g} s)")
            if dt > max_gap:
                raise InputError(f"{p}, row {no}: gap of {dt:.3f} s (more than {max_gap:g} s); pass allow_gaps to bridge it")
        big = max(abs(v) for v in vals[1:4])
        if big > MAX_TRACKER_RANGE:
            raise InputError(
                f"{p}, row {no}: position {big:g} is implausible in metres: tracker files are in metres (t [s], x, y, "
                "z [m], qw, qx, qy, qz); if this file is in millimetres, divide x, y, z by 1000")
        n = math.sqrt(sum(v * v for v in vals[4:8]))
        if n < 1e-9:
            raise InputError(f"{p}, row {no}: zero quaternion")
        rows.append(vals[:4] + [v / n for v in vals[4:8]])
    if len(rows) < 2:
        raise InputError(f"{p}: at least two samples are needed")
    return np.array(rows)
