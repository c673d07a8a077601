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
:mod:`origami_haptics.workspace.plots`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Callable

from origami_haptics.mechanism.compiled import compiled
from origami_haptics._util.jit import jit as _jit
import numpy as np
from scipy import ndimage

from origami_haptics.mechanism import _kernels as K
from origami_haptics._util.checks import as_vectors
from origami_haptics.mechanism.statics import LIMIT_NAMES, leg_torque_limits_from_rate
from origami_haptics.mechanism.fourbar import fourbar_state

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
    "PAPER",
    "paper_comparison",
]

_DEG = math.pi / 180
CONSTRAINT_NAMES = ("reach", "mode", "leg_limits", "fourbar", "condition", "theta", "force", "connected")
_BIT = {name: 1 << i for i, name in enumerate(CONSTRAINT_NAMES)}
FORCE_COLUMNS = ("F+x", "F-x", "F+y", "F-y", "F+z", "F-z", "Mz+", "Mz-", "F_any")

#: The paper's workspace and force figures (docs/device-facts.md §6).
PAPER = {
    "half_range_mm_deg": {"x": 13.0, "y": 12.0, "z": 9.0, "theta": 30.0},
    "fig5_caption_half_range_mm": {"x": 24.0, "y": 26.0, "z": 18.0},
    "cube_mm": {"x": 8.0, "y": 10.0, "z": 8.0},
    "cube_volume_cm3": 0.64,
    "rotation_requirement_deg": 60.0,
    "spec_forces": {"shear_N": 1.5, "normal_N": 2.0, "torque_Nmm": 5.0},
}

#: Bytes of working memory per pose of a grid analysis (flags, leg angles, Jacobian, force maps, temporaries).
_BYTES_PER_POSE = 200


@dataclass(frozen=True)
class GridSpec:
    """A regular grid over the pose space: (low, high, count) per axis, SI units (m, rad).

    The default covers more than the device can reach: x, y ±20 mm, z from −40 to −4 mm, θ ±45°, about
    2.3 million poses (41 × 41 × 37 × 37) at 1 mm and 2.5° steps.
    """

    x: tuple[float, float, int] = (-0.020, 0.020, 41)
    y: tuple[float, float, int] = (-0.020, 0.020, 41)
    z: tuple[float, float, int] = (-0.040, -0.004, 37)
    theta: tuple[float, float, int] = (-45 * _DEG, 45 * _DEG, 37)

    def __post_init__(self) -> None:
        for name in ("x", "y", "z", "theta"):
            spec = getattr(self, name)
            if not isinstance(spec, (tuple, list)) or len(spec) != 3:
                raise ValueError(f"grid axis {name} must be (low, high, count), got {spec!r}")
            lo, hi, n = spec
            if not (isinstance(n, (int, np.integer)) and not isinstance(n, bool)):
                raise ValueError(f"grid axis {name}: count must be an integer, got {n!r}")
            if n < 2:
                raise ValueError(f"grid axis {name}: count must be at least 2, got {n}")
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise ValueError(f"grid axis {name}: bounds must be finite, got ({lo}, {hi})")
            if not lo < hi:
                raise ValueError(f"grid axis {name}: low ({lo}) must be below high ({hi})")
            object.__setattr__(self, name, (float(lo), float(hi), int(n)))

    @classmethod
    def from_steps(cls, step_mm: float, step_deg: float, **bounds: tuple[float, float]) -> "GridSpec":
        """Grid with the given step [mm, deg] over bounds given in SI (default: the default bounds)."""
        if not (math.isfinite(step_mm) and step_mm > 0):
            raise ValueError(f"position step must be a finite number > 0 mm, got {step_mm}")
        if not (math.isfinite(step_deg) and step_deg > 0):
            raise ValueError(f"rotation step must be a finite number > 0 degrees, got {step_deg}")
        base = cls()
        axes = {}
        for name in ("x", "y", "z", "theta"):
            lo, hi = bounds.get(name, getattr(base, name)[:2])
            step = step_deg * _DEG if name == "theta" else step_mm * 1e-3
            n = int(round((hi - lo) / step)) + 1
            axes[name] = (lo, lo + (n - 1) * step, max(n, 2))
        return cls(**axes)

    @property
    def shape(self) -> tuple[int, int, int, int]:
        return (self.x[2], self.y[2], self.z[2], self.theta[2])

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def axis(self, name: str) -> np.ndarray:
        lo, hi, n = getattr(self, name)
        return np.linspace(lo, hi, n)

    def step(self, name: str) -> float:
        lo, hi, n = getattr(self, name)
        return (hi - lo) / (n - 1)

    def memory_estimate(self) -> int:
        """Bytes the analysis needs for this grid."""
        return self.size * _BYTES_PER_POSE


