"""Figures of the VR demos (paper Figs. 6 and 7): wrench against time with the phases marked, and scene snapshots."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from matplotlib.patches import Circle, Polygon
import numpy as np

from origami_haptics._util import figures as _fig

__all__ = ["plot_demo", "plot_snapshots", "save_demo_figures"]


def plot_demo(result: Any) -> _fig.Figure:
    """Desired Fx, Fy, Fz [N] and torque [N·mm] against time, achieved dashed, phases shaded.

    Parameters
    ----------
    result : DemoResult
        The demo run (SI units).

    Returns
    -------
    matplotlib.figure.Figure
        Force and torque axes.
    """
    fig, (af, at) = _fig.subplots(2, 1, figsize=(10, 6), sharex=True)
    t = result.t
    for j, name in enumerate(("Fx", "Fy", "Fz")):
        (ln,) = af.plot(t, result.desired[:, j], label=f"{name} desired")
        af.plot(t, result.achieved[:, j], "--", color=ln.get_color(), lw=1, label=f"{name} achieved")
    at.plot(t, result.desired[:, 3] * 1e3, color="tab:red", label="Mz desired")
    at.plot(t, result.achieved[:, 3] * 1e3, "--", color="tab:red", lw=1, label="Mz achieved")
    for ax in (af, at):
        for k, (a, b, label) in enumerate(result.phases):
            ax.axvspan(a, b, color="grey", alpha=0.08 if k % 2 else 0.16)
            if ax is af:
                ax.text((a + b) / 2, 1.02, label, transform=ax.get_xaxis_transform(), ha="center", fontsize=8)
        for ts, _ in result.snapshots:
            ax.axvline(ts, color="grey", ls=":", lw=1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=3, loc="upper right")
    af.set_ylabel("force on finger [N]")
    at.set_ylabel("torque on finger [N·mm]")
    at.set_xlabel("time [s]")
    fig.suptitle(f"demo '{result.name}': rendered wrench (device frame) and what the simulated device achieves", fontsize=10)
    fig.tight_layout()
    return fig


def _outline(centre: np.ndarray, R: np.ndarray, half: np.ndarray, axes: tuple[int, int]) -> np.ndarray:
    """The outline (convex hull of the projected corners) of a box in the view plane spanned by ``axes``."""
    from scipy.spatial import ConvexHull

    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    pts = (centre + (signs * half) @ R.T)[:, list(axes)]
    return pts[ConvexHull(pts).vertices]


def _rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _thumb_positions(result: Any) -> np.ndarray | None:
    """The thumb's centre per tick for the pick demo, or None for other demos. The result does not record the
    thumb; the script moves it as the index finger's mirror image about the block's mid-plane (y = block y), so
    the index finger's proxy mirrored there is where the thumb's proxy sits, outside the block's −y face."""
    if result.block_pose is None or result.name != "pick":
        return None
    thumb = result.proxy.copy()
    thumb[:, 1] = 2 * result.block_pose[:, 1] - result.proxy[:, 1]
    return thumb


def _draw_scene(ax: Any, result: Any, k: int, axes: tuple[int, int], objs: list, block: Any, thumb: np.ndarray | None,
                pts: list) -> None:
    from origami_haptics.haptics.rendering import Box, Plane

    for o in objs:
        if isinstance(o, Box):
            poly = _outline(np.array(o.centre), o.R, np.array(o.half_extents), axes) * 1e3
            ax.add_patch(Polygon(poly, color="tab:blue", alpha=0.5))
            pts.append(poly)
        elif isinstance(o, Plane):
            ax.axhline(float(np.dot(o.point, o.normal)) * 1e3, color="0.4", lw=1.5)
    if block is not None:
        c, phi = result.block_pose[k, :3], result.block_pose[k, 3]
        poly = _outline(c, _rot_y(phi), np.array(block.half_extents), axes) * 1e3
        ax.add_patch(Polygon(poly, color="tab:green", alpha=0.6))
        pts.append(poly)
    r = result.radius * 1e3
    p = result.proxy[k, list(axes)] * 1e3
    f = result.finger[k, list(axes)] * 1e3
    # the finger is drawn where the user sees it (the god-object proxy, on the surface); the tracked position,
    # which sinks into the virtual object by the rendered depth, is the thin dashed circle
    ax.add_patch(Circle(tuple(p), r, color="tab:orange", alpha=0.85, lw=0))
    ax.add_patch(Circle(tuple(f), r, fill=False, color="black", ls="--", lw=0.8))
    if thumb is not None:
        ax.add_patch(Circle(tuple(thumb[k, list(axes)] * 1e3), r, color="tab:purple", alpha=0.85, lw=0))


