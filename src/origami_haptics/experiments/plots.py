"""Figures of control and frequency-response results (paper units: mm, degrees, N, N·mm, Hz).

Compute and display stay apart: these functions only read result objects and return matplotlib figures.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")  # files only; no display is needed or assumed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

if TYPE_CHECKING:
    from origami_haptics.experiments.frequency import BandwidthResult
    from origami_haptics.control.pid import ClosedLoopResult

__all__ = ["plot_bode", "plot_closed_loop", "plot_run_log"]

_NAMES = ("x", "y", "z", "θ")


def plot_bode(result: "BandwidthResult", paper_cutoff_hz: float | None = 9.0) -> plt.Figure:
    """Bode plot per DoF (paper Fig. 4): magnitude [dB] and phase [deg] against frequency, −3 dB cut-offs marked."""
    fig, (am, ap) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    f = result.frequencies
    for d in range(4):
        if np.all(np.isnan(result.magnitude_db[d])):
            continue
        c = result.cutoff_hz[d]
        lab = f"{_NAMES[d]} (−3 dB at {c:.1f} Hz)" if math.isfinite(c) else f"{_NAMES[d]} (−3 dB above {f[-1]:g} Hz)"
        (line,) = am.semilogx(f, result.magnitude_db[d], "o-", ms=3, label=lab)
        ap.semilogx(f, result.phase_deg[d], "o-", ms=3, color=line.get_color())
        if math.isfinite(c):
            am.axvline(c, color=line.get_color(), ls=":", lw=1)
    am.axhline(-3, color="grey", ls="--", lw=1, label="−3 dB")
    if paper_cutoff_hz:
        am.axvline(paper_cutoff_hz, color="black", ls="-.", lw=1, label=f"paper: z at {paper_cutoff_hz:g} Hz")
    am.set_ylabel("magnitude [dB]")
    ap.set_ylabel("phase [deg]")
    ap.set_xlabel("frequency [Hz]")
    am.legend(fontsize=8)
    am.grid(True, which="both", alpha=0.3)
    ap.grid(True, which="both", alpha=0.3)
    am.set_title(f"bandwidth on the simulated device: overall {result.overall_cutoff_hz:.1f} Hz ({result.limiting_dof})")
    fig.tight_layout()
    return fig


def plot_closed_loop(result: "ClosedLoopResult", pose_target: np.ndarray | None = None) -> plt.Figure:
    """Tactor pose (mm, deg), motor-angle tracking (deg) and currents (mA) against time."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    t = result.t
    scale = np.array([1e3, 1e3, 1e3, 180 / math.pi])
    for d in range(4):
        (ln,) = axes[0].plot(t, result.pose[:, d] * scale[d], label=f"{_NAMES[d]} [{'deg' if d == 3 else 'mm'}]")
        if pose_target is not None:
            axes[0].axhline(pose_target[d] * scale[d], color=ln.get_color(), ls="--", lw=1)
        axes[1].plot(t, np.degrees(result.target[:, d] - result.measured[:, d]), label=f"motor {d + 1}")
        axes[2].plot(t, result.current[:, d] * 1e3, label=f"motor {d + 1}")
    _finish(fig, axes, ("pose", "tracking error [deg]", "current [mA]"))
    return fig


def _finish(fig: plt.Figure, axes, ylabels) -> None:  # noqa: ANN001
    """Labels, legends and grids of a stack of time plots."""
    for a, lab in zip(axes, ylabels):
        a.set_ylabel(lab)
        a.legend(fontsize=8, ncol=4)
        a.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()


def plot_run_log(columns: dict) -> plt.Figure:
    """A run log (``runtime.RealTimeLoop.LOG_COLUMNS``, SI): tactor pose (mm, deg) and currents (mA) against time."""
    t = columns["t_s"]
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for c, scale, unit in (("x_m", 1e3, "mm"), ("y_m", 1e3, "mm"), ("z_m", 1e3, "mm"), ("theta_rad", 180 / math.pi, "deg")):
        if c in columns:
            axes[0].plot(t, columns[c] * scale, label=f"{c.split('_')[0]} [{unit}]")
    for c in ("i1_A", "i2_A", "i3_A", "i4_A"):
        if c in columns:
            axes[1].plot(t, columns[c] * 1e3, label=c.split("_")[0])
    _finish(fig, axes, ("pose", "current [mA]"))
    return fig