@dataclass(frozen=True)
class RotationRequirement:
    """What the constant-orientation workspace asks of a position.

    ``mode="range"``: every θ in [low, high] reachable. ``mode="total"``: some contiguous θ interval of width at
    least ``total`` reachable (the paper's "minimum 60° total rotation").
    """

    mode: str = "total"
    low: float = -30 * _DEG
    high: float = 30 * _DEG
    total: float = 60 * _DEG

    def __post_init__(self) -> None:
        if self.mode not in ("range", "total"):
            raise ValueError(f"rotation requirement mode must be 'range' or 'total', got {self.mode!r}")
        for name in ("low", "high", "total"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"rotation requirement {name} must be finite, got {getattr(self, name)}")
        if self.mode == "range" and not self.low < self.high:
            raise ValueError(f"rotation range is empty: low {self.low} rad must be below high {self.high} rad")
        if self.mode == "total" and not self.total > 0:
            raise ValueError(f"total rotation must be > 0 rad, got {self.total}")

    def describe(self) -> str:
        if self.mode == "range":
            return f"every θ in [{math.degrees(self.low):g}°, {math.degrees(self.high):g}°]"
        return f"a total rotation of at least {math.degrees(self.total):g}°"


@dataclass(frozen=True)
class Constraints:
    """Which constraints a workspace analysis applies, and their settings (SI units).

    The defaults are the setting found closest to the paper's figures (a search over leg-angle ranges, condition
    limits, motor-angle windows, rotation limits and rotation requirements; README, "Workspace"): reach, assembly
    mode, the model's leg-angle limits (the authors' MATLAB 27°..87°), the four-bar, and θ within ±30°, the
    rotation range the paper reports for the travelling plate. That last one is an input, not a prediction: the
    kinematics alone allow about ±60°. Every failure is still counted per constraint in the result.
    """

    leg_limits: bool = True
    leg_angle_range: tuple[float, float] | None = None
    fourbar: bool = True
    motor_angle_window: tuple[float, float] | None = None
    max_condition: float | None = None
    theta_limits: tuple[float, float] | None = (-30 * _DEG, 30 * _DEG)
    min_force: float | None = None
    min_torque: float | None = None
    force_limit: str = "combined"

    def __post_init__(self) -> None:
        if self.max_condition is not None and not (math.isfinite(self.max_condition) and self.max_condition >= 1):
            raise ValueError(f"max_condition must be a finite number >= 1, got {self.max_condition}")
        for name in ("min_force", "min_torque"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v}")
        for name in ("theta_limits", "motor_angle_window", "leg_angle_range"):
            v = getattr(self, name)
            if v is not None:
                if len(v) != 2 or not all(math.isfinite(x) for x in v):
                    raise ValueError(f"{name} must be two finite angles [rad], got {v!r}")
                if not v[0] < v[1]:
                    raise ValueError(f"{name} is empty: {v[0]} rad is not below {v[1]} rad")
        names = LIMIT_NAMES + ("combined",)
        if self.force_limit not in names:
            raise ValueError(f"force_limit must be one of {names}, got {self.force_limit!r}")

    def enabled(self) -> tuple[str, ...]:
        on = ["reach", "mode"]
        if self.leg_limits:
            on.append("leg_limits")
        if self.fourbar:
            on.append("fourbar")
        if self.max_condition is not None:
            on.append("condition")
        if self.theta_limits is not None:
            on.append("theta")
        if self.min_force is not None or self.min_torque is not None:
            on.append("force")
        return tuple(on)

    def describe(self) -> str:
        parts = ["IK reach", "device assembly mode"]
        if self.leg_limits:
            r = self.leg_angle_range
            parts.append(f"leg angles in [{math.degrees(r[0]):g}°, {math.degrees(r[1]):g}°]" if r else "the model's leg-angle limits")
        if self.fourbar:
            w = self.motor_angle_window
            parts.append("four-bar closes" + (f" with ψ in [{math.degrees(w[0]):g}°, {math.degrees(w[1]):g}°]" if w else ""))
        if self.max_condition is not None:
            parts.append(f"condition number ≤ {self.max_condition:g}")
        if self.theta_limits is not None:
            lo, hi = self.theta_limits
            parts.append(f"θ in [{math.degrees(lo):g}°, {math.degrees(hi):g}°]")
        if self.min_force is not None:
            parts.append(f"≥ {self.min_force:g} N in every direction")
        if self.min_torque is not None:
            parts.append(f"≥ {self.min_torque * 1e3:g} N·mm about z")
        if self.min_force is not None or self.min_torque is not None:
            parts.append(f"({self.force_limit})")
        return ", ".join(parts)