def plot_snapshots(result: Any) -> _fig.Figure:
    """The scene at the marked instants. Surface demo: side view y–z. Pick demo: two rows, front view x–z (the
    block's turn in the grasp shows) and side view y–z (index finger on +y, thumb on −y, both outside the block).
    The fingertips are drawn at their god-object proxies (solid); the tracked fingertip is dashed.

    Parameters
    ----------
    result : DemoResult
        The demo run (SI units; drawn in mm).

    Returns
    -------
    matplotlib.figure.Figure
        One panel per snapshot and view.
    """
    dynamic = result.block_pose is not None
    views = [(0, 2), (1, 2)] if dynamic else [(1, 2)]
    names = "xyz"
    m = len(result.snapshots)
    ncol = min(m, 5)
    nrow_per_view = int(math.ceil(m / ncol))
    nrows = nrow_per_view * len(views)
    fig, axs = _fig.subplots(nrows, ncol, figsize=(3.4 * ncol, 3.3 * nrows), squeeze=False)
    objs = list(result.scene.objects)
    block = objs.pop() if dynamic else None  # the world's scene lists the bodies after the grounded objects
    thumb = _thumb_positions(result)
    for v, axes in enumerate(views):
        pts = [result.proxy[:, list(axes)] * 1e3]
        if thumb is not None and axes[0] == 1:
            pts.append(thumb[:, list(axes)] * 1e3)
        used = []
        for n, (ts, label) in enumerate(result.snapshots):
            ax = axs[v * nrow_per_view + n // ncol, n % ncol]
            k = int(np.argmin(np.abs(result.t - ts)))
            _draw_scene(ax, result, k, axes, objs, block, thumb if axes[0] == 1 else None, pts)
            ax.set_aspect("equal")
            ax.set_title(f"{ts:.1f} s: {label}", fontsize=9)
            ax.set_xlabel(f"{names[axes[0]]} [mm]", fontsize=8)
            ax.set_ylabel(f"{names[axes[1]]} [mm]", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.locator_params(nbins=4)
            used.append(ax)
        allp = np.vstack(pts)
        r = result.radius * 1e3
        lo, hi = allp.min(axis=0) - r - 2, allp.max(axis=0) + r + 2
        lo[1] = max(lo[1], -10.0)  # the ground, not the depth of a grounded block far below
        for ax in used:
            ax.set_xlim(max(lo[0], -60.0), min(hi[0], 60.0))
            ax.set_ylim(lo[1], hi[1])
    for n in range(m, nrow_per_view * ncol):
        for v in range(len(views)):
            axs[v * nrow_per_view + n // ncol, n % ncol].set_visible(False)
    what = ("block (green); index finger (orange, on +y) and thumb (purple, on −y) at their proxies; top row front "
            "view x–z, bottom row side view y–z" if dynamic else "index finger (orange) at its proxy")
    fig.suptitle(f"{what}; tracked fingertip dashed", fontsize=9)
    fig.tight_layout()
    return fig


def save_demo_figures(result: Any, out_dir: Path) -> list[Path]:
    """Save the wrench figure and the snapshots of a demo as PNG files (``demo_<name>.png``, ``..._snapshots.png``).

    Parameters
    ----------
    result : DemoResult
        The demo run.
    out_dir : pathlib.Path
        Directory (created if missing).

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in ((f"demo_{result.name}.png", plot_demo(result)), (f"demo_{result.name}_snapshots.png", plot_snapshots(result))):
        p = out_dir / name
        fig.savefig(p, dpi=110)
        paths.append(p)
    return paths
