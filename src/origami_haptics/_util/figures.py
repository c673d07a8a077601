"""Figure helpers shared by every plotting module.

Figures are made with matplotlib's object-oriented API (:class:`matplotlib.figure.Figure`), never through pyplot's
global state: the package never switches the user's backend (no ``matplotlib.use``), a figure made here needs no
display, and nothing leaks when it is not closed. In Jupyter a returned figure still shows inline.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

__all__ = ["Figure", "subplots", "figure", "save", "finish_time_axes"]


def figure(**kwargs: Any) -> Figure:
    """A new figure, without pyplot.

    Parameters
    ----------
    **kwargs
        Passed to :class:`matplotlib.figure.Figure`, e.g. ``figsize=(w, h)`` [inch].

    Returns
    -------
    matplotlib.figure.Figure
    """
    return Figure(**kwargs)


def subplots(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float] | None = None,
             constrained_layout: bool = False, **kwargs: Any) -> tuple[Figure, Any]:
    """A figure and its axes, like ``pyplot.subplots`` but without pyplot's global state.

    Parameters
    ----------
    nrows, ncols : int
        Grid of axes.
    figsize : tuple of float, optional
        (width, height) [inch].
    constrained_layout : bool
        Use matplotlib's constrained layout.
    **kwargs
        Passed to :meth:`matplotlib.figure.Figure.subplots` (``sharex``, ``subplot_kw`` ...).

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : matplotlib.axes.Axes or numpy.ndarray of them
    """
    fig = Figure(figsize=figsize, constrained_layout=constrained_layout)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def save(fig: Figure, path: str | Path, *, dpi: int = 110) -> Path:
    """Write ``fig`` to ``path`` (format from the suffix).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or Path
        Output file; its suffix chooses the format (.png, .pdf, .svg).
    dpi : int
        Resolution of raster formats [dots per inch].

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    return path


def finish_time_axes(fig: Figure, axes: Any, ylabels: Any) -> None:
    """Labels, legends and grids of a stack of time plots.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (laid out tightly at the end).
    axes : sequence of matplotlib.axes.Axes
        The stacked axes, top to bottom; the last gets the time label [s].
    ylabels : sequence of str
        One y label per axes (with its unit).
    """
    for a, lab in zip(axes, ylabels):
        a.set_ylabel(lab)
        a.legend(fontsize=8, ncol=4)
        a.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
