"""Recorded fingertip motion: the tracker CSV format (t [s], x, y, z [m], qw, qx, qy, qz), read and validated.

Used by the replayed tracker of the device and by the surface demo driven from a recording.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["read_finger_samples"]


def read_finger_samples(path: str | Path, *, max_gap: float = math.inf) -> np.ndarray:
    """Rows (t [s], x, y, z [m], qw, qx, qy, qz) of a recorded fingertip CSV, validated.

    A header row is optional. Time stamps must increase strictly (a repeated or backward stamp is an error naming
    its row); a gap longer than ``max_gap`` [s] is an error. Quaternions are normalised; a zero one is an error.

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.
    max_gap : float
        Longest gap allowed between time stamps [s] (default: any).

    Returns
    -------
    numpy.ndarray, shape (n, 8)
        t [s], x, y, z [m], qw, qx, qy, qz (unit quaternion, dimensionless); n >= 2.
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
                raise ValueError(f"{p}, row {no}: repeated time stamp {vals[0]:g} s")
            if dt < 0:
                raise ValueError(f"{p}, row {no}: time stamp {vals[0]:g} s goes backward (previous {rows[-1][0]:g} s)")
            if dt > max_gap:
                raise ValueError(f"{p}, row {no}: gap of {dt:.3f} s (more than {max_gap:g} s); pass allow_gaps to bridge it")
        n = math.sqrt(sum(v * v for v in vals[4:8]))
        if n < 1e-9:
            raise ValueError(f"{p}, row {no}: zero quaternion")
        rows.append(vals[:4] + [v / n for v in vals[4:8]])
    if len(rows) < 2:
        raise ValueError(f"{p}: at least two samples are needed")
    return np.array(rows)