@dataclass(frozen=True)
class PoseEvaluation:
    """Per-pose results of :func:`evaluate_poses`.

    Attributes
    ----------
    poses : numpy.ndarray, shape (n, 4)
    failed : numpy.ndarray of uint8, shape (n,)
        Bit i set when constraint ``CONSTRAINT_NAMES[i]`` fails (every constraint is tested, enabled or not, as
        far as the pose allows: a pose a leg cannot reach has no angles to test limits on).
    enabled_mask : int
        Bits of the enabled constraints.
    forces : numpy.ndarray of float32, shape (n, 9)
        ``FORCE_COLUMNS`` [N, N·m] under the constraint's actuator limit; NaN where the pose is unreachable.
    condition : numpy.ndarray of float32, shape (n,)
    """

    poses: np.ndarray
    failed: np.ndarray
    enabled_mask: int
    forces: np.ndarray
    condition: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        """True where every enabled constraint holds."""
        return (self.failed & self.enabled_mask) == 0


def _limit_index(name: str) -> int:
    return (LIMIT_NAMES + ("combined",)).index(name)


def evaluate_poses(
    model: "DeviceModel",
    poses: object,
    constraints: Constraints = Constraints(),
    *,
    chunk: int = 65536,
    progress: Callable[[int], None] | None = None,
) -> PoseEvaluation:
    """Test every pose against every constraint and compute its force capability.

    Parameters
    ----------
    poses : array_like, shape (n, 4)
        Poses [m, rad].
    constraints : Constraints
    chunk : int
        Poses per batch (bounds the temporary memory).
    progress : callable, optional
        Called with the number of poses finished after each batch.
    """
    poses = np.ascontiguousarray(as_vectors(poses, "poses").reshape(-1, 4))
    n = poses.shape[0]
    failed = np.zeros(n, dtype=np.uint8)
    forces = np.full((n, len(FORCE_COLUMNS)), np.nan, dtype=np.float32)
    cond = np.full(n, np.inf, dtype=np.float32)
    gp = compiled(model).geometry
    opts = compiled(model).ik_opts(False, True)
    lim_k = _limit_index(constraints.force_limit)
    scale = np.array([1.0, 1.0, 1.0, model.geometry.rotation_length])
    for start in range(0, n, chunk):
        p = poses[start : start + chunk]
        m = p.shape[0]
        q = np.empty((m, 4))
        st = np.empty((m, 4), dtype=np.int8)
        K.ik_into(gp, p, opts, q, st)
        fl = np.zeros(m, dtype=np.uint8)
        reach = ~np.any(st == K.OUT_OF_REACH, axis=1)
        fl[~reach] |= _BIT["reach"]
        fl[np.any(st == K.BEYOND_SINGULARITY, axis=1)] |= _BIT["mode"]
        qz = np.where(reach[:, None], q, 0.0)
        lo, hi = constraints.leg_angle_range or (model.limits.leg_angle_min, model.limits.leg_angle_max)
        fl[reach & np.any((qz < lo) | (qz > hi), axis=1)] |= _BIT["leg_limits"]
        psi, rate, closes = fourbar_state(model, qz)
        fb_bad = ~np.all(closes, axis=1)
        if constraints.motor_angle_window is not None:
            w0, w1 = constraints.motor_angle_window
            with np.errstate(invalid="ignore"):
                fb_bad |= np.any((psi < w0) | (psi > w1), axis=1)
        fl[reach & fb_bad] |= _BIT["fourbar"]
        if constraints.theta_limits is not None:
            t0, t1 = constraints.theta_limits
            eps = 1e-9  # grid values computed by linspace land a rounding error either side of a round limit
            fl[(p[:, 3] < t0 - eps) | (p[:, 3] > t1 + eps)] |= _BIT["theta"]
        # Jacobian, conditioning and forces where the legs reach and the four-bar closes (rate defined).
        good = reach & ~fb_bad if constraints.fourbar else reach & np.all(closes, axis=1)
        idx = np.flatnonzero(good)
        if idx.size:
            J = np.empty((idx.size, 4, 4))
            K.jacobian_into(gp, np.ascontiguousarray(p[idx]), np.ascontiguousarray(qz[idx]), J, np.empty(idx.size))
            c = np.empty(idx.size)
            K.condition_into(J, scale, c)
            cond[start + idx] = c
            tau = np.ascontiguousarray(leg_torque_limits_from_rate(model, rate[idx])[lim_k])
            dirs, tq, iso = np.empty((idx.size, 6)), np.empty((idx.size, 2)), np.empty(idx.size)
            K.capability_into(J, tau, dirs, tq, iso)
            forces[start + idx] = np.column_stack([dirs, tq, iso])
            if constraints.max_condition is not None:
                fl[idx[~(c <= constraints.max_condition)]] |= _BIT["condition"]
            else:
                fl[idx[~np.isfinite(c)]] |= _BIT["condition"]
            weak = np.zeros(idx.size, dtype=bool)
            if constraints.min_force is not None:
                weak |= ~(iso >= constraints.min_force)
            if constraints.min_torque is not None:
                weak |= ~(np.min(tq, axis=1) >= constraints.min_torque)
            fl[idx[weak]] |= _BIT["force"]
        fl[~good] |= _BIT["condition"] * (constraints.max_condition is not None)
        fl[~good] |= _BIT["force"] * (constraints.min_force is not None or constraints.min_torque is not None)
        failed[start : start + m] = fl
        if progress is not None:
            progress(m)
    mask = 0
    for name in constraints.enabled():
        mask |= _BIT[name]
    return PoseEvaluation(poses=poses, failed=failed, enabled_mask=mask, forces=forces, condition=cond)


