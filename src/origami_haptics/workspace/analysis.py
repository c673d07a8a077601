"""Workspace and force capability over the 4-D pose space (the paper's Fig. 5 and Section V numbers).

The pose space (x, y, z, θ) is sampled on a grid (or at given poses) and every sample is tested against a set of
constraints that the user switches on and sets, each reported separately:

========================  ==============================================================================
constraint                fails when
========================  ==============================================================================
``reach``                 a leg cannot reach the pose (IK discriminant < 0) -- always on
``mode``                  the pose lies beyond the parallel singularity (other assembly mode) -- always on
``leg_limits``            a leg angle is outside the model's limits
``fourbar``               the four-bar cannot close (or ψ leaves ``motor_angle_window``)
``condition``             the condition number of diag(1, 1, 1, h/2)·J exceeds ``max_condition``
``theta``                 θ is outside ``theta_limits`` (a rotation range of the travelling plate)
``force``                 the device cannot apply ``min_force`` N in every direction, or ``min_torque`` N·m
                          about z both ways, within the chosen actuator limit
``connected``             (grid analyses) the pose passes everything else but is not connected, through
                          passing grid neighbours, to the home pose: the device cannot get there without
                          crossing a singularity or a limit (det A can change sign twice on the way)
========================  ==============================================================================

From the grid the analysis derives the extents per axis, the constant-orientation workspace (positions from
which every θ of a range, or a total rotation of at least a given angle, is reachable), the largest axis-aligned
box and cube inside it, and force-capability maps. Results are frozen dataclasses; plotting lives in
:mod:`origami_haptics.workspace.plots`. The inputs live in :mod:`~origami_haptics.workspace.grid`, the per-pose
tests in :mod:`~origami_haptics.workspace.poses`, the box search in :mod:`~origami_haptics.workspace.boxes` and the
grid-convergence study in :mod:`~origami_haptics.workspace.convergence`; every public name is re-exported here.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np
from scipy import ndimage

from origami_haptics.workspace.boxes import Box, _largest_boxes, _oriented, _runs_longest, _verify_box  # noqa: F401
from origami_haptics.workspace.grid import (  # noqa: F401
    _BIT,
    _BYTES_PER_POSE,
    _DEG,
    CONSTRAINT_NAMES,
    FORCE_COLUMNS,
    Constraints,
    GridSpec,
    RotationRequirement,
    _available_memory,
    _grid_poses,
)
from origami_haptics.workspace.poses import PoseEvaluation, evaluate_poses, random_poses  # noqa: F401
from origami_haptics.errors import InputError

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = [
    "GridSpec",
    "Constraints",
    "RotationRequirement",
    "PoseEvaluation",
    "Box",
    "WorkspaceResult",
    "evaluate_poses",
    "random_poses",
    "analyse_workspace",
    "CONSTRAINT_NAMES",
]

# ----------------------------------------------------------------------------------------------- analysis


@dataclass(frozen=True)
class WorkspaceResult:
    """Everything a grid analysis finds. Arrays are on the grid, shape (nx, ny, nz, nθ) unless said.

    Attributes
    ----------
    grid, constraints, rotation : the inputs
        The grid (poses [m, rad]), the constraints and the rotation requirement analysed.
    failed : numpy.ndarray of uint8
        Per pose, a bit per constraint that fails (``CONSTRAINT_NAMES``).
    ok : numpy.ndarray of bool
        Every enabled constraint holds.
    counts : dict
        ``poses``, ``passing``, ``rejected_by`` ({constraint: poses it rejects, with or without others}) and
        ``enabled`` (constraint names).
    extents : dict
        Per axis, (min, max) over the poses that pass [m, rad].
    neutral_extents : dict
        Per axis, the passing interval on the grid line through the neutral pose [m, rad] (NaN if it fails).
    neutral_pose : numpy.ndarray, shape (4,)
        Grid pose nearest the model's neutral pose (x, y, z [m], θ [rad]).
    oriented : numpy.ndarray of bool, shape (nx, ny, nz)
        Constant-orientation workspace: positions meeting ``rotation``.
    box, cube : Box or None
        Largest axis-aligned box and cube inside ``oriented``, checked off the grid on a dense sample of their
        faces (and shrunk if needed).
    forces : numpy.ndarray of float32, shape (nx, ny, nz, nθ, 9)
        ``FORCE_COLUMNS`` [N, N·m]; NaN where unreachable.
    model_name : str
        Name of the analysed model.
    notes : list of str
        Warnings of the analysis (home pose outside the passing set, set touching a grid bound, unverified box).
    """

    grid: GridSpec
    constraints: Constraints
    rotation: RotationRequirement
    failed: np.ndarray
    ok: np.ndarray
    counts: dict
    extents: dict
    neutral_extents: dict
    neutral_pose: np.ndarray
    oriented: np.ndarray
    box: Box | None
    cube: Box | None
    forces: np.ndarray
    model_name: str = ""
    notes: list = field(default_factory=list)

    def plot(self, z: float | None = None, theta: float = 0.0) -> dict:
        """The result's figures (see :mod:`workspace.plots`): the 3-D view, a slice and the force maps.

        Parameters
        ----------
        z : float, optional
            Height of the slice and maps [m] (default: the neutral pose's).
        theta : float
            Rotation of the slice and maps [rad].

        Returns
        -------
        dict of str to matplotlib.figure.Figure
            ``"workspace_3d"``, ``"workspace_slice"`` and ``"force_maps"``.
        """
        from origami_haptics.workspace.plots import figures

        return figures(self, z, theta)

    def save_figures(self, out_dir: object, z: float | None = None, theta: float = 0.0) -> list:
        """Write :meth:`plot`'s figures as PNG files into ``out_dir`` (created if missing).

        Parameters
        ----------
        out_dir : str or pathlib.Path
            Output folder.
        z : float, optional
            Height of the slice and maps [m] (default: the neutral pose's).
        theta : float
            Rotation of the slice and maps [rad].

        Returns
        -------
        list of pathlib.Path
            ``workspace_3d.png``, ``workspace_slice.png`` and ``force_maps.png``.
        """
        from pathlib import Path

        from origami_haptics.workspace.plots import save_figures

        return save_figures(self, Path(out_dir), z, theta)

    def to_dict(self) -> dict:
        """The same as :meth:`summary` (every number in the paper's units, JSON-ready).

        Returns
        -------
        dict
        """
        return self.summary()

    def summary(self) -> dict:
        """Every number of the result, in the paper's units (the paper's own figures beside them: :mod:`paper.workspace_compare`).

        Returns
        -------
        dict
            JSON-ready: extents, box and cube in mm, cm³ and degrees, forces in N and N·mm, counts, notes.
        """
        ext = {
            k: {"min": v[0] * (1e3 if k != "theta" else 1 / _DEG), "max": v[1] * (1e3 if k != "theta" else 1 / _DEG)}
            for k, v in self.extents.items()
        }
        for k in ext:
            ext[k]["half_range"] = (ext[k]["max"] - ext[k]["min"]) / 2
        neu = {
            k: {"min": v[0] * (1e3 if k != "theta" else 1 / _DEG), "max": v[1] * (1e3 if k != "theta" else 1 / _DEG)}
            for k, v in self.neutral_extents.items()
        }
        out = {
            "model": self.model_name,
            "constraints": self.constraints.describe(),
            "rotation_requirement": self.rotation.describe(),
            "grid": {k: list(getattr(self.grid, k)) for k in ("x", "y", "z", "theta")},
            "grid_steps_mm_deg": {
                k: self.grid.step(k) * (1e3 if k != "theta" else 1 / _DEG) for k in ("x", "y", "z", "theta")
            },
            "counts": self.counts,
            "extents_mm_deg": ext,
            "neutral_pose_mm_deg": [*(self.neutral_pose[:3] * 1e3).tolist(), math.degrees(self.neutral_pose[3])],
            "neutral_axis_extents_mm_deg": neu,
            "oriented_positions": int(self.oriented.sum()),
            "box": None if self.box is None else self.box.to_dict(),
            "cube": None if self.cube is None else self.cube.to_dict(),
            "notes": list(self.notes),
        }
        ok = self.ok
        if ok.any():
            f = self.forces[ok]
            out["force_over_workspace"] = {
                name: {"min": float(np.nanmin(f[:, j])) * (1e3 if name.startswith("Mz") else 1.0),
                       "median": float(np.nanmedian(f[:, j])) * (1e3 if name.startswith("Mz") else 1.0),
                       "unit": "N·mm" if name.startswith("Mz") else "N"}
                for j, name in enumerate(FORCE_COLUMNS)
            }
        return out


def analyse_workspace(
    model: "DeviceModel",
    grid: GridSpec = GridSpec(),
    constraints: Constraints = Constraints(),
    rotation: RotationRequirement = RotationRequirement(),
    *,
    memory_limit: int | None = None,
    progress: Callable[[int], None] | None = None,
    verify_faces: int = 12,
) -> WorkspaceResult:
    """Grid analysis of the workspace and force capability.

    Parameters
    ----------
    model : DeviceModel
        The device.
    grid : GridSpec
        The pose grid (x, y, z [m], θ [rad]).
    constraints : Constraints
        The constraints and their settings.
    rotation : RotationRequirement
        What the constant-orientation workspace (and so the inscribed box and cube) requires of a position.
    memory_limit : int, optional
        Bytes the analysis may use (default: half the machine's available memory); checked before work starts.
    progress : callable, optional
        Called with the number of poses done after each batch.
    verify_faces : int
        n of the n × n sample of each face of the box and cube checked off the grid.

    Returns
    -------
    WorkspaceResult
        Everything the analysis finds.

    Raises
    ------
    ValueError
        A grid that needs more memory than allowed, or a rotation requirement the grid cannot resolve.
    """
    need = grid.memory_estimate()
    limit = memory_limit if memory_limit is not None else _available_memory() // 2
    if need > limit:
        raise InputError(
            f"the grid has {grid.size:,} poses and needs about {need / 2**30:.2f} GiB, more than the "
            f"{limit / 2**30:.2f} GiB allowed: use a coarser resolution"
        )
    _oriented(np.zeros((1, grid.theta[2]), dtype=bool), grid, rotation)  # validates the θ axis before the work
    if constraints.theta_limits is not None:
        r = model.geometry.rotation_amplification  # the limits are the plate's; grid θ is the tactor's (r θ_plate)
        t0, t1 = (v * r for v in constraints.theta_limits)
        if t1 < grid.theta[0] or t0 > grid.theta[1]:
            raise InputError(
                f"contradictory settings: θ limits [{math.degrees(t0):g}°, {math.degrees(t1):g}°] lie outside the grid's "
                f"θ range [{math.degrees(grid.theta[0]):g}°, {math.degrees(grid.theta[1]):g}°]"
            )
        width = t1 - t0
        need = rotation.total if rotation.mode == "total" else rotation.high - rotation.low
        if need > width + 1e-9:
            raise InputError(
                f"contradictory settings: the rotation requirement ({rotation.describe()}) exceeds the θ limits "
                f"[{math.degrees(t0):g}°, {math.degrees(t1):g}°]: no position could meet it"
            )
    poses = _grid_poses(grid)
    ev = evaluate_poses(model, poses, constraints, progress=progress)
    shape = grid.shape
    ok = ev.ok.reshape(shape)
    failed = ev.failed.reshape(shape).copy()
    notes: list[str] = []
    # Keep the part of the passing set connected to the home pose (4-D face neighbours).
    labels, nlab = ndimage.label(ok, structure=ndimage.generate_binary_structure(4, 1))
    home = np.array(model.limits.home_pose)
    hidx = tuple(int(np.argmin(np.abs(grid.axis(a) - home[k]))) for k, a in enumerate(("x", "y", "z", "theta")))
    if nlab:
        keep = labels[hidx]
        if keep == 0:
            sizes = np.bincount(labels.ravel())[1:]
            keep = int(np.argmax(sizes)) + 1
            notes.append("the home pose is not in the passing set: the largest connected part is kept")
        detached = ok & (labels != keep)
        failed[detached] |= _BIT["connected"]
        ok = ok & ~detached
    counts = {"poses": int(ok.size), "passing": int(ok.sum()), "rejected_by": {}}
    for name in CONSTRAINT_NAMES:
        counts["rejected_by"][name] = int(np.count_nonzero(failed & _BIT[name]))
    counts["enabled"] = list(constraints.enabled()) + ["connected"]
    axes = {a: grid.axis(a) for a in ("x", "y", "z", "theta")}
    extents = {}
    for i, a in enumerate(("x", "y", "z", "theta")):
        other = tuple(j for j in range(4) if j != i)
        anyv = np.any(ok, axis=other)
        extents[a] = (float(axes[a][anyv].min()), float(axes[a][anyv].max())) if anyv.any() else (math.nan, math.nan)
        if anyv.any() and (anyv[0] or anyv[-1]):
            notes.append(f"the passing set touches the grid's {a} bound: widen the grid to see its full {a} extent")
    # Neutral pose: the grid point nearest the model's neutral pose.
    index = [int(np.argmin(np.abs(axes[a] - model.limits.neutral_pose[k]))) for k, a in enumerate(("x", "y", "z", "theta"))]
    neutral = np.array([axes[a][index[k]] for k, a in enumerate(("x", "y", "z", "theta"))])
    neutral_extents = {}
    for i, a in enumerate(("x", "y", "z", "theta")):
        sl = list(index)
        sl[i] = slice(None)
        line = ok[tuple(sl)]
        if not line[index[i]]:
            neutral_extents[a] = (math.nan, math.nan)
            continue
        lo = index[i]
        while lo > 0 and line[lo - 1]:
            lo -= 1
        hi = index[i]
        while hi < line.size - 1 and line[hi + 1]:
            hi += 1
        neutral_extents[a] = (float(axes[a][lo]), float(axes[a][hi]))
    oriented = _oriented(ok, grid, rotation)
    box = cube = None
    if oriented.any():
        dx, dy, dz = grid.step("x"), grid.step("y"), grid.step("z")
        _, bi, side, ci = _largest_boxes(oriented, dx, dy, dz)
        box = Box(
            (axes["x"][bi[0]], axes["y"][bi[2]], axes["z"][bi[4]]), (axes["x"][bi[1]], axes["y"][bi[3]], axes["z"][bi[5]])
        )
        lo = np.array([axes["x"][ci[0]], axes["y"][ci[2]], axes["z"][ci[4]]])
        hi = np.array([axes["x"][ci[1]], axes["y"][ci[3]], axes["z"][ci[5]]])
        c = (lo + hi) / 2
        cube = Box(tuple(c - side / 2), tuple(c + side / 2))
        box = _verify_box(model, box, constraints, rotation, grid, verify_faces)
        cube = _verify_box(model, cube, constraints, rotation, grid, verify_faces)
        if not box.verified:
            notes.append("the inscribed box did not pass the off-grid check even shrunk by 40 %: refine the grid")
    return WorkspaceResult(
        grid=grid,
        constraints=constraints,
        rotation=rotation,
        failed=failed,
        ok=ok,
        counts=counts,
        extents=extents,
        neutral_extents=neutral_extents,
        neutral_pose=neutral,
        oriented=oriented,
        box=box,
        cube=cube,
        forces=ev.forces.reshape(shape + (len(FORCE_COLUMNS),)),
        model_name=model.name,
        notes=notes,
    )


def constraints_to_dict(c: Constraints) -> dict:
    return asdict(c)

