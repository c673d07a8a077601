"""What every design of a space is asked to do (:class:`Requirement`) and how a sweep draws designs
(:class:`Sampling`); split from :mod:`origami_haptics.design.space`, which re-exports both."""

from __future__ import annotations

import math
from dataclasses import dataclass

from origami_haptics.errors import InputError

__all__ = ["Requirement", "Sampling"]


@dataclass(frozen=True)
class Requirement:
    """What each design is analysed for and must meet (paper units where the name says so).

    Attributes
    ----------
    rotation_deg, theta_step_deg : float
        Half-range R (every box position must reach every tactor θ in ±R), spacing of the tactor θ samples [deg].
    step_mm, coarse_step_mm : float
        Finest position step of the box search, and the first (full-grid) step, ``step_mm`` × 2^k [mm].
    bounds_mm : tuple of three (low, high) pairs
        Position bounds of the search along x, y, z [mm].
    force_limit : str
        Actuator limit of the forces: a name of ``mechanism.statics.LIMIT_NAMES`` or "combined".
    min_shear_N, min_normal_N, min_torque_Nmm : float
        Least shear (F±x, F±y) [N], normal force (F±z) [N] and tactor torque (Mz±) [N·mm] over the box of a
        feasible design.
    min_speed_mm_s : float
        Least tactor speed over the box reachable in every direction with the motors at their no-load speed
        (objective ``min_speed``) [mm/s] of a feasible design; 0 (default) sets no threshold. It is what a higher
        gear ratio costs: the speed falls as 1/N while the current-limited forces grow as N.
    verify_faces : int
        n of the n × n sample of each box face checked off the grid (as in the full analysis); a count ≥ 2.
    friction : bool
        Friction-aware forces and torques (default True): the current limits lose the dry friction η N τ_c of motor
        and gearhead that the simulated plant applies (:func:`origami_haptics.mechanism.statics.force_capability`
        with ``friction=True``; 0.96 mN·m at the paper's gearhead output, from docs/device-facts.md §3 ``mot.kt``, ``mot.R``,
        ``mot.n0``). False gives the frictionless upper bound that ``ohd workspace`` reports.
    """

    rotation_deg: float = 45.0
    step_mm: float = 1.0
    coarse_step_mm: float = 4.0
    theta_step_deg: float = 2.5
    bounds_mm: tuple = ((-25.0, 25.0), (-25.0, 25.0), (-55.0, -2.0))
    force_limit: str = "combined"
    min_shear_N: float = 1.0
    min_normal_N: float = 1.5
    min_torque_Nmm: float = 0.0
    min_speed_mm_s: float = 0.0
    verify_faces: int = 12
    friction: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.friction, bool):
            raise InputError(f"requirement friction must be true or false, got {self.friction!r}")
        if isinstance(self.verify_faces, bool) or not isinstance(self.verify_faces, int) or self.verify_faces < 2:
            raise InputError(f"requirement verify_faces must be an integer >= 2, got {self.verify_faces!r}")
        for name in ("rotation_deg", "step_mm", "coarse_step_mm", "theta_step_deg"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"requirement {name} must be a finite number > 0, got {v}")
        for name in ("min_shear_N", "min_normal_N", "min_torque_Nmm", "min_speed_mm_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"requirement {name} must be a finite number >= 0, got {v}")
        if self.coarse_step_mm < self.step_mm:
            raise InputError(f"requirement coarse_step_mm ({self.coarse_step_mm}) must be >= step_mm ({self.step_mm})")
        k = math.log2(self.coarse_step_mm / self.step_mm)
        if abs(k - round(k)) > 1e-9:
            raise InputError(f"requirement coarse_step_mm ({self.coarse_step_mm}) must be step_mm ({self.step_mm}) × 2^k")
        b = tuple(tuple(float(v) for v in ax) for ax in self.bounds_mm)
        if len(b) != 3 or any(len(ax) != 2 or not ax[0] < ax[1] for ax in b):
            raise InputError(f"requirement bounds_mm must be three (low, high) pairs with low < high, got {self.bounds_mm!r}")
        object.__setattr__(self, "bounds_mm", b)


@dataclass(frozen=True)
class Sampling:
    """How ``sweep`` draws designs: ``method`` "lhs" (Latin hypercube, ``n`` designs) or "grid" (``levels`` per
    free parameter).

    Attributes
    ----------
    method : str
    n, levels : int
        Designs of a Latin hypercube (≥ 1); values per free parameter of a grid (≥ 2: levels^d designs).
    seed : int
        Seed of the Latin hypercube.
    """

    method: str = "lhs"
    n: int = 2000
    levels: int = 4
    seed: int = 0

    def __post_init__(self) -> None:
        if self.method not in ("lhs", "grid"):
            raise InputError(f"sampling method must be 'lhs' or 'grid', got {self.method!r}")
        for name, lo in (("n", 1), ("levels", 2)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise InputError(f"sampling {name} must be an integer >= {lo}, got {v!r}")