def random_poses(grid: GridSpec, n: int, seed: int | None = 0) -> np.ndarray:
    """``n`` poses drawn uniformly inside the bounds of ``grid`` (its counts are ignored), shape (n, 4) [m, rad].

    For Monte-Carlo estimates with :func:`evaluate_poses` (the fraction of a box that passes, extents); the box
    and cube searches need the regular grid of :func:`analyse_workspace`.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"number of random poses must be a positive integer, got {n!r}")
    if n * _BYTES_PER_POSE > _available_memory() // 2:
        raise ValueError(f"{n:,} random poses need about {n * _BYTES_PER_POSE / 2**30:.1f} GiB, more than half the free memory")
    rng = np.random.default_rng(seed)
    lo = np.array([grid.x[0], grid.y[0], grid.z[0], grid.theta[0]])
    hi = np.array([grid.x[1], grid.y[1], grid.z[1], grid.theta[1]])
    return lo + rng.random((n, 4)) * (hi - lo)


# ----------------------------------------------------------------------------------------------- boxes


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in position space [m]."""

    low: tuple[float, float, float]
    high: tuple[float, float, float]
    verified: bool = False
    shrink: float = 0.0

    @property
    def dims(self) -> tuple[float, float, float]:
        return tuple(h - l for l, h in zip(self.low, self.high))  # type: ignore[return-value]

    @property
    def centre(self) -> tuple[float, float, float]:
        return tuple((h + l) / 2 for l, h in zip(self.low, self.high))  # type: ignore[return-value]

    @property
    def volume(self) -> float:
        d = self.dims
        return d[0] * d[1] * d[2]

    def corners(self) -> np.ndarray:
        lo, hi = np.array(self.low), np.array(self.high)
        return np.array([[(hi if (k >> a) & 1 else lo)[a] for a in range(3)] for k in range(8)])

    def face_points(self, n: int = 12) -> np.ndarray:
        """A dense n×n sample of each of the six faces, shape (6 n², 3)."""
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
        return {
            "low_mm": [v * 1e3 for v in self.low],
            "high_mm": [v * 1e3 for v in self.high],
            "dims_mm": [v * 1e3 for v in self.dims],
            "centre_mm": [v * 1e3 for v in self.centre],
            "volume_cm3": self.volume * 1e6,
            "verified_off_grid": self.verified,
            "shrink_fraction": self.shrink,
        }


