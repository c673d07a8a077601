"""Figures of closed-loop runs of the simulated device (paper units: mm, degrees, mA)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from origami_haptics._util import figures as _fig

__all__ = ["plot_closed_loop"]

_NAMES = ("x", "y", "z", "θ")


def plot_closed_loop(result: Any, pose_target: np.ndarray | None = None) -> _fig.Figure:
    """Tactor pose (mm, deg), motor-angle tracking (deg) and currents (mA) against time.

    Parameters
    ----------
    result : ClosedLoopResult
        The run (SI units: s, m, rad, A).
    pose_target : numpy.ndarray, shape (4,), optional
        Pose target drawn as dashed lines (x, y, z [m], θ [rad]).

    Returns
    -------
    matplotlib.figure.Figure
        Three axes: pose, tracking error, currents.
    """
    fig, axes = _fig.subplots(3, 1, figsize=(8, 8), sharex=True)
    t = result.t
    scale = np.array([1e3, 1e3, 1e3, 180 / math.pi])
    for d in range(4):
        (ln,) = axes[0].plot(t, result.pose[:, d] * scale[d], label=f"{_NAMES[d]} [{'deg' if d == 3 else 'mm'}]")
        if pose_target is not None:
            axes[0].axhline(pose_target[d] * scale[d], color=ln.get_color(), ls="--", lw=1)
        axes[1].plot(t, np.degrees(result.target[:, d] - result.measured[:, d]), label=f"motor {d + 1}")
        axes[2].plot(t, result.current[:, d] * 1e3, label=f"motor {d + 1}")
    _fig.finish_time_axes(fig, axes, ("pose", "tracking error [deg]", "current [mA]"))
    return fig
