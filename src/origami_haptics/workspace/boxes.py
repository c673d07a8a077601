"""Axis-aligned boxes in the constant-orientation workspace: the largest box and cube of a 3-D mask, the
constant-orientation set of a 4-D pass mask, and the off-grid check of a box.

Split from :mod:`origami_haptics.workspace.analysis` (which re-exports every name).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from origami_haptics._util.jit import jit as _jit, jit_batch as _jit_batch
from origami_haptics.workspace.grid import Constraints, GridSpec, RotationRequirement
from origami_haptics.workspace.poses import evaluate_poses
from origami_haptics.errors import InputError

__all__ = ["Box"]


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in position space [m].

    Attributes
    ----------
    low, high : tuple of float
        Corners (x, y, z) [m].
    verified : bool
        The box passed the off-grid check.
    shrink : float
        Fraction by which it was shrunk about its centre to pass (dimensionless, 0 to 0.39).
    """

    low: tuple[float, float, float]
    high: tuple[float, float, float]
    verified: bool = False
    shrink: float = 0.0

    @property
    def dims(self) -> tuple[float, float, float]:
        """Side lengths (x, y, z) [m]."""
        return tuple(h - l for l, h in zip(self.low, self.high))  # type: ignore[return-value]

    @property
    def centre(self) -> tuple[float, float, float]:
        """Centre (x, y, z) [m]."""
        return tuple((h + l) / 2 for l, h in zip(self.low, self.high))  # type: ignore[return-value]

    @property
    def volume(self) -> float:
        """Volume [m³]."""
        d = self.dims
        return d[0] * d[1] * d[2]

    def corners(self) -> np.ndarray:
        """The eight corners.

        Returns
        -------
        numpy.ndarray, shape (8, 3)
            Corner k takes ``high`` on axis a where bit a of k is set [m].
        """
        lo, hi = np.array(self.low), np.array(self.high)
        return np.array([[(hi if (k >> a) & 1 else lo)[a] for a in range(3)] for k in range(8)])

    def face_points(self, n: int = 12) -> np.ndarray:
        """A dense n×n sample of each of the six faces, shape (6 n², 3).

        Parameters
        ----------
        n : int
            Samples along each edge of a face.

        Returns
        -------
        numpy.ndarray, shape (6 n², 3)
            Positions [m].
        """
        lo, hi = np.array(self.low), np.array(self.high)
        u = np.linspace(0.0, 1.0, n)
        a, b = np.meshgrid(u, u, indexing="ij")
        pts = []
        for axis in range(3):
            others = [i for i in range(3) if i != axis]
            for side in (lo[axis], hi[axis]):
                p = np.empty((n * n, 3))
                p[:, axis] = side
                p[:, others[0]] = lo[others[0]] + a.ravel() * (hi[others[0]] - lo[others[0]])
                p[:, others[1]] = lo[others[1]] + b.ravel() * (hi[others[1]] - lo[others[1]])
                pts.append(p)
        return np.vstack(pts)

    def to_dict(self) -> dict:
        """The box in paper units.

        Returns
        -------
        dict
            ``low_mm``, ``high_mm``, ``dims_mm``, ``centre_mm`` [mm], ``volume_cm3`` [cm³], ``verified_off_grid``
            and ``shrink_fraction`` (dimensionless).
        """
        return {
            "low_mm": [v * 1e3 for v in self.low],
            "high_mm": [v * 1e3 for v in self.high],
            "dims_mm": [v * 1e3 for v in self.dims],
            "centre_mm": [v * 1e3 for v in self.centre],
            "volume_cm3": self.volume * 1e6,
            "verified_off_grid": self.verified,
            "shrink_fraction": self.shrink,
        }


