"""Figures of the VR demos (paper Figs. 6 and 7): wrench against time with the phases marked, and scene snapshots."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

if TYPE_CHECKING:
    from .demos import DemoResult

__all__ = ["plot_demo", "plot_snapshots", "save_demo_figures"]


def plot_demo(result: "DemoResult") -> plt.Figure:
    """Desired Fx, Fy, Fz [N] and torque [N·mm] against time, achieved dashed, phases shaded."""
    fig, (af, at) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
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


def plot_snapshots(result: "DemoResult") -> plt.Figure:
    """The scene at the marked instants: objects (side view y–z), the fingertip sphere and its proxy."""
    m = len(result.snapshots)
    fig, axes = plt.subplots(1, m, figsize=(2.4 * m, 2.8), sharey=True)
    for ax, (ts, label) in zip(np.atleast_1d(axes), result.snapshots):
        k = int(np.argmin(np.abs(result.t - ts)))
        for o in result.scene.objects:
            if hasattr(o, "half_extents"):
                c, h = np.array(o.centre) * 1e3, np.array(o.half_extents) * 1e3
                ax.add_patch(plt.Rectangle((c[1] - h[1], c[2] - h[2]), 2 * h[1], 2 * h[2], color="tab:blue", alpha=0.5))
        f = result.finger[k] * 1e3
        p = result.proxy[k] * 1e3
        ax.add_patch(plt.Circle((f[1], f[2]), result.radius * 1e3, fill=False, color="tab:orange", lw=1.5))
        ax.add_patch(plt.Circle((p[1], p[2]), result.radius * 1e3, fill=False, color="black", ls="--", lw=1))
        ax.set_xlim(-25, 25)
        ax.set_ylim(-10, 30)
        ax.set_aspect("equal")
        ax.set_title(f"{ts:.1f} s: {label}", fontsize=8)
        ax.set_xlabel("y [mm]")
    np.atleast_1d(axes)[0].set_ylabel("z [mm]")
    fig.suptitle("finger (orange) and god-object proxy (dashed)", fontsize=9)
    fig.tight_layout()
    return fig


def save_demo_figures(result: "DemoResult", out_dir: Path) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in ((f"demo_{result.name}.png", plot_demo(result)), (f"demo_{result.name}_snapshots.png", plot_snapshots(result))):
        p = out_dir / name
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths
