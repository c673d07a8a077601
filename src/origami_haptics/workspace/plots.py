"""Figures of a :class:`~origami_haptics.workspace.analysis.WorkspaceResult`, in the paper's units (mm, degrees, N, N·mm).

Compute and display stay apart: these functions only read a result and return matplotlib figures.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib
from matplotlib.patches import Rectangle

from origami_haptics._util import figures as _fig
import numpy as np  # noqa: E402

from origami_haptics.workspace.boxes import Box
from origami_haptics.workspace.grid import CONSTRAINT_NAMES, FORCE_COLUMNS

# the result's class is named in docstrings only: the result imports this module in .plot(), so importing it
# here would close a circle

__all__ = ["plot_workspace_3d", "plot_slice", "plot_force_maps", "figures", "save_figures", "plot_force_map"]


def _mm(a: np.ndarray) -> np.ndarray:
    return a * 1e3


def _draw_box(ax, box: Box, color: str, label: str) -> None:  # noqa: ANN001
    lo, hi = _mm(np.array(box.low)), _mm(np.array(box.high))
    for a in range(3):
        for b in (0, 1):
            for c in (0, 1):
                p0 = lo.copy()
                p1 = lo.copy()
                others = [i for i in range(3) if i != a]
                for i, s in zip(others, (b, c)):
                    p0[i] = p1[i] = hi[i] if s else lo[i]
                p0[a], p1[a] = lo[a], hi[a]
                ax.plot(*zip(p0, p1), color=color, lw=1.5, label=label if (a, b, c) == (0, 0, 0) else None)


def plot_workspace_3d(result: Any) -> _fig.Figure:
    """Fig. 5-like view: positions reachable at some θ, the constant-orientation workspace, and the inscribed box.

    Parameters
    ----------
    result : WorkspaceResult
        A grid analysis.

    Returns
    -------
    matplotlib.figure.Figure
        The 3-D figure (axes in mm).
    """
    g = result.grid
    x, y, z = (_mm(g.axis(a)) for a in ("x", "y", "z"))
    X, Y, Z = np.meshgrid(x, y, z, indexing="ij")
    anyth = np.any(result.ok, axis=-1)
    fig = _fig.figure(figsize=(9, 7))
    ax = fig.add_subplot(111, projection="3d")
    # Only the boundary voxels of the reachable set, so that the cloud stays readable.
    inner = anyth.copy()
    for axis in range(3):
        inner[:] &= np.roll(anyth, 1, axis) & np.roll(anyth, -1, axis)
    shell = anyth & ~inner
    ax.scatter(X[shell], Y[shell], Z[shell], s=2, alpha=0.15, color="tab:blue", label="reachable at some θ")
    ax.scatter(X[result.oriented], Y[result.oriented], Z[result.oriented], s=3, alpha=0.5, color="tab:orange",
               label=f"constant orientation ({result.rotation.describe()})")
    if result.box is not None:
        d = [v * 1e3 for v in result.box.dims]
        _draw_box(ax, result.box, "black", f"largest box {d[0]:.1f}×{d[1]:.1f}×{d[2]:.1f} mm")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    ax.set_title(f"Workspace of '{result.model_name}'\n{result.constraints.describe()}", fontsize=9)
    ax.legend(loc="upper left", fontsize=8)
    return fig


def plot_slice(result: Any, z: float, theta: float = 0.0) -> _fig.Figure:
    """x–y slice at height ``z`` [m] and rotation ``theta`` [rad]: which constraint rejects each pose.

    Parameters
    ----------
    result : WorkspaceResult
        A grid analysis.
    z : float
        Height [m] (the nearest grid value is shown).
    theta : float
        Rotation [rad] (the nearest grid value is shown).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (axes in mm).
    """
    g = result.grid
    iz = int(np.argmin(np.abs(g.axis("z") - z)))
    it = int(np.argmin(np.abs(g.axis("theta") - theta)))
    failed = result.failed[:, :, iz, it]
    ok = result.ok[:, :, iz, it]
    # colour code: 0 = passes, k = first failing constraint (in CONSTRAINT_NAMES order) + 1
    code = np.zeros(failed.shape, dtype=int)
    for k in range(len(CONSTRAINT_NAMES) - 1, -1, -1):
        code[(failed >> k) & 1 == 1] = k + 1
    code[ok] = 0
    fig, ax = _fig.subplots(figsize=(7, 6))
    x, y = _mm(g.axis("x")), _mm(g.axis("y"))
    cmap = matplotlib.colormaps["tab10"].resampled(len(CONSTRAINT_NAMES) + 1)
    im = ax.pcolormesh(x, y, code.T, cmap=cmap, vmin=-0.5, vmax=len(CONSTRAINT_NAMES) + 0.5, shading="nearest")
    cb = fig.colorbar(im, ax=ax, ticks=range(len(CONSTRAINT_NAMES) + 1))
    cb.ax.set_yticklabels(["passes"] + [f"fails: {n}" for n in CONSTRAINT_NAMES], fontsize=8)
    if result.box is not None and result.box.low[2] <= g.axis("z")[iz] <= result.box.high[2]:
        lo, hi = _mm(np.array(result.box.low)), _mm(np.array(result.box.high))
        ax.add_patch(Rectangle((lo[0], lo[1]), hi[0] - lo[0], hi[1] - lo[1], fill=False, lw=2, color="black",
                                   label="largest box"))
        ax.legend(loc="upper right", fontsize=8)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_aspect("equal")
    ax.set_title(f"slice z = {g.axis('z')[iz] * 1e3:.1f} mm, θ = {math.degrees(g.axis('theta')[it]):.1f}°", fontsize=10)
    return fig


def plot_force_maps(result: Any, z: float, theta: float = 0.0) -> _fig.Figure:
    """Force-capability maps over x–y at height ``z``: max force along +x, +y, +z, in every direction, and max Mz.

    Parameters
    ----------
    result : WorkspaceResult
        A grid analysis.
    z : float
        Height [m] (the nearest grid value is shown).
    theta : float
        Rotation [rad] (the nearest grid value is shown).

    Returns
    -------
    matplotlib.figure.Figure
        Five maps (axes in mm; forces in N, torque in N·mm).
    """
    g = result.grid
    iz = int(np.argmin(np.abs(g.axis("z") - z)))
    it = int(np.argmin(np.abs(g.axis("theta") - theta)))
    x, y = _mm(g.axis("x")), _mm(g.axis("y"))
    panels = [("F+x", "N"), ("F+y", "N"), ("F+z", "N"), ("F_any", "N"), ("Mz+", "N·mm")]
    fig, axes = _fig.subplots(1, len(panels), figsize=(4 * len(panels), 3.8), constrained_layout=True)
    for ax, (name, unit) in zip(axes, panels):
        j = FORCE_COLUMNS.index(name)
        data = np.where(result.ok[:, :, iz, it], result.forces[:, :, iz, it, j], np.nan)
        if unit == "N·mm":
            data = data * 1e3
        im = ax.pcolormesh(x, y, data.T, shading="nearest", cmap="viridis")
        fig.colorbar(im, ax=ax, label=f"{name} [{unit}]")
        ax.set_aspect("equal")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_title(name if name != "F_any" else "any direction", fontsize=10)
    fig.suptitle(
        f"force capability ({result.constraints.force_limit}), z = {g.axis('z')[iz] * 1e3:.1f} mm, "
        f"θ = {math.degrees(g.axis('theta')[it]):.1f}°",
        fontsize=10,
    )
    return fig


def save_figures(result: Any, out_dir: Path, z: float | None = None, theta: float = 0.0) -> list[Path]:
    """Write the 3-D view, a slice and the force maps as PNG into ``out_dir``; returns the paths.

    Parameters
    ----------
    result : WorkspaceResult
        A grid analysis.
    out_dir : Path
        Output folder (created if missing).
    z : float, optional
        Height of the slice and maps [m] (default: the neutral pose's).
    theta : float
        Rotation of the slice and maps [rad].

    Returns
    -------
    list of Path
        ``workspace_3d.png``, ``workspace_slice.png`` and ``force_maps.png`` in ``out_dir``.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in figures(result, z, theta).items():
        p = out_dir / f"{name}.png"
        fig.savefig(p, dpi=110)
        paths.append(p)
    return paths


def figures(result: Any, z: float | None = None, theta: float = 0.0) -> dict:
    """The 3-D view, a slice and the force maps of ``result`` (what :func:`save_figures` writes).

    Parameters
    ----------
    result : WorkspaceResult
        A grid analysis.
    z : float, optional
        Height of the slice and maps [m] (default: the neutral pose's).
    theta : float
        Rotation of the slice and maps [rad].

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        ``"workspace_3d"``, ``"workspace_slice"`` and ``"force_maps"``.
    """
    zc = z if z is not None else float(result.neutral_pose[2])
    return {"workspace_3d": plot_workspace_3d(result), "workspace_slice": plot_slice(result, zc, theta),
            "force_maps": plot_force_maps(result, zc, theta)}


def plot_force_map(fm: Any) -> _fig.Figure:
    """Force-capability maps over x–y at one height (a :class:`~origami_haptics.workspace.force_map.ForceMap`): F+x,
    F+y, F+z [N], Mz+ [N·mm].

    Parameters
    ----------
    fm : ForceMap
        The maps.

    Returns
    -------
    matplotlib.figure.Figure
        Four panels over x–y [mm].
    """
    x, y = np.asarray(fm.x) * 1e3, np.asarray(fm.y) * 1e3
    panels = (("F+x", "N", 1.0), ("F+y", "N", 1.0), ("F+z", "N", 1.0), ("Mz+", "N·mm", 1e3))
    fig, axes = _fig.subplots(1, 4, figsize=(16, 3.9), constrained_layout=True)
    for ax, (name, unit, scale) in zip(axes, panels):
        im = ax.pcolormesh(x, y, np.asarray(fm.maps[name]).T * scale, shading="nearest", cmap="viridis")
        fig.colorbar(im, ax=ax, label=f"{name} [{unit}]")
        ax.set_aspect("equal")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_title(name, fontsize=10)
    kind = "friction-aware" if fm.friction else "frictionless"
    fig.suptitle(f"force capability ({kind}, combined continuous limits) at z = {fm.z * 1e3:.1f} mm, "
                 f"θ = {math.degrees(fm.theta):.0f}° (the neutral pose's height)", fontsize=10)
    return fig
