"""Inputs of a workspace analysis: the pose grid, the constraints and the rotation requirement (SI units).

Split from :mod:`origami_haptics.workspace.analysis` (which re-exports every name); the constraint table is in
that module's docstring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from origami_haptics.mechanism.statics import LIMIT_NAMES
from origami_haptics.errors import InputError

__all__ = ["GridSpec", "RotationRequirement", "Constraints", "CONSTRAINT_NAMES", "FORCE_COLUMNS"]

_DEG = math.pi / 180
CONSTRAINT_NAMES = ("reach", "mode", "leg_limits", "fourbar", "condition", "theta", "force", "connected")
_BIT = {name: 1 << i for i, name in enumerate(CONSTRAINT_NAMES)}
FORCE_COLUMNS = ("F+x", "F-x", "F+y", "F-y", "F+z", "F-z", "Mz+", "Mz-", "F_any")

#: Bytes of working memory per pose of a grid analysis (flags, leg angles, Jacobian, force maps, temporaries).
_BYTES_PER_POSE = 200


@dataclass(frozen=True)
class GridSpec:
    """A regular grid over the pose space: (low, high, count) per axis, SI units (m, rad).

    The default covers more than the device can reach: x, y ±20 mm, z from −40 to −4 mm, θ ±45°, about
    2.3 million poses (41 × 41 × 37 × 37) at 1 mm and 2.5° steps.

    Attributes
    ----------
    x, y, z : tuple (low, high, count)
        Position axes: bounds [m] and number of samples (≥ 2).
    theta : tuple (low, high, count)
        Rotation axis: bounds [rad] and number of samples (≥ 2).
    """

    x: tuple[float, float, int] = (-0.020, 0.020, 41)
    y: tuple[float, float, int] = (-0.020, 0.020, 41)
    z: tuple[float, float, int] = (-0.040, -0.004, 37)
    theta: tuple[float, float, int] = (-45 * _DEG, 45 * _DEG, 37)

    def __post_init__(self) -> None:
        for name in ("x", "y", "z", "theta"):
            spec = getattr(self, name)
            if not isinstance(spec, (tuple, list)) or len(spec) != 3:
                raise InputError(f"grid axis {name} must be (low, high, count), got {spec!r}")
            lo, hi, n = spec
            if not (isinstance(n, (int, np.integer)) and not isinstance(n, bool)):
                raise InputError(f"grid axis {name}: count must be an integer, got {n!r}")
            if n < 2:
                raise InputError(f"grid axis {name}: count must be at least 2, got {n}")
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise InputError(f"grid axis {name}: bounds must be finite, got ({lo}, {hi})")
            if not lo < hi:
                raise InputError(f"grid axis {name}: low ({lo}) must be below high ({hi})")
            object.__setattr__(self, name, (float(lo), float(hi), int(n)))

    @classmethod
    def from_steps(cls, step_mm: float, step_deg: float, **bounds: tuple[float, float]) -> "GridSpec":
        """Grid with the given step [mm, deg] over bounds given in SI (default: the default bounds).

        Parameters
        ----------
        step_mm : float
            Position step [mm].
        step_deg : float
            Rotation step [degrees].
        **bounds : (float, float)
            (low, high) per axis by name: ``x``, ``y``, ``z`` [m], ``theta`` [rad].

        Returns
        -------
        GridSpec
            Samples from each low at the step; high is rounded to a whole number of steps.
        """
        if not (math.isfinite(step_mm) and step_mm > 0):
            raise InputError(f"position step must be a finite number > 0 mm, got {step_mm}")
        if not (math.isfinite(step_deg) and step_deg > 0):
            raise InputError(f"rotation step must be a finite number > 0 degrees, got {step_deg}")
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
        """Sample counts (nx, ny, nz, nθ)."""
        return (self.x[2], self.y[2], self.z[2], self.theta[2])

    @property
    def size(self) -> int:
        """Number of poses of the grid."""
        return int(np.prod(self.shape))

    def axis(self, name: str) -> np.ndarray:
        """The samples of one axis.

        Parameters
        ----------
        name : str
            "x", "y", "z" or "theta".

        Returns
        -------
        numpy.ndarray, shape (count,)
            Sample values [m; rad for theta].
        """
        lo, hi, n = getattr(self, name)
        return np.linspace(lo, hi, n)

    def step(self, name: str) -> float:
        """The spacing of one axis.

        Parameters
        ----------
        name : str
            "x", "y", "z" or "theta".

        Returns
        -------
        float
            Step [m; rad for theta].
        """
        lo, hi, n = getattr(self, name)
        return (hi - lo) / (n - 1)

    def memory_estimate(self) -> int:
        """Bytes the analysis needs for this grid.

        Returns
        -------
        int
            Estimated working memory [bytes].
        """
        return self.size * _BYTES_PER_POSE


@dataclass(frozen=True)
class RotationRequirement:
    """What the constant-orientation workspace asks of a position.

    ``mode="range"``: every θ in [low, high] reachable. ``mode="total"``: some contiguous θ interval of width at
    least ``total`` reachable (the paper's "minimum 60° total rotation").

    Attributes
    ----------
    mode : str
        "range" or "total".
    low, high : float
        The θ range of ``mode="range"`` [rad].
    total : float
        Least width of the reachable θ interval of ``mode="total"`` [rad].
    """

    mode: str = "total"
    low: float = -30 * _DEG
    high: float = 30 * _DEG
    total: float = 60 * _DEG

    def __post_init__(self) -> None:
        if self.mode not in ("range", "total"):
            raise InputError(f"rotation requirement mode must be 'range' or 'total', got {self.mode!r}")
        for name in ("low", "high", "total"):
            if not math.isfinite(getattr(self, name)):
                raise InputError(f"rotation requirement {name} must be finite, got {getattr(self, name)}")
        if self.mode == "range" and not self.low < self.high:
            raise InputError(f"rotation range is empty: low {self.low} rad must be below high {self.high} rad")
        if self.mode == "total" and not self.total > 0:
            raise InputError(f"total rotation must be > 0 rad, got {self.total}")

    def describe(self) -> str:
        """The requirement in words.

        Returns
        -------
        str
            Angles in degrees.
        """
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

    Attributes
    ----------
    leg_limits : bool
        Apply the leg-angle limits.
    leg_angle_range : (float, float) or None
        Leg-angle limits [rad] instead of the model's (``leg_angle_min``, ``leg_angle_max``).
    fourbar : bool
        Require the four-bar to close.
    motor_angle_window : (float, float) or None
        Allowed motor angle ψ [rad] (with ``fourbar``).
    max_condition : float or None
        Largest condition number of diag(1, 1, 1, h/2)·J (dimensionless, ≥ 1).
    theta_limits : (float, float) or None
        Allowed rotation θ of the travelling plate [rad].
    min_force : float or None
        Least force in every direction [N].
    min_torque : float or None
        Least torque about z, both ways [N·m].
    force_limit : str
        Actuator limit of the force capability: a name of ``mechanism.statics.LIMIT_NAMES`` or "combined" (per
        leg the tightest of the continuous limits).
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
            raise InputError(f"max_condition must be a finite number >= 1, got {self.max_condition}")
        for name in ("min_force", "min_torque"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0):
                raise InputError(f"{name} must be a finite number >= 0, got {v}")
        for name in ("theta_limits", "motor_angle_window", "leg_angle_range"):
            v = getattr(self, name)
            if v is not None:
                if len(v) != 2 or not all(math.isfinite(x) for x in v):
                    raise InputError(f"{name} must be two finite angles [rad], got {v!r}")
                if not v[0] < v[1]:
                    raise InputError(f"{name} is empty: {v[0]} rad is not below {v[1]} rad")
        names = LIMIT_NAMES + ("combined",)
        if self.force_limit not in names:
            raise InputError(f"force_limit must be one of {names}, got {self.force_limit!r}")

    def enabled(self) -> tuple[str, ...]:
        """The constraints switched on.

        Returns
        -------
        tuple of str
            Names of ``CONSTRAINT_NAMES`` ("reach" and "mode" always; a grid analysis adds "connected").
        """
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
        """The constraints in words.

        Returns
        -------
        str
            Angles in degrees, forces in N, torques in N·mm.
        """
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


def _grid_poses(grid: GridSpec, z_index: int | None = None) -> np.ndarray:
    x, y, z, th = (grid.axis(a) for a in ("x", "y", "z", "theta"))
    if z_index is not None:
        z = z[z_index : z_index + 1]
    X, Y, Z, T = np.meshgrid(x, y, z, th, indexing="ij")
    return np.stack([X, Y, Z, T], axis=-1).reshape(-1, 4)


def _available_memory() -> int:
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 8 * 2**30

