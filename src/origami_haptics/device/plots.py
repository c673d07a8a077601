"""Figures of run logs (paper units: mm, degrees, mA)."""

from __future__ import annotations

import math

from origami_haptics._util import figures as _fig

__all__ = ["plot_run_log"]


def plot_run_log(columns: dict) -> _fig.Figure:
    """A run log (``device.loop.RealTimeLoop.LOG_COLUMNS``, SI): tactor pose (mm, deg) and currents (mA) against time.

    Parameters
    ----------
    columns : dict of str to numpy.ndarray
        Log columns in SI units (``t_s`` [s], ``x_m`` … [m], ``theta_rad`` [rad], ``i1_A`` … [A]).

    Returns
    -------
    Figure
        Two panels: pose [mm, deg] and currents [mA] against time [s].
    """
    t = columns["t_s"]
    fig, axes = _fig.subplots(2, 1, figsize=(9, 6), sharex=True)
    for c, scale, unit in (("x_m", 1e3, "mm"), ("y_m", 1e3, "mm"), ("z_m", 1e3, "mm"), ("theta_rad", 180 / math.pi, "deg")):
        if c in columns:
            axes[0].plot(t, columns[c] * scale, label=f"{c.split('_')[0]} [{unit}]")
    for c in ("i1_A", "i2_A", "i3_A", "i4_A"):
        if c in columns:
            axes[1].plot(t, columns[c] * 1e3, label=c.split("_")[0])
    _fig.finish_time_axes(fig, axes, ("pose", "current [mA]"))
    return fig
