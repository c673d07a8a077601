"""Coarse-to-fine search for the largest constant-orientation box, and its grid-convergence study (issue 13, finding 8).

The largest box inside the constant-orientation workspace depends on the grid step (1 mm: 8 × 8 × 7 mm, finer
grids find a larger one). A full 0.25 mm grid over the default bounds is 139 million poses; instead
:func:`coarse_to_fine` evaluates the full grid only at a coarse step and then, at each halving of the step, only the
positions near the boundary of the constant-orientation set found at the previous level (within ``margin``
coarse cells of a change). Positions away from the boundary keep the coarse classification.

Assumption (stated, and checked by a test against the full grid at 1 mm and 0.5 mm): no feature of the
constant-orientation set thinner than ``margin`` coarse cells appears or vanishes between levels. Connectivity to
the home pose is taken in 4-D on the coarse level (as :func:`~origami_haptics.workspace.analysis.analyse_workspace`
does) and carried down: at a finer level the 3-D components of the set that overlap the kept coarse set are kept.

:func:`convergence_study` halves the step until the box volume changes by less than a tolerance (default 2 %), and
reports the last box with the last change as its uncertainty.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Iterator

import numpy as np
from scipy import ndimage

from origami_haptics.workspace.boxes import Box, _largest_boxes, _oriented, _verify_box
from origami_haptics.workspace.fused import FusedReachTest, fused_constraints, fused_reach_applies
from origami_haptics.workspace.grid import _DEG, Constraints, GridSpec, RotationRequirement
from origami_haptics.workspace.poses import evaluate_poses
from origami_haptics.errors import InputError

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["BoxLevel", "Convergence", "FusedReachTest", "coarse_to_fine", "convergence_study", "fused_constraints",
           "fused_reach_applies", "theta_axis_for"]  # the fused test's names re-exported from workspace.fused

_DEFAULT_BOUNDS = ((-0.020, 0.020), (-0.020, 0.020), (-0.040, -0.004))


@dataclass(frozen=True)
class BoxLevel:
    """One level of a coarse-to-fine search.

    Attributes
    ----------
    step : float
        Position step [m].
    box : Box or None
        Largest box of the constant-orientation set at this step, checked off the grid (and shrunk if needed).
    oriented_positions : int
        Positions of the kept constant-orientation set at this step.
    poses_evaluated : int
        Poses evaluated at this level.
    grid_poses : int
        Poses the full grid at this step would need (same bounds and θ samples).
    seconds : float
        Wall-clock time of the level [s] (a measurement, for the report; no test asserts it).
    origin : tuple of float
        Position of index (0, 0, 0) of ``mask`` [m].
    mask : numpy.ndarray of bool, shape (nx, ny, nz)
        The kept constant-orientation set on this level's (cropped) grid.
    """

    step: float
    box: Box | None
    oriented_positions: int
    poses_evaluated: int
    grid_poses: int
    seconds: float
    origin: tuple[float, float, float]
    mask: np.ndarray

    def to_dict(self) -> dict:
        """The level in paper units, without ``mask`` and ``origin``.

        Returns
        -------
        dict
            ``step_mm`` [mm], ``box`` (:meth:`Box.to_dict`), ``oriented_positions``, ``poses_evaluated``,
            ``full_grid_poses`` (counts) and ``seconds`` [s].
        """
        return {
            "step_mm": self.step * 1e3,
            "box": None if self.box is None else self.box.to_dict(),
            "oriented_positions": self.oriented_positions,
            "poses_evaluated": self.poses_evaluated,
            "full_grid_poses": self.grid_poses,
            "seconds": self.seconds,
        }


def theta_axis_for(rotation: RotationRequirement, constraints: Constraints, theta_step: float,
                   theta_range: tuple[float, float] = (-45 * _DEG, 45 * _DEG)) -> GridSpec:
    """A grid whose θ axis is what the constant-orientation test needs (its x, y, z axes are unused).

    For ``mode="range"`` the θ axis is the range itself; for ``mode="total"`` it is ``theta_range`` clipped to the θ
    limits (samples outside the limits fail anyway), on the ``theta_step`` [rad] lattice through ``theta_range[0]``
    so that the samples equal those of the full grid.

    Parameters
    ----------
    rotation : RotationRequirement
        The requirement the θ axis must resolve.
    constraints : Constraints
        Its ``theta_limits`` [rad] clip the axis for ``mode="total"``.
    theta_step : float
        θ step [rad].
    theta_range : (float, float)
        θ bounds of a ``mode="total"`` axis [rad].

    Returns
    -------
    GridSpec
        Its ``theta`` axis (low, high [rad], count); x, y, z are the defaults.
    """
    if not (math.isfinite(theta_step) and theta_step > 0):
        raise InputError(f"θ step must be a finite number > 0 rad, got {theta_step}")
    if rotation.mode == "range":
        n = max(int(math.ceil((rotation.high - rotation.low) / theta_step - 1e-9)) + 1, 2)
        return GridSpec(theta=(rotation.low, rotation.high, n))
    lo, hi = theta_range
    if constraints.theta_limits is not None:
        t0, t1 = constraints.theta_limits
        k0 = max(0, int(math.floor((t0 - lo) / theta_step + 1e-9)))
        k1 = int(math.ceil((t1 - lo) / theta_step - 1e-9))
        lo, hi = lo + k0 * theta_step, min(hi, lo + k1 * theta_step)
    n = int(round((hi - lo) / theta_step)) + 1
    return GridSpec(theta=(lo, lo + (n - 1) * theta_step, max(n, 2)))


def _axes(origin: np.ndarray, shape: tuple[int, ...], step: float) -> list[np.ndarray]:
    return [origin[k] + step * np.arange(shape[k]) for k in range(3)]


def _positions(axes: list[np.ndarray]) -> np.ndarray:
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    return np.stack([X, Y, Z], axis=-1).reshape(-1, 3)


def _oriented_at(model: "DeviceModel", pts: np.ndarray, tgrid: GridSpec, constraints: Constraints,
                 rotation: RotationRequirement, stride: int = 4,
                 pose_test: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None) -> tuple[np.ndarray, int]:
    """Constant-orientation test at positions ``pts``; returns it and the number of poses evaluated.

    With ``mode="range"`` every θ sample must pass, so a θ subset (every ``stride``-th sample and the last) is
    tested first and the other samples only where the subset passes: the result is the same, the work smaller.
    """
    th = tgrid.axis("theta")

    def ok_at(p: np.ndarray, t: np.ndarray) -> np.ndarray:
        if pose_test is not None:
            return pose_test(p, t)
        poses = np.concatenate([np.repeat(p, t.size, axis=0), np.tile(t, p.shape[0])[:, None]], axis=1)
        return evaluate_poses(model, poses, constraints, forces=False).ok.reshape(p.shape[0], t.size)

    counted = getattr(pose_test, "evaluated", None)  # a test that counts its own work (FusedReachTest)
    if rotation.mode != "range" or th.size <= 2 * stride:
        out, n = _oriented(ok_at(pts, th), tgrid, rotation), pts.shape[0] * th.size
    else:
        first = np.zeros(th.size, dtype=bool)
        first[::stride] = True
        first[-1] = True
        out = np.all(ok_at(pts, th[first]), axis=1)
        n = pts.shape[0] * int(first.sum())
        if out.any():
            rest = ok_at(pts[out], th[~first])
            n += rest.size
            out[out] = np.all(rest, axis=1)
    if counted is not None:
        n = pose_test.evaluated - counted
    return out, n


def _box_of(mask: np.ndarray, origin: np.ndarray, step: float) -> Box | None:
    if not mask.any():
        return None
    nz = np.argwhere(mask)
    lo_i, hi_i = nz.min(axis=0), nz.max(axis=0) + 1
    sub = np.ascontiguousarray(mask[lo_i[0]:hi_i[0], lo_i[1]:hi_i[1], lo_i[2]:hi_i[2]])
    _, bi, _, _ = _largest_boxes(sub, step, step, step)
    o = origin + lo_i * step
    return Box((o[0] + bi[0] * step, o[1] + bi[2] * step, o[2] + bi[4] * step),
               (o[0] + bi[1] * step, o[1] + bi[3] * step, o[2] + bi[5] * step))


def coarse_to_fine(
    model: "DeviceModel",
    step: float,
    *,
    coarse_step: float = 0.002,
    theta_step: float = 2.5 * _DEG,
    bounds: tuple[tuple[float, float], ...] = _DEFAULT_BOUNDS,
    constraints: Constraints = Constraints(),
    rotation: RotationRequirement = RotationRequirement(),
    margin: int = 1,
    verify_faces: int = 12,
    verify: bool = True,
    verify_all: bool = True,
    pose_test: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    coarse_ok: np.ndarray | None = None,
) -> Iterator[BoxLevel]:
    """Largest constant-orientation box at each level from ``coarse_step`` down to ``step`` (halving), lazily.

    Parameters
    ----------
    model : DeviceModel
        The device.
    step : float
        Finest position step [m]; ``coarse_step`` / 2^k for some k ≥ 0 (else rounded to the nearest such step).
    coarse_step : float
        Step of the first level, evaluated on the full grid over ``bounds`` [m].
    theta_step : float
        θ step [rad] (see :func:`theta_axis_for`).
    bounds : ((lo, hi), (lo, hi), (lo, hi))
        Position bounds [m], the first level's grid starting at each ``lo``.
    margin : int
        Extra coarse cells around a change of the coarse set that are re-evaluated at the finer level.
    constraints : Constraints
        The constraints and their settings.
    rotation : RotationRequirement
        What a position of the constant-orientation set must reach.
    verify_faces : int
        n of the n × n sample of each box face checked off the grid.
    verify : bool
        Check the boxes off the grid (as the full analysis does).
    verify_all : bool
        Check every level's box (else only the last level's; the coarser boxes are then unverified).
    pose_test : callable, optional
        ``pose_test(positions (n, 3) [m], thetas (m,) [rad])`` → bool (n, m): a faster path for the pass/fail test
        of ``constraints`` at every position × θ (it must equal
        ``evaluate_poses(model, poses, constraints, forces=False).ok``, or at the fine levels of a ``mode="range"``
        requirement decide every position as ``all`` over it does, as :class:`FusedReachTest` with ``early_exit``).
        A test given here is used at the first level too unless ``coarse_ok`` is given. Default:
        :class:`FusedReachTest` where :func:`fused_reach_applies` (with ``early_exit`` at the fine levels of a
        ``mode="range"`` requirement), else :func:`~origami_haptics.workspace.poses.evaluate_poses`. The off-grid
        box check keeps evaluate_poses.
    coarse_ok : numpy.ndarray of bool, shape (nx, ny, nz, nθ), optional
        That test already done on the first level's full grid (the ``coarse_step`` grid from each low bound, the θ
        axis of :func:`theta_axis_for`), e.g. for many designs in one call.

    Yields
    ------
    BoxLevel
        One per level, coarse first.
    """
    for name, v in (("step", step), ("coarse_step", coarse_step)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a finite number > 0 m, got {v}")
    if step > coarse_step * (1 + 1e-9):
        raise InputError(f"step ({step * 1e3:g} mm) must not exceed coarse_step ({coarse_step * 1e3:g} mm)")
    if isinstance(margin, bool) or not isinstance(margin, int) or margin < 0:
        raise InputError(f"margin must be a non-negative integer, got {margin!r}")
    levels = max(int(round(math.log2(coarse_step / step))), 0)
    tgrid = theta_axis_for(rotation, constraints, theta_step)
    # the default test: the fused kernel where it decides exactly as evaluate_poses, with early exits at the fine
    # levels of a "range" requirement (the same boxes, less work); the first level needs every sample
    fine_test = pose_test
    if pose_test is None and fused_reach_applies(model, constraints):
        pose_test = FusedReachTest(model, constraints.theta_limits)
        fine_test = FusedReachTest(model, constraints.theta_limits, early_exit=rotation.mode == "range")
    nth = tgrid.theta[2]
    t0 = time.perf_counter()
    lo = np.array([b[0] for b in bounds], dtype=float)
    hi = np.array([b[1] for b in bounds], dtype=float)
    if not np.all(hi > lo):
        raise InputError(f"bounds must have low < high on every axis, got {bounds!r}")
    s = coarse_step
    shape = tuple(int(round((hi[k] - lo[k]) / s)) + 1 for k in range(3))
    axes = _axes(lo, shape, s)
    th = tgrid.axis("theta")
    # Level 0: the full grid, connectivity in 4-D as analyse_workspace keeps it.
    pts = _positions(axes)
    poses = np.concatenate([np.repeat(pts, nth, axis=0), np.tile(th, pts.shape[0])[:, None]], axis=1)
    if coarse_ok is not None:
        ok = np.asarray(coarse_ok, dtype=bool)
        if ok.shape != shape + (nth,):
            raise InputError(f"coarse_ok must have the first level's shape {shape + (nth,)}, got {ok.shape}")
    elif pose_test is not None:
        ok = pose_test(pts, th).reshape(shape + (nth,))
    else:
        ok = evaluate_poses(model, poses, constraints, forces=False).ok.reshape(shape + (nth,))
    labels, nlab = ndimage.label(ok, structure=ndimage.generate_binary_structure(4, 1))
    if nlab:
        home = np.array(model.limits.home_pose)
        hidx = tuple(int(np.argmin(np.abs(a - home[k]))) for k, a in enumerate(axes)) + (
            int(np.argmin(np.abs(th - home[3]))),)
        keep = labels[hidx] or int(np.argmax(np.bincount(labels.ravel())[1:])) + 1
        ok = labels == keep
    raw = _oriented(ok, tgrid, rotation)
    kept = raw.copy()
    origin = lo.copy()
    evaluated = poses.shape[0]
    for level in range(levels + 1):
        if level:
            # Halve the step over the current region; re-evaluate only near the coarse boundary.
            fshape = tuple(2 * (n - 1) + 1 for n in raw.shape)
            change = ndimage.maximum_filter(raw, size=3) != ndimage.minimum_filter(raw, size=3)
            if margin:
                change = ndimage.binary_dilation(change, iterations=margin)
            idx = np.ix_(*(np.arange(n) // 2 for n in fshape))
            # a fine point is unsure when any of the (up to 8) coarse points around it is near a change
            lo_hi = [(np.arange(n) // 2, (np.arange(n) + 1) // 2) for n in fshape]
            unsure = np.zeros(fshape, dtype=bool)
            for a in lo_hi[0]:
                for b in lo_hi[1]:
                    for c in lo_hi[2]:
                        unsure |= change[np.ix_(a, b, c)]
            fine = raw[idx].copy()
            s = s / 2
            faxes = _axes(origin, fshape, s)
            sel = np.argwhere(unsure)
            if sel.size:
                fpts = np.column_stack([faxes[k][sel[:, k]] for k in range(3)])
                o, n_ev = _oriented_at(model, fpts, tgrid, constraints, rotation, pose_test=fine_test)
                fine[unsure] = o
                evaluated = n_ev
            else:
                evaluated = 0
            lab, n3 = ndimage.label(fine)
            if n3:
                overlap = np.unique(lab[kept[idx] & fine])
                overlap = overlap[overlap > 0]
                if overlap.size == 0:
                    overlap = np.array([int(np.argmax(np.bincount(lab.ravel())[1:])) + 1])
                kept = np.isin(lab, overlap)
            else:
                kept = fine.copy()
            raw = fine
            # Crop the region to what can still change, two coarse cells around the set and its boundary.
            live = raw | unsure
            if live.any():
                nzi = np.argwhere(live)
                a = np.maximum(nzi.min(axis=0) - 4, 0)
                b = np.minimum(nzi.max(axis=0) + 5, raw.shape)
                raw, kept = raw[a[0]:b[0], a[1]:b[1], a[2]:b[2]], kept[a[0]:b[0], a[1]:b[1], a[2]:b[2]]
                origin = origin + a * s
        box = _box_of(kept, origin, s)
        if box is not None and verify and (verify_all or level == levels):
            box = _verify_box(model, box, constraints, rotation, tgrid, verify_faces)
        full = int(np.prod([int(round((hi[k] - lo[k]) / s)) + 1 for k in range(3)])) * nth
        t1 = time.perf_counter()
        yield BoxLevel(step=s, box=box, oriented_positions=int(kept.sum()), poses_evaluated=int(evaluated),
                       grid_poses=full, seconds=t1 - t0, origin=tuple(origin.tolist()), mask=kept)
        t0 = t1


@dataclass(frozen=True)
class Convergence:
    """Result of :func:`convergence_study`.

    Attributes
    ----------
    levels : tuple of BoxLevel
        Coarse first.
    tolerance : float
        Relative volume change that counts as converged.
    converged : bool
        The last halving changed the volume by less than ``tolerance``.
    box : Box or None
        Box of the finest level.
    volume_uncertainty : float
        |V_last − V_previous| [m³], the estimate of the remaining grid error.
    dims_uncertainty : tuple of float
        |d_last − d_previous| per axis [m].
    """

    levels: tuple[BoxLevel, ...]
    tolerance: float
    converged: bool
    box: Box | None
    volume_uncertainty: float
    dims_uncertainty: tuple[float, float, float]

    def to_dict(self) -> dict:
        """The study in paper units.

        Returns
        -------
        dict
            ``tolerance``, ``converged``, ``box`` (:meth:`Box.to_dict`), ``volume_uncertainty_cm3`` [cm³],
            ``dims_uncertainty_mm`` [mm] and ``levels`` (:meth:`BoxLevel.to_dict` each).
        """
        return {
            "tolerance": self.tolerance,
            "converged": self.converged,
            "box": None if self.box is None else self.box.to_dict(),
            "volume_uncertainty_cm3": self.volume_uncertainty * 1e6,
            "dims_uncertainty_mm": [v * 1e3 for v in self.dims_uncertainty],
            "levels": [lv.to_dict() for lv in self.levels],
        }

    def lines(self) -> list[str]:
        """The study as text lines in mm and cm³.

        Returns
        -------
        list of str
            A header, one line per level (step, box, volume, change, poses, seconds) and the conclusion.
        """
        out = [f"{'step mm':>8}{'box x×y×z mm':>22}{'volume cm³':>12}{'change':>9}{'poses':>13}{'full grid':>14}{'s':>7}"]
        prev = None
        for lv in self.levels:
            if lv.box is None:
                out.append(f"{lv.step * 1e3:>8.4g}{'(none)':>22}")
                continue
            d = [v * 1e3 for v in lv.box.dims]
            v = lv.box.volume * 1e6
            ch = "" if prev is None or prev == 0 else f"{(v - prev) / prev:+.1%}"
            out.append(f"{lv.step * 1e3:>8.4g}{f'{d[0]:.2f}×{d[1]:.2f}×{d[2]:.2f}':>22}{v:>12.4f}{ch:>9}"
                       f"{lv.poses_evaluated:>13,}{lv.grid_poses:>14,}{lv.seconds:>7.1f}")
            prev = v
        if self.box is not None:
            d = [v * 1e3 for v in self.box.dims]
            u = [v * 1e3 for v in self.dims_uncertainty]
            out.append(
                f"{'converged' if self.converged else 'NOT converged'} (tolerance {self.tolerance:.0%}): box "
                + " × ".join(f"{a:.2f} ± {b:.2f}" for a, b in zip(d, u))
                + f" mm, {self.box.volume * 1e6:.3f} ± {self.volume_uncertainty * 1e6:.3f} cm³"
            )
        return out


def convergence_study(
    model: "DeviceModel",
    *,
    start_step: float = 0.001,
    coarse_step: float | None = None,
    min_step: float = 0.000125,
    tolerance: float = 0.02,
    theta_step: float = 2.5 * _DEG,
    bounds: tuple[tuple[float, float], ...] = _DEFAULT_BOUNDS,
    constraints: Constraints = Constraints(),
    rotation: RotationRequirement = RotationRequirement(),
    margin: int = 1,
) -> Convergence:
    """Halve the position step from ``start_step`` until the largest box's volume changes by < ``tolerance``.

    Parameters
    ----------
    start_step : float
        First step whose box is reported [m] (default 1 mm).
    coarse_step : float, optional
        Step of the full-grid level the search starts from [m] (default ``start_step``).
    min_step : float
        Stop here even if not converged [m] (then ``converged`` is False).
    tolerance : float
        Relative change of the volume between two successive steps that counts as converged (0 < tolerance < 1).
    model : DeviceModel
        The device.
    theta_step, bounds, constraints, rotation, margin
        As in :func:`coarse_to_fine` (θ step [rad], position bounds [m]).

    Returns
    -------
    Convergence
        The levels from ``start_step`` on, and the last box with its uncertainty.
    """
    if not (math.isfinite(tolerance) and 0 < tolerance < 1):
        raise InputError(f"tolerance must lie in (0, 1), got {tolerance}")
    if not (math.isfinite(min_step) and 0 < min_step <= start_step):
        raise InputError(f"min_step must lie in (0, start_step = {start_step}] m, got {min_step}")
    coarse = start_step if coarse_step is None else coarse_step
    report: list[BoxLevel] = []
    converged = False
    for lv in coarse_to_fine(model, min_step, coarse_step=coarse, theta_step=theta_step, bounds=bounds,
                             constraints=constraints, rotation=rotation, margin=margin):
        if lv.step > start_step * (1 + 1e-9):
            continue
        report.append(lv)
        if len(report) >= 2 and report[-1].box is not None and report[-2].box is not None:
            v0, v1 = report[-2].box.volume, report[-1].box.volume
            if v0 > 0 and abs(v1 - v0) / v0 < tolerance:
                converged = True
                break
    last = report[-1].box if report else None
    if len(report) >= 2 and last is not None and report[-2].box is not None:
        prev = report[-2].box
        vu = abs(last.volume - prev.volume)
        du = tuple(abs(a - b) for a, b in zip(last.dims, prev.dims))
    else:
        vu, du = math.nan, (math.nan,) * 3
    return Convergence(levels=tuple(report), tolerance=tolerance, converged=converged, box=last,
                       volume_uncertainty=vu, dims_uncertainty=du)  # type: ignore[arg-type]