@_jit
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


# ----------------------------------------------------------------------------------------------- analysis


@dataclass(frozen=True)
class WorkspaceResult:
    """Everything a grid analysis finds. Arrays are on the grid, shape (nx, ny, nz, nθ) unless said.

    Attributes
    ----------
    grid, constraints, rotation : the inputs
    failed : numpy.ndarray of uint8
        Per pose, a bit per constraint that fails (``CONSTRAINT_NAMES``).
    ok : numpy.ndarray of bool
        Every enabled constraint holds.
    counts : dict
        Number of poses, number passing, and for each constraint the number of poses it rejects (alone).
    extents : dict
        Per axis, (min, max) over the poses that pass [m, rad].
    neutral_extents : dict
        Per axis, the passing interval on the grid line through the neutral pose.
    neutral_pose : numpy.ndarray
        Grid pose nearest the model's neutral pose.
    oriented : numpy.ndarray of bool, shape (nx, ny, nz)
        Constant-orientation workspace: positions meeting ``rotation``.
    box, cube : Box or None
        Largest axis-aligned box and cube inside ``oriented``, checked off the grid on a dense sample of their
        faces (and shrunk if needed).
    forces : numpy.ndarray of float32, shape (nx, ny, nz, nθ, 9)
        ``FORCE_COLUMNS`` [N, N·m]; NaN where unreachable.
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

    def summary(self) -> dict:
        """Every number of the result, in the paper's units, next to the paper's where it has one."""
        ext = {
            k: {"min": v[0] * (1e3 if k != "theta" else 1 / _DEG), "max": v[1] * (1e3 if k != "theta" else 1 / _DEG)}
            for k, v in self.extents.items()
        }
        for k in ext:
            ext[k]["half_range"] = (ext[k]["max"] - ext[k]["min"]) / 2
            ext[k]["paper_half_range"] = PAPER["half_range_mm_deg"][k]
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
            "box": None if self.box is None else {**self.box.to_dict(), "paper_dims_mm": list(PAPER["cube_mm"].values()), "paper_volume_cm3": PAPER["cube_volume_cm3"]},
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


def paper_comparison(result: "WorkspaceResult") -> list[dict]:
    """Rows (quantity, model, paper, difference, unit, note) comparing a result with the paper's figures."""
    s = result.summary()
    rows = []
    for a, unit in (("x", "mm"), ("y", "mm"), ("z", "mm"), ("theta", "deg")):
        e = s["extents_mm_deg"][a]
        ne = s["neutral_axis_extents_mm_deg"][a]
        paper = PAPER["half_range_mm_deg"][a]
        note = "input: the θ limit is a constraint" if a == "theta" and result.constraints.theta_limits else ""
        rows.append({"quantity": f"{a} half-range, whole workspace", "model": e["half_range"], "paper": paper,
                     "unit": unit, "note": note})
        rows.append({"quantity": f"{a} half-range, along {a} through the neutral pose",
                     "model": (ne["max"] - ne["min"]) / 2, "paper": paper, "unit": unit, "note": note})
    if s["box"] is not None:
        for k, a in enumerate(("x", "y", "z")):
            rows.append({"quantity": f"largest box, {a} side ({result.rotation.describe()})",
                         "model": s["box"]["dims_mm"][k], "paper": PAPER["cube_mm"][a], "unit": "mm", "note": ""})
        rows.append({"quantity": "largest box, volume", "model": s["box"]["volume_cm3"],
                     "paper": PAPER["cube_volume_cm3"], "unit": "cm³", "note": ""})
    for r in rows:
        r["difference"] = r["model"] - r["paper"]
    return rows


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
            raise ValueError(
                f"the grid's θ axis [{math.degrees(th[0]):g}°, {math.degrees(th[-1]):g}°] does not cover the rotation "
                f"range [{math.degrees(rot.low):g}°, {math.degrees(rot.high):g}°]"
            )
        return np.all(ok[..., sel], axis=-1)
    need = int(math.ceil(rot.total / dth - 1e-9)) + 1  # samples spanning at least `total`
    if need > th.size:
        raise ValueError(
            f"the grid's θ axis spans {math.degrees(th[-1] - th[0]):g}°, less than the required total rotation "
            f"{math.degrees(rot.total):g}°"
        )
    # a run of `need` consecutive passing θ samples: sliding window sum
    c = np.cumsum(np.concatenate([np.zeros(ok.shape[:-1] + (1,), dtype=np.int32), ok.astype(np.int32)], axis=-1), axis=-1)
    win = c[..., need:] - c[..., :-need]
    return np.any(win == need, axis=-1)


