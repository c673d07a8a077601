"""An interactive page of a results folder (plotly): the Pareto plot with every design's id, parameters and
objectives on hover, and the parallel coordinates with brushable axes, in the display units of the PNG figures.

The page is one self-contained HTML file (plotly.js embedded: it opens offline, nothing is fetched). Compute stays
in :mod:`origami_haptics.design.results`; this module only draws a :class:`~origami_haptics.design.results.Results`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from origami_haptics.design.objectives import DISPLAY

__all__ = ["write_interactive"]


def write_interactive(res: Any, path: str | Path, axes: tuple[str, str] = ("base_size", "box_volume")) -> Path:
    """Write the interactive Pareto and parallel-coordinates page of ``res`` to ``path``.

    Parameters
    ----------
    res : Results
        The results folder read back.
    path : str or Path
        The HTML file to write.
    axes : (str, str)
        Objectives on the Pareto plot's x and y axes.

    Returns
    -------
    Path
        The file written.
    """
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    from origami_haptics.design.space import parameter_unit

    df = res.table
    ok = (df["status"] == "ok").to_numpy()
    sense = {o.lstrip("-"): (1 if o.startswith("-") else -1) for o in res.space.objectives}
    x, y = axes

    def shown(name: str, values: np.ndarray) -> tuple[np.ndarray, str]:
        if name.startswith("p:"):
            unit = parameter_unit(name[2:], res.space.base)
            scale, u = {"m": (1e3, "mm"), "rad": (180 / math.pi, "°")}.get(unit, (1.0, unit))
            return values * scale, f"{name[2:].split('.', 1)[-1]} [{u}]"
        better = {1: " ↑ better", -1: " ↓ better"}.get(sense.get(name, 0), "")
        return values * DISPLAY[name][0], f"{name} [{DISPLAY[name][1]}]{better}"

    fig = make_subplots(rows=2, cols=1, row_heights=[0.55, 0.45], vertical_spacing=0.12,
                        specs=[[{"type": "xy"}], [{"type": "domain"}]])
    text = [f"{r['design_id']}<br>" + "<br>".join(f"{k[2:]}: {r[k]:.5g}" for k in r if k.startswith("p:"))
            for r in df.to_dict("records")]
    for mask, name, colour in ((ok & ~res.feasible, "below the thresholds", "lightgrey"),
                               (res.feasible & ~res.front, "feasible", "steelblue"),
                               (res.front, "Pareto front", "crimson")):
        xs, xl = shown(x, df[x].to_numpy(dtype=float)[mask])
        ys, yl = shown(y, df[y].to_numpy(dtype=float)[mask])
        fig.add_trace(go.Scatter(x=xs, y=ys, mode="markers", name=name, marker={"color": colour, "size": 6},
                                 text=[t for t, m in zip(text, mask) if m], hoverinfo="text+x+y"), row=1, col=1)
    paper = res.paper_row()
    if paper is not None and paper["status"] == "ok":
        px, _ = shown(x, np.array([paper[x]], dtype=float))
        py, _ = shown(y, np.array([paper[y]], dtype=float))
        fig.add_trace(go.Scatter(x=px, y=py, mode="markers", name="paper's design",
                                 marker={"symbol": "star", "size": 16, "color": "red"}), row=1, col=1)
    fig.update_xaxes(title_text=shown(x, np.zeros(0))[1], row=1, col=1)
    fig.update_yaxes(title_text=shown(y, np.zeros(0))[1], row=1, col=1)
    names = [f"p:{p.name}" for p in res.space.free] + [o.lstrip("-") for o in res.space.objectives]
    sub = df[ok]
    dims = []
    for n in names:
        v, label = shown(n, sub[n].to_numpy(dtype=float))
        dims.append({"label": label, "values": v})
    colour = res.front[ok].astype(float)
    fig.add_trace(go.Parcoords(dimensions=dims, line={"color": colour, "colorscale": [[0, "lightgrey"], [1, "crimson"]]},
                               domain={"y": [0.0, 0.38]}))
    r = res.space.requirement
    fig.update_layout(title=f"space '{res.space.name}': ±{r.rotation_deg:g}° at the tactor, ≥ {r.min_shear_N:g} N "
                            f"shear, ≥ {r.min_normal_N:g} N normal ({len(df):,} designs; red: Pareto front)",
                      height=1000)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.write_html(p, include_plotlyjs=True, full_html=True)
    return p
