"""Figures of a design results folder: the Pareto front, parallel coordinates, and the best designs' workspaces.

Compute stays in :mod:`origami_haptics.design.results`; these functions read a :class:`Results` and return
matplotlib figures (paper units: mm, cm³, N, N·mm).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from origami_haptics._util import figures as _fig
from origami_haptics.design.objectives import DISPLAY
from origami_haptics.design.front import best_model, objective_matrix, pareto_mask

__all__ = ["plot_pareto", "plot_parallel", "best_workspace_result", "save_design_figures"]

_SHOW = DISPLAY  # scale and unit of each objective (design.objectives owns the table)


def _label(name: str) -> str:
    return f"{name} [{_SHOW[name][1]}]"


def _col(df: Any, name: str) -> np.ndarray:
    return df[name].to_numpy(dtype=float) * _SHOW[name][0]


def _sense(res: Any, name: str) -> int:
    """+1 where a larger value is better (a "-" objective), −1 where smaller is, 0 where ``name`` is no objective."""
    for o in res.space.objectives:
        if o.lstrip("-") == name:
            return 1 if o.startswith("-") else -1
    return 0


def _param_display(res: Any, name: str) -> tuple[float, str]:
    """Scale and unit in which a design parameter is shown (m → mm, rad → °)."""
    from origami_haptics.design.space import parameter_unit

    unit = parameter_unit(name, res.space.base)
    return {"m": (1e3, "mm"), "rad": (180 / math.pi, "°")}.get(unit, (1.0, unit))


def plot_pareto(res: Any, x: str = "base_size", y: str = "box_volume", colour: str = "min_shear",
                reference: dict | None = None, reference_label: str = "") -> _fig.Figure:
    """Feasible designs and the Pareto front (of all the space's objectives) in the ``x``–``y`` plane; the paper's
    design is marked (or named as infeasible, with its reason). ``reference``: a further result row drawn as a
    hollow star (e.g. the paper's design at its own ±30° when it cannot reach the space's rotation).

    Parameters
    ----------
    res : Results
        The results folder read back.
    x, y, colour : str
        Objective names of the axes and the colour scale (shown in mm, cm³, N, N·mm, ...).
    reference : dict, optional
        A further result row (SI units).
    reference_label : str
        Legend label of ``reference`` (default "reference").

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    df = res.table
    fig, ax = _fig.subplots(figsize=(9, 6.5))
    ok = (df["status"] == "ok").to_numpy()
    feas, front = res.feasible, res.front
    front_label = f"Pareto front of {len(res.space.objectives)} objectives"
    if not feas.any() and ok.any():
        # no design meets the thresholds: show the front of those that evaluate in the two plotted objectives
        # (with four objectives nearly every design is on the front), and say so
        sense = {o.lstrip("-"): o for o in res.space.objectives}
        F = objective_matrix(df[ok], (sense.get(x, x), sense.get(y, "-" + y)))
        good = np.all(np.isfinite(F), axis=1)
        front = np.zeros(len(df), dtype=bool)
        front[np.flatnonzero(ok)[good][pareto_mask(F[good])]] = True
        feas = ok
        front_label = f"front of ({x}, {y}) of the designs that evaluate; none meets the thresholds"
    else:
        ax.scatter(_col(df[ok & ~feas], x), _col(df[ok & ~feas], y), s=6, color="0.8", label="below the thresholds")
    sc = ax.scatter(_col(df[feas], x), _col(df[feas], y), s=10, c=_col(df[feas], colour),
                    cmap="viridis", label="feasible" if feas is res.feasible else "evaluated")
    if feas.any():
        fig.colorbar(sc, ax=ax, label=_label(colour))
    f = df[front]
    order = np.argsort(_col(f, x))
    ax.plot(_col(f, x)[order], _col(f, y)[order], "o", mfc="none", mec="crimson", ms=8, label=front_label)
    paper = res.paper_row()
    if paper is not None:
        if paper["status"] == "ok":
            ax.plot(paper[x] * _SHOW[x][0], paper[y] * _SHOW[y][0], "r*", ms=16, zorder=5, label="paper's design")
        else:
            # below the axes, where no point can hide it
            fig.text(0.01, 0.01, f"paper's design here: {paper['status']} ({paper['reason'][:110]}…)", fontsize=7,
                     color="crimson", ha="left", va="bottom")
    if reference is not None and reference.get("status") == "ok":
        ax.plot(reference[x] * _SHOW[x][0], reference[y] * _SHOW[y][0], "*", mfc="none", mec="red", ms=18, mew=2, zorder=5,
                label=reference_label or "reference")
    arrow = {(1, "x"): "  → better", (-1, "x"): "  ← better", (1, "y"): "  ↑ better", (-1, "y"): "  ↓ better"}
    ax.set_xlabel(_label(x) + arrow.get((_sense(res, x), "x"), ""))
    ax.set_ylabel(_label(y) + arrow.get((_sense(res, y), "y"), ""))
    r = res.space.requirement
    ax.set_title(f"space '{res.space.name}': ±{r.rotation_deg:g}° at the tactor, ≥ {r.min_shear_N:g} N shear, "
                 f"≥ {r.min_normal_N:g} N normal{' (friction-aware)' if r.friction else ''}"
                 + (f", ≥ {r.min_speed_mm_s:g} mm/s" if r.min_speed_mm_s > 0 else "") + f" ({len(df):,} designs)",
                 fontsize=9)
    ax.legend(fontsize=8, loc="upper left", framealpha=0.6)
    return fig


def plot_parallel(res: Any, max_lines: int = 2000, reference: dict | None = None,
                  reference_label: str = "") -> _fig.Figure:
    """Parallel coordinates of the free parameters and the objectives in display units (mm, °, cm³, N, N·mm, ...):
    evaluated designs grey, the front blue, the paper's design red. Every objective axis is turned so that up is
    better (marked "↑ better"; a minimised objective's axis runs downwards), and every axis spans the shown designs
    and the paper's design, so that the paper's line is always inside the axes.

    Parameters
    ----------
    res : Results
        The results folder read back.
    max_lines : int
        Most evaluated designs drawn (a random sample beyond).
    reference : dict, optional
        A further result row drawn dashed (e.g. the paper's design at its own ±30° when it cannot reach the
        space's rotation, so that its objectives show too).
    reference_label : str
        Its legend label.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    df = res.table
    params = [f"p:{p.name}" for p in res.space.free]
    objs = [o.lstrip("-") for o in res.space.objectives]
    names = params + objs
    scale = np.array([_param_display(res, n[2:])[0] for n in params] + [_SHOW[n][0] for n in objs])
    units = [_param_display(res, n[2:])[1] for n in params] + [_SHOW[n][1] for n in objs]
    up = np.array([1] * len(params) + [(_sense(res, n) or 1) for n in objs], dtype=float)
    ok = (df["status"] == "ok").to_numpy()
    sub = df[ok]
    if len(sub) > max_lines:
        sub = sub.sample(max_lines, random_state=0)
    fig, ax = _fig.subplots(figsize=(max(8, 1.6 * len(names)), 5))
    data = sub[names].to_numpy(dtype=float) * scale
    paper = res.paper_row()
    pv = None if paper is None else np.array([paper.get(n, math.nan) for n in names], dtype=float) * scale
    rv = None if reference is None or reference.get("status") != "ok" else \
        np.array([reference.get(n, math.nan) for n in names], dtype=float) * scale
    every = np.vstack([data] + [v[None, :] for v in (pv, rv) if v is not None])
    with np.errstate(all="ignore"):
        lo = np.nanmin(every, axis=0) if len(every) else np.zeros(len(names))
        hi = np.nanmax(every, axis=0) if len(every) else np.ones(len(names))
    lo, hi = np.nan_to_num(lo, nan=0.0), np.nan_to_num(hi, nan=1.0)
    span = np.where(hi > lo, hi - lo, 1.0)

    def norm(v: np.ndarray) -> np.ndarray:
        t = (v - lo) / span
        return np.where(up > 0, t, 1.0 - t)

    xs = np.arange(len(names))
    for row in norm(data):
        ax.plot(xs, row, color="0.75", lw=0.4, alpha=0.5)
    for row in norm(df[res.front][names].to_numpy(dtype=float) * scale):
        ax.plot(xs, row, color="tab:blue", lw=1.2, alpha=0.8)
    if pv is not None:
        ax.plot(xs, norm(pv), color="crimson", lw=2.5, label="paper's design"
                + ("" if paper["status"] == "ok" else f" ({paper['status']}: objectives missing)"))
    if rv is not None:
        ax.plot(xs, norm(rv), color="crimson", lw=1.8, ls="--", label=reference_label or "reference")
    if pv is not None or rv is not None:
        ax.legend(fontsize=8, loc="upper right", framealpha=0.9)
    short = [{"ratio": "gear ratio N", "rotation_amplification": "r = θ_tactor/θ_plate"}.get(k, k)
             for k in (n.replace("p:", "").split(".", 1)[-1] for n in names)]
    ax.set_xticks(xs)
    ax.set_xticklabels([f"{n} [{u}]" + ("\n↑ better" if k >= len(params) else "") for k, (n, u) in
                        enumerate(zip(short, units))], rotation=30, ha="right", fontsize=8)
    for k in xs:
        ax.axvline(k, color="k", lw=0.5)
        bottom, top = (lo[k], hi[k]) if up[k] > 0 else (hi[k], lo[k])
        ax.text(k, -0.06, f"{bottom:.3g}", ha="center", va="top", fontsize=6)
        ax.text(k, 1.03, f"{top:.3g}", ha="center", va="bottom", fontsize=6)
    ax.set_ylim(-0.12, 1.1)
    ax.set_yticks([])
    ax.set_title("parallel coordinates (display units; grey: evaluated, blue: Pareto front, red: the paper's design; "
                 "objectives: up is better)", fontsize=9)
    fig.tight_layout()
    return fig


def best_workspace_result(res: Any, row: dict[str, Any]):  # noqa: ANN201 - a WorkspaceResult
    """Full workspace analysis of one design on its requirement's grid (the figures of ``ohd workspace``).

    Parameters
    ----------
    res : Results
        The results folder read back.
    row : dict
        The design's result row.

    Returns
    -------
    WorkspaceResult
        The analysis of the design's model with its rotation amplification r (θ of the tactor, the plate's θ limit
        kept) over the requirement's tactor θ range.
    """
    import dataclasses

    from origami_haptics.design.evaluate import design_analysis_settings
    from origami_haptics.workspace.analysis import analyse_workspace
    from origami_haptics.workspace.convergence import theta_axis_for
    from origami_haptics.workspace.grid import GridSpec, RotationRequirement

    plate, extra = best_model(res.space, row)
    r = extra["transmission.rotation_amplification"]
    model = dataclasses.replace(plate, geometry=dataclasses.replace(plate.geometry, rotation_amplification=r))
    cfg = design_analysis_settings(res.space, extra)
    half = res.space.requirement.rotation_deg * math.pi / 180
    cfg["rotation"] = RotationRequirement(mode="range", low=-half, high=half)  # the tactor's, as pose θ now is
    cfg["theta_step"] = cfg["theta_step"] * r
    tg = theta_axis_for(cfg["rotation"], cfg["constraints"], cfg["theta_step"])
    s = cfg["step"]
    axes = {a: (lo, lo + int(round((hi - lo) / s)) * s, int(round((hi - lo) / s)) + 1)
            for a, (lo, hi) in zip("xyz", cfg["bounds"])}
    grid = GridSpec(theta=tg.theta, **axes)
    return analyse_workspace(model, grid, cfg["constraints"], cfg["rotation"])


def save_design_figures(res: Any, out: str | Path, k: int = 3, workspaces: bool = True,
                        reference: dict | None = None, reference_label: str = "",
                        axes: tuple[str, str] = ("base_size", "box_volume")) -> list[Path]:
    """Write pareto.png, parallel.png, the interactive explore.html and, for the ``k`` best designs, their workspace
    figures into ``out``.

    Parameters
    ----------
    res : Results
        The results folder read back.
    out : str or Path
        Output folder (created if missing).
    k : int
        Number of best designs.
    workspaces : bool
        Also run each best design's full workspace analysis and save its figures.
    reference, reference_label
        As in :func:`plot_pareto`.
    axes : (str, str)
        The Pareto plot's x and y objectives.

    Returns
    -------
    list of Path
        The files written.
    """
    o = Path(out)
    o.mkdir(parents=True, exist_ok=True)
    paths = [_fig.save(plot_pareto(res, x=axes[0], y=axes[1], reference=reference, reference_label=reference_label),
                       o / "pareto.png"),
             _fig.save(plot_parallel(res, reference=reference, reference_label=reference_label), o / "parallel.png")]
    from origami_haptics.design.interactive import write_interactive

    paths.append(write_interactive(res, o / "explore.html", axes))
    if workspaces:
        for row in res.best(k):
            if row["status"] == "ok":
                paths += best_workspace_result(res, row).save_figures(o / f"best-{row['design_id']}")
    return paths
