"""Force capability over an x–y slice at one height: the dense map of paper Fig. 5's force panels, as a result object
(the numbers here, the figure in :func:`workspace.plots.plot_force_map`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics.errors import InputError
from origami_haptics.mechanism import kinematics as kin
from origami_haptics.mechanism.statics import force_capability

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["ForceMap", "force_map", "MAP_COLUMNS"]

#: The capabilities mapped: F+x, F+y, F+z [N], Mz+ [N·m] (combined continuous limits).
MAP_COLUMNS = ("F+x", "F+y", "F+z", "Mz+")


@dataclass(frozen=True)
class ForceMap:
    """Force capability on an n × n grid over x–y at height ``z``.

    Attributes
    ----------
    x, y : numpy.ndarray, shape (n,)
        Grid coordinates [m].
    z, theta : float
        Height [m] and rotation [rad] of the slice.
    friction : bool
        Friction-aware capability (joint friction subtracted) or frictionless.
    maps : dict of str to numpy.ndarray, shape (n, n)
        ``MAP_COLUMNS`` → capability, indexed [i_x, i_y] ([N], Mz+ [N·m]); NaN where a pose is unreachable.
    """

    x: np.ndarray
    y: np.ndarray
    z: float
    theta: float
    friction: bool
    maps: dict

    def to_dict(self) -> dict:
        """JSON-ready, in the paper's units (mm, degrees, N, N·mm; unreachable poses as None).

        Returns
        -------
        dict
            ``x_mm``, ``y_mm``, ``z_mm``, ``theta_deg``, ``friction`` and ``maps`` (column → rows of values, Mz+ in
            N·mm), and per column its ``min`` / ``max`` over the reachable poses.
        """
        def clean(a: np.ndarray) -> list:
            return [[None if not math.isfinite(v) else float(v) for v in row] for row in a.tolist()]

        scale = {"Mz+": 1e3}
        maps = {k: np.asarray(v) * scale.get(k, 1.0) for k, v in self.maps.items()}
        return {"x_mm": (self.x * 1e3).tolist(), "y_mm": (self.y * 1e3).tolist(), "z_mm": self.z * 1e3,
                "theta_deg": math.degrees(self.theta), "friction": self.friction,
                "units": {k: ("N·mm" if k == "Mz+" else "N") for k in maps},
                "maps": {k: clean(v) for k, v in maps.items()},
                "range": {k: {"min": float(np.nanmin(v)), "max": float(np.nanmax(v))} if np.isfinite(v).any()
                          else None for k, v in maps.items()}}

    def plot(self):  # noqa: ANN201 - matplotlib figure
        """The four maps side by side (:func:`workspace.plots.plot_force_map`).

        Returns
        -------
        matplotlib.figure.Figure
            F+x, F+y, F+z [N] and Mz+ [N·mm] over x–y [mm].
        """
        from origami_haptics.workspace.plots import plot_force_map

        return plot_force_map(self)


def force_map(model: "DeviceModel", z: float, *, theta: float = 0.0, half_extent: float = 0.006, n: int = 25,
              friction: bool = True) -> ForceMap:
    """Force capability over an n × n x–y grid of ±``half_extent`` at height ``z``: F+x, F+y, F+z, Mz+ with the
    combined continuous limits (friction-aware by default), NaN where a pose is unreachable.

    Parameters
    ----------
    model : DeviceModel
        The device.
    z : float
        Height of the slice [m].
    theta : float
        Rotation of the slice [rad].
    half_extent : float
        Half side of the square grid [m], > 0.
    n : int
        Grid points per side, ≥ 2.
    friction : bool
        Subtract the joints' friction from the motor torque (the measured capability) or not.

    Returns
    -------
    ForceMap
        The maps.

    Raises
    ------
    InputError
        For a non-finite height or rotation, a half-extent ≤ 0 or fewer than 2 points per side.
    """
    if not (math.isfinite(z) and math.isfinite(theta)):
        raise InputError(f"z and theta must be finite, got z={z!r} m, theta={theta!r} rad")
    if not (math.isfinite(half_extent) and half_extent > 0):
        raise InputError(f"half_extent must be a finite number > 0 m, got {half_extent!r}")
    if isinstance(n, bool) or not isinstance(n, int) or n < 2:
        raise InputError(f"n must be an integer ≥ 2 (points per side), got {n!r}")
    xs = np.linspace(-half_extent, half_extent, n)
    maps = {k: np.full((n, n), np.nan) for k in MAP_COLUMNS}
    for i, x in enumerate(xs):
        for j, y in enumerate(xs):
            p = np.array([x, y, z, theta])
            if not kin.solve_ik(model, p).reachable:
                continue
            r = force_capability(model, p, friction=friction).row("combined")
            for k in maps:
                maps[k][i, j] = r[k]
    return ForceMap(xs, xs.copy(), float(z), float(theta), bool(friction), maps)
