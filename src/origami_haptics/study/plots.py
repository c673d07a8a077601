"""Figures of a study analysis (:class:`study.analysis.StudyAnalysis`): psychometric curves per condition,
thresholds per DoF condition, manipulation performance per condition. Units: the report's (N, N·mm, s, deg)."""

from __future__ import annotations

import numpy as np

from origami_haptics._util.figures import subplots

__all__ = ["plot_analysis", "plot_psychometric", "plot_thresholds", "plot_manipulation"]


def plot_analysis(a: object) -> list:
    """Every figure that applies to ``a``: psychometric curves and thresholds, or the manipulation metrics.

    Parameters
    ----------
    a : study.analysis.StudyAnalysis

    Returns
    -------
    list of (str, matplotlib.figure.Figure)
        File stem and figure.
    """
    if a.kind == "discrimination":
        return [("psychometric", plot_psychometric(a)), ("thresholds", plot_thresholds(a))]
    return [("manipulation", plot_manipulation(a))]


def _unit(a: object) -> tuple[str, float]:
    from origami_haptics.study.spec import cue_unit

    return cue_unit(a.cue)


def plot_psychometric(a: object):  # noqa: ANN201 - Figure
    """Proportion correct against the commanded cue, one panel per condition, each participant's data and fit.

    Parameters
    ----------
    a : study.analysis.StudyAnalysis
        A discrimination analysis (its fits); the cue in the report's unit (N or N·mm).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from origami_haptics.study.observer import p_correct

    unit, k = _unit(a)
    n = len(a.conditions)
    fig, axes = subplots(1, n, figsize=(3.6 * n, 3.4), constrained_layout=True, sharey=True, squeeze=False)
    x_max = max(max(r[0] for r in f.data) for f in a.fits)
    xs = np.linspace(0.0, x_max, 200)
    for ax, cond in zip(axes[0], a.conditions):
        for i, f in enumerate(x for x in a.fits if x.condition == cond):
            d = np.array(f.data)
            col = f"C{i % 10}"
            ax.scatter(d[:, 0] * k, d[:, 1] / d[:, 2], s=8 + 6 * d[:, 2], color=col, alpha=0.5)
            ax.plot(xs * k, p_correct(xs, f.threshold, f.width, f.lapse), color=col, lw=1.2, label=f.participant)
        ax.axhline(0.5, color="0.6", lw=0.8, ls=":")
        ax.set_title(cond)
        ax.set_xlabel(f"commanded {a.cue} cue [{unit}]")
        ax.set_ylim(0.3, 1.02)
    axes[0][0].set_ylabel("proportion correct")
    axes[0][0].legend(fontsize=7, loc="lower right")
    return fig


def plot_thresholds(a: object):  # noqa: ANN201 - Figure
    """Threshold per condition: each participant's with its 95 % interval, and the mean over participants.

    Parameters
    ----------
    a : study.analysis.StudyAnalysis
        A discrimination analysis; thresholds in the report's unit (N or N·mm).

    Returns
    -------
    matplotlib.figure.Figure
    """
    unit, k = _unit(a)
    fig, ax = subplots(figsize=(1.6 + 1.5 * len(a.conditions), 3.6), constrained_layout=True)
    parts = sorted({f.participant for f in a.fits})
    for ci, cond in enumerate(a.conditions):
        fs = [f for f in a.fits if f.condition == cond]
        for f in fs:
            j = ci + 0.25 * (parts.index(f.participant) / max(1, len(parts) - 1) - 0.5)
            ax.errorbar(j, f.threshold * k, yerr=[[(f.threshold - f.ci[0]) * k], [(f.ci[1] - f.threshold) * k]],
                        fmt="o" if not f.censored else "x", color="0.45", ms=4, lw=0.8, capsize=2)
        if fs:
            ax.plot([ci - 0.2, ci + 0.2], [np.mean([f.threshold for f in fs]) * k] * 2, color="C3", lw=2.5)
    ax.set_xticks(range(len(a.conditions)), a.conditions)
    ax.set_ylabel(f"{a.cue} threshold [{unit}] (commanded)")
    ax.set_title("thresholds per DoF condition (x: beyond the levels)")
    return fig


def plot_manipulation(a: object):  # noqa: ANN201 - Figure
    """Each manipulation metric per condition: participant means and their mean.

    Parameters
    ----------
    a : study.analysis.StudyAnalysis
        A manipulation analysis (its metrics; shown in the report's units, s, N, deg).

    Returns
    -------
    matplotlib.figure.Figure
        2 × 3 panels, one per metric of :data:`study.manipulation.MANIPULATION_METRICS`.
    """
    from origami_haptics.study.manipulation import MANIPULATION_METRICS

    fig, axes = subplots(2, 3, figsize=(11, 6), constrained_layout=True)
    for ax, (col, label, k) in zip(axes.ravel(), MANIPULATION_METRICS):
        for ci, cond in enumerate(a.conditions):
            v = np.array([r[col] for r in a.metrics if r["condition"] == cond and r[col] is not None], dtype=float) * k
            ax.scatter(np.full(v.size, ci), v, color="0.45", s=14)
            if v.size:
                ax.plot([ci - 0.25, ci + 0.25], [np.nanmean(v)] * 2, color="C3", lw=2.5)
        ax.set_xticks(range(len(a.conditions)), a.conditions, fontsize=8)
        ax.set_title(label, fontsize=9)
    return fig