def _grid_poses(grid: GridSpec, z_index: int | None = None) -> np.ndarray:
    x, y, z, th = (grid.axis(a) for a in ("x", "y", "z", "theta"))
    if z_index is not None:
        z = z[z_index : z_index + 1]
    X, Y, Z, T = np.meshgrid(x, y, z, th, indexing="ij")
    return np.stack([X, Y, Z, T], axis=-1).reshape(-1, 4)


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
        ev = evaluate_poses(model, poses, constraints)
        okp = ev.ok.reshape(pts.shape[0], ths.size)
        if rot.mode == "range":
            good = np.all(okp)
        else:
            need = int(math.ceil(rot.total / grid.step("theta") - 1e-9)) + 1
            good = all(_runs_longest(r) >= need for r in okp)
        if good:
            return Box(b.low, b.high, verified=True, shrink=s)
    return Box(box.low, box.high, verified=False, shrink=0.0)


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
    grid : GridSpec
    constraints : Constraints
    rotation : RotationRequirement
        What the constant-orientation workspace (and so the inscribed box and cube) requires of a position.
    memory_limit : int, optional
        Bytes the analysis may use (default: half the machine's available memory); checked before work starts.
    progress : callable, optional
        Called with the number of poses done after each batch.

    Raises
    ------
    ValueError
        A grid that needs more memory than allowed, or a rotation requirement the grid cannot resolve.
    """
    need = grid.memory_estimate()
    limit = memory_limit if memory_limit is not None else _available_memory() // 2
    if need > limit:
        raise ValueError(
            f"the grid has {grid.size:,} poses and needs about {need / 2**30:.2f} GiB, more than the "
            f"{limit / 2**30:.2f} GiB allowed: use a coarser resolution"
        )
    _oriented(np.zeros((1, grid.theta[2]), dtype=bool), grid, rotation)  # validates the θ axis before the work
    if constraints.theta_limits is not None:
        t0, t1 = constraints.theta_limits
        if t1 < grid.theta[0] or t0 > grid.theta[1]:
            raise ValueError(
                f"contradictory settings: θ limits [{math.degrees(t0):g}°, {math.degrees(t1):g}°] lie outside the grid's "
                f"θ range [{math.degrees(grid.theta[0]):g}°, {math.degrees(grid.theta[1]):g}°]"
            )
        width = t1 - t0
        need = rotation.total if rotation.mode == "total" else rotation.high - rotation.low
        if need > width + 1e-9:
            raise ValueError(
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


def _available_memory() -> int:
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 8 * 2**30


def constraints_to_dict(c: Constraints) -> dict:
    return asdict(c)
