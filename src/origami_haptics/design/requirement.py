"""What every design of a space is asked to do (:class:`Requirement`) and how a sweep draws designs
(:class:`Sampling`); split from :mod:`origami_haptics.design.space`, which re-exports both."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from origami_haptics.errors import InputError

__all__ = ["Requirement", "Sampling", "check_parameter_value"]

_DEG = math.pi / 180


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
    min_box_side_mm, max_base_mm, max_height_mm : float
        Size constraints of a feasible design: least side of its box [mm] (0: none), largest footprint side
        ``base_size`` [mm] and largest depth of the box's lowest face ``height`` [mm] (inf: none).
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
    min_box_side_mm: float = 0.0
    max_base_mm: float = math.inf
    max_height_mm: float = math.inf
    verify_faces: int = 12
    friction: bool = True

    def __post_init__(self) -> None:
        for name in ("rotation_deg", "step_mm", "coarse_step_mm", "theta_step_deg", "min_shear_N", "min_normal_N",
                     "min_torque_Nmm", "min_speed_mm_s", "min_box_side_mm", "max_base_mm", "max_height_mm"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise InputError(f"requirement {name} must be a number, got {v!r} ({type(v).__name__}); write it "
                                 "without quotes")
        if not isinstance(self.force_limit, str):
            raise InputError(f"requirement force_limit must be a string, got {self.force_limit!r}")
        if not isinstance(self.friction, bool):
            raise InputError(f"requirement friction must be true or false, got {self.friction!r}")
        if isinstance(self.verify_faces, bool) or not isinstance(self.verify_faces, int) or self.verify_faces < 2:
            raise InputError(f"requirement verify_faces must be an integer >= 2, got {self.verify_faces!r}")
        for name in ("rotation_deg", "step_mm", "coarse_step_mm", "theta_step_deg"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"requirement {name} must be a finite number > 0, got {v}")
        for name in ("min_shear_N", "min_normal_N", "min_torque_Nmm", "min_speed_mm_s", "min_box_side_mm"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"requirement {name} must be a finite number >= 0, got {v}")
        for name in ("max_base_mm", "max_height_mm"):
            v = getattr(self, name)
            if not v > 0:  # inf (the default) sets no limit
                raise InputError(f"requirement {name} must be a number > 0 [mm] (inf for no limit), got {v}")
        if self.coarse_step_mm < self.step_mm:
            raise InputError(f"requirement coarse_step_mm ({self.coarse_step_mm}) must be >= step_mm ({self.step_mm})")
        k = math.log2(self.coarse_step_mm / self.step_mm)
        if abs(k - round(k)) > 1e-9:
            raise InputError(f"requirement coarse_step_mm ({self.coarse_step_mm}) must be step_mm ({self.step_mm}) × 2^k")
        try:
            if any(isinstance(v, (bool, str)) for ax in self.bounds_mm for v in ax):
                raise TypeError
            b = tuple(tuple(float(v) for v in ax) for ax in self.bounds_mm)
        except (TypeError, ValueError):
            raise InputError(f"requirement bounds_mm must be three (low, high) pairs of numbers [mm], got "
                             f"{self.bounds_mm!r}") from None
        if len(b) != 3 or any(len(ax) != 2 or not ax[0] < ax[1] for ax in b):
            raise InputError(f"requirement bounds_mm must be three (low, high) pairs with low < high, got {self.bounds_mm!r}")
        object.__setattr__(self, "bounds_mm", b)


@dataclass(frozen=True)
class Sampling:
    """How ``sweep`` draws designs: ``method`` "sobol" (scrambled Sobol sequence, ``n`` designs; the default: the
    first n points of the sequence, so a sweep grown from n to n' > n re-uses the n designs done), "lhs" (Latin
    hypercube, ``n`` designs; a larger n draws different designs) or "grid" (``levels`` per free parameter).

    Attributes
    ----------
    method : str
    n, levels : int
        Designs of a Sobol or Latin-hypercube sample (≥ 1); values per free parameter of a grid (≥ 2: levels^d
        designs).
    seed : int
        Seed of the scrambling (Sobol) or of the Latin hypercube.
    """

    method: str = "sobol"
    n: int = 2000
    levels: int = 4
    seed: int = 0

    def __post_init__(self) -> None:
        if self.method not in ("sobol", "lhs", "grid"):
            raise InputError(f"sampling method must be 'sobol', 'lhs' or 'grid', got {self.method!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise InputError(f"sampling seed must be an integer, got {self.seed!r}")
        for name, lo in (("n", 1), ("levels", 2)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise InputError(f"sampling {name} must be an integer >= {lo}, got {v!r}")


#: Largest magnitude of a value in each SI unit that a fingertip device can have: a larger one was almost certainly
#: written in display units (mm, degrees), and every design would then fail ("home_unreachable"), so it is refused.
_PLAUSIBLE = {"m": (0.5, "millimetres", 1e-3, "m"), "rad": (2 * math.pi, "degrees", _DEG, "rad")}


def check_parameter_value(name: str, key: str, value: Any, unit: str) -> float:
    """A parameter's ``key`` (low, high or value) as a float in SI, refused with the key named when it is not a
    number (a string, a bool) or looks like a display unit (a length over 0.5 m, an angle over 2π rad).

    Parameters
    ----------
    name, key : str
        Parameter name and key, for the message.
    value : object
        The value as read from TOML.
    unit : str
        The parameter's SI unit ("m", "rad", "-", ...).

    Returns
    -------
    float

    Raises
    ------
    InputError
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"parameter {name}: {key} must be a number in {unit or 'its SI unit'}, got {value!r} "
                         f"({type(value).__name__}); write it without quotes")
    v = float(value)
    lim = _PLAUSIBLE.get(unit)
    if lim is not None and math.isfinite(v) and abs(v) > lim[0]:
        raise InputError(f"parameter {name}: {key} = {value!r} {unit} is above {lim[0]:g} {unit}: it looks like "
                         f"{lim[1]}; the space takes SI units ({v:g} {lim[1]} = {v * lim[2]:g} {lim[3]})")
    return v
