"""Figures of control and frequency-response results (paper units: mm, degrees, N, N·mm, Hz).

Compute and display stay apart: these functions only read result objects and return matplotlib figures.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from origami_haptics._util import figures as _fig

__all__ = ["plot_bode"]

_NAMES = ("x", "y", "z", "θ")


def plot_bode(result: Any, paper_cutoff_hz: float | None = None) -> _fig.Figure:
    """Bode plot per DoF (paper Fig. 4): magnitude [dB] and phase [deg] against frequency, −3 dB cut-offs marked.

    Parameters
    ----------
    result : BandwidthResult
        Bode data (frequencies [Hz], magnitude [dB], phase [deg], cut-offs [Hz]).
    paper_cutoff_hz : float or None
        The paper's cut-off to mark [Hz]; None or 0: not marked.

    Returns
    -------
    matplotlib.figure.Figure
        Magnitude and phase axes.
    """
    fig, (am, ap) = _fig.subplots(2, 1, figsize=(8, 7), sharex=True)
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


def plot_sensitivity(study: Any) -> _fig.Figure:
    """The sensitivity study: z cut-off per variant (bars, the paper's cut-off if the study has one and the baseline marked) and the
    magnitude curves per group."""
    rows = list(study.rows)
    fig, (ab, am) = _fig.subplots(1, 2, figsize=(13, 6), gridspec_kw={"width_ratios": [1.1, 1]})
    top = study.frequencies[-1]
    vals = [r["cutoff_hz"] if r["cutoff_hz"] is not None else top for r in rows]
    labels = [f"{r['group']}: {r['variant']}" for r in rows]
    colours = ["tab:green" if r["cutoff_hz"] is not None and r["cutoff_hz"] <= 10 else "tab:blue" for r in rows]
    y = np.arange(len(rows))
    ab.barh(y, vals, color=colours)
    ab.set_yticks(y, labels, fontsize=7)
    ab.invert_yaxis()
    paper = study.paper_cutoff_hz if math.isfinite(study.paper_cutoff_hz) else None
    if paper is not None:
        ab.axvline(paper, color="black", ls="-.", lw=1, label=f"paper {paper:g} Hz")
    if math.isfinite(study.baseline_cutoff_hz):
        ab.axvline(study.baseline_cutoff_hz, color="tab:red", ls=":", lw=1, label=f"baseline {study.baseline_cutoff_hz:.1f} Hz")
    ab.set_xlabel(f"−3 dB cut-off of {study.dof} [Hz] (reference: {study.reference})")
    ab.legend(fontsize=8)
    ab.grid(axis="x", alpha=0.3)
    f = np.array(study.frequencies)
    for r in rows:
        mag = np.array(r["magnitude_db"])
        am.semilogx(f, mag - mag[0], lw=1.8 if r["group"] == "baseline" else 0.9,
                    color="black" if r["group"] == "baseline" else None, label=f"{r['group']}: {r['variant']}")
    am.axhline(-3, color="grey", ls="--", lw=1)
    if paper is not None:
        am.axvline(paper, color="black", ls="-.", lw=1)
    am.set_xlabel("frequency [Hz]")
    am.set_ylabel("magnitude re. lowest frequency [dB]")
    am.grid(True, which="both", alpha=0.3)
    am.legend(fontsize=5.5, ncol=1, loc="lower left")
    fig.suptitle("bandwidth sensitivity on the simulated device (z, one sweep, no tracker noise)", fontsize=10)
    fig.tight_layout()
    return fig
