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


def plot_bode(result: Any, paper_cutoff_hz: float | None = 9.0) -> _fig.Figure:
    """Bode plot per DoF (paper Fig. 4): magnitude [dB] and phase [deg] against frequency, −3 dB cut-offs marked."""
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