@_jit_batch
def _largest_boxes(mask, dx, dy, dz):  # pragma: no cover - compiled
    """Largest-volume box and largest cube of True cells in a 3-D mask (index bounds, inclusive).

    For every z range [z0, z1] the 2-D mask of columns true throughout is scanned row by row with the
    histogram-and-stack method, which enumerates every maximal rectangle; volume (and cube side) are measured
    between extreme sample points, (count − 1)·step per axis.
    """
    nx, ny, nz = mask.shape
    best_v = -1.0
    box = np.zeros(6, dtype=np.int64)
    best_c = -1.0
    cube = np.zeros(6, dtype=np.int64)
    col = np.empty((nx, ny), dtype=np.bool_)
    heights = np.zeros(ny + 1, dtype=np.int64)
    stack = np.empty(ny + 2, dtype=np.int64)
    for z0 in range(nz):
        col[:, :] = True
        for z1 in range(z0, nz):
            anyone = False
            for i in range(nx):
                for j in range(ny):
                    col[i, j] = col[i, j] and mask[i, j, z1]
                    anyone = anyone or col[i, j]
            if not anyone:
                break
            ez = (z1 - z0) * dz
            heights[:] = 0
            for i in range(nx):
                for j in range(ny):
                    heights[j] = heights[j] + 1 if col[i, j] else 0
                heights[ny] = 0
                top = 0
                for j in range(ny + 1):
                    while top > 0 and heights[stack[top - 1]] >= heights[j]:
                        top -= 1
                        k = stack[top]
                        h = heights[k]
                        left = stack[top - 1] + 1 if top > 0 else 0
                        if h > 0:
                            ex = (h - 1) * dx
                            ey = (j - 1 - left) * dy
                            v = ex * ey * ez
                            if v > best_v:
                                best_v = v
                                box[0], box[1], box[2], box[3], box[4], box[5] = i - h + 1, i, left, j - 1, z0, z1
                            side = min(ex, ey, ez)
                            if side > best_c:
                                # centre a cube of that side in the rectangle
                                best_c = side
                                cube[0], cube[1], cube[2], cube[3], cube[4], cube[5] = i - h + 1, i, left, j - 1, z0, z1
                    stack[top] = j
                    top += 1
    return best_v, box, best_c, cube


def _runs_longest(mask_1d: np.ndarray) -> int:
    best = run = 0
    for v in mask_1d:
        run = run + 1 if v else 0
        best = max(best, run)
    return best


def _oriented(ok: np.ndarray, grid: GridSpec, rot: RotationRequirement) -> np.ndarray:
    th = grid.axis("theta")
    dth = grid.step("theta")
    if rot.mode == "range":
        sel = (th >= rot.low - 1e-12) & (th <= rot.high + 1e-12)
        if th[sel].size == 0 or th[sel][0] - rot.low > dth / 2 + 1e-12 or rot.high - th[sel][-1] > dth / 2 + 1e-12:
            raise InputError(
                f"the grid's θ axis [{math.degrees(th[0]):g}°, {math.degrees(th[-1]):g}°] does not cover the rotation "
                f"range [{math.degrees(rot.low):g}°, {math.degrees(rot.high):g}°]"
            )
        return np.all(ok[..., sel], axis=-1)
    need = int(math.ceil(rot.total / dth - 1e-9)) + 1  # samples spanning at least `total`
    if need > th.size:
        raise InputError(
            f"the grid's θ axis spans {math.degrees(th[-1] - th[0]):g}°, less than the required total rotation "
            f"{math.degrees(rot.total):g}°"
        )
    # a run of `need` consecutive passing θ samples: sliding window sum
    c = np.cumsum(np.concatenate([np.zeros(ok.shape[:-1] + (1,), dtype=np.int32), ok.astype(np.int32)], axis=-1), axis=-1)
    win = c[..., need:] - c[..., :-need]
    return np.any(win == need, axis=-1)


def _verify_box(model, box: Box, constraints: Constraints, rot: RotationRequirement, grid: GridSpec, n: int) -> Box:
    """Check the box off the grid (dense face samples at the θ samples of the requirement); shrink until it holds."""
    th = grid.axis("theta")
    if rot.mode == "range":
        ths = np.linspace(rot.low, rot.high, max(int(round((rot.high - rot.low) / grid.step("theta"))) * 2 + 1, 3))
    else:
        ths = th
    lo, hi = np.array(box.low), np.array(box.high)
    c = (lo + hi) / 2
    for k in range(0, 40):
        s = k * 0.01
        b = Box(tuple(c + (lo - c) * (1 - s)), tuple(c + (hi - c) * (1 - s)))
        pts = np.vstack([b.corners(), b.face_points(n)])
        poses = np.concatenate(
            [np.repeat(pts, ths.size, axis=0), np.tile(ths, pts.shape[0])[:, None]], axis=1
        )
        ev = evaluate_poses(model, poses, constraints, forces=False)
        okp = ev.ok.reshape(pts.shape[0], ths.size)
        if rot.mode == "range":
            good = np.all(okp)
        else:
            need = int(math.ceil(rot.total / grid.step("theta") - 1e-9)) + 1
            good = all(_runs_longest(r) >= need for r in okp)
        if good:
            return Box(b.low, b.high, verified=True, shrink=s)
    return Box(box.low, box.high, verified=False, shrink=0.0)

