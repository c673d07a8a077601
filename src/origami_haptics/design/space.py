"""The design space: which model parameters vary, within which bounds, and what every design is asked to do.

A space is read from TOML (:func:`load_space`). Parameters are named ``section.field`` after the device model
(SI units, as in a model TOML: m, rad) plus three design-only names:

=====================================  ========================================================================
name                                   meaning
=====================================  ========================================================================
``transmission.rotation_amplification``  r = θ_tactor / θ_plate of a belt-and-pulley stage between the travelling
                                       plate and the tactor (issue 17; Pierrot's Par4). Default: the base
                                       model's ``geometry.rotation_amplification`` (1 on the paper's device). The
                                       evaluation analyses the plate (its model with r = 1) and applies r
                                       itself: the rotation the tactor sees (×r), the torque it receives (÷r,
                                       lossless) and the θ row of the condition number (×r). An exported design
                                       carries r in ``geometry.rotation_amplification`` (issue 24), which
                                       kinematics, statics and the simulated device honour (pose θ is the
                                       tactor's).
``constraints.theta_limit``            half-range of the plate's own rotation [rad] (the ±30° the paper reports
                                       for the origami plate; an input of the workspace analysis, default 30°).
``geometry.joint_offset``              half-side a of the square of actuated joints: P_i = (±a, ±a, 0) [m]
                                       (the paper's 14.85 mm).
=====================================  ========================================================================

Each parameter is ``{low = .., high = ..}`` (free) or ``{value = ..}`` (fixed). The home pose of a re-dimensioned
device is placed automatically (``home = "auto"``, the default) when the base model's home pose is out of its
reach: at x = y = θ = 0, at the height where the legs sit closest to the paper's home leg angle (74.43°,
docs/device-facts.md §2), so that a longer or shorter leg keeps the same home configuration (a design that
reaches the base home pose keeps it, so the paper's design is evaluated unchanged). An unreachable neutral pose
is moved to the home pose; a best design's neutral pose is set to its box centre when it is written out. With ``home = "model"`` the base model's home pose is kept (a design that cannot reach it is
infeasible, with that reason).

Gear ratio (``gearhead.ratio``, free in the default space): N is treated as continuous and the rest of the gearhead
is kept for every N -- efficiency 0.68 and the output torque ratings 10 / 20 mN·m of the paper's three-stage 57:1
GPX06 A (docs/device-facts.md ``gh.eta``, ``gh.tau``), and the dry friction at the motor shaft, before the gear, reflected as η N τ_c.
That is an assumption (the fact sheet has no ratings for other ratios), but within the default bounds (30 to 100)
it does not move the forces: the friction-aware limit is the 0.1 A current limit, η N (k_t · 0.1 A − τ_c) =
N × 0.0893 mN·m (``amp.Ilim``, ``mot.kt``, ``gh.eta``; τ_c from ``mot.n0`` and ``mot.R``), which reaches the
10 mN·m continuous rating only at N ≈ 112. What a larger N costs is speed and inertia: a gearhead output turns at
most at ω0/N (``mot.n0``: 1833 rad/s at the motor), so the objective ``min_speed`` falls as 1/N while forces and
torques grow as N, and the rotor's reflected inertia (``reflected_mass``, ``reflected_inertia``) grows as N². The
default objectives include ``-min_speed`` (and a space may require ``min_speed_mm_s``), so the Pareto front shows
that trade instead of every best design sitting at the upper bound of N.

The ``[requirement]`` table sets the analysis every design gets (the constant-orientation box at a tactor
rotation of ±``rotation_deg``, on a ``step_mm`` grid searched coarse-to-fine from ``coarse_step_mm``) and the
thresholds a design must meet to count as feasible in ``optimise`` and ``show`` (``min_shear_N``,
``min_normal_N``, ``min_torque_Nmm``, ``min_speed_mm_s``). Forces are friction-aware unless ``friction = false`` (the dry friction of
motor and gearhead comes off the current limits, as in the friction-aware row of ``ohd forces``; see
:class:`~origami_haptics.design.requirement.Requirement`).

Example
-------
>>> space = DesignSpace.default()
>>> [p.name for p in space.free][:2]
['geometry.rod_length', 'geometry.arm_length']
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from origami_haptics.design.objectives import OBJECTIVES
from origami_haptics.design.requirement import Requirement, Sampling, check_parameter_value
from origami_haptics.errors import InputError, ModelError
from origami_haptics.model.params import DeviceModel, default_model

__all__ = ["Parameter", "Requirement", "Sampling", "DesignSpace", "load_space", "space_toml", "design_id", "apply_design",
           "PSEUDO_PARAMETERS", "PAPER_HOME_LEG_ANGLE", "parameter_unit"]

_DEG = math.pi / 180
#: Leg angle at the paper's home pose [rad] (docs/device-facts.md §2: ψ = 83.2° at q = 74.43°).
PAPER_HOME_LEG_ANGLE = 74.43 * _DEG
#: Design-only parameters and their defaults (module docstring).
PSEUDO_PARAMETERS = {
    "transmission.rotation_amplification": 1.0,
    "constraints.theta_limit": 30 * _DEG,
    "geometry.joint_offset": 0.01485,
}
_PSEUDO_UNITS = {"transmission.rotation_amplification": "-", "constraints.theta_limit": "rad",
                 "geometry.joint_offset": "m"}


def _model_scalars(model: DeviceModel) -> dict[str, float]:
    out = {}
    for sec in ("geometry", "limits", "fourbar", "motor", "gearhead", "amplifier", "mechanism"):
        obj = getattr(model, sec)
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if isinstance(v, float) and f.name != "rotation_amplification":  # named transmission.* here
                out[f"{sec}.{f.name}"] = v
    return out


def parameter_unit(name: str, base: DeviceModel) -> str:
    """SI unit of a design parameter (the model field's, or the design-only name's).

    Parameters
    ----------
    name : str
        ``section.field`` or a name of :data:`PSEUDO_PARAMETERS`.
    base : DeviceModel
        The model whose field metadata gives the unit.

    Returns
    -------
    str
        "m", "rad", "-", ... (empty when unknown).
    """
    if name in _PSEUDO_UNITS:
        return _PSEUDO_UNITS[name]
    sec, key = name.split(".", 1)
    for f in dataclasses.fields(getattr(base, sec)):
        if f.name == key:
            return str(f.metadata.get("unit", ""))
    return ""




@dataclass(frozen=True)
class Parameter:
    """One design parameter: ``name`` (``section.field``), bounds [SI] when free, or a fixed ``value``.

    Attributes
    ----------
    name : str
        ``section.field`` of the device model, or a design-only name of :data:`PSEUDO_PARAMETERS`.
    low, high, value : float or None
        Bounds of a free parameter or value of a fixed one (None where unused), in the field's SI unit (m, rad,
        kg, ...; dimensionless for a ratio such as ``gearhead.ratio``).
    """

    name: str
    low: float | None = None
    high: float | None = None
    value: float | None = None

    def __post_init__(self) -> None:
        if self.value is None:
            if self.low is None or self.high is None:
                raise InputError(f"parameter {self.name}: give low and high (free) or value (fixed)")
            if not (math.isfinite(self.low) and math.isfinite(self.high)):
                raise InputError(f"parameter {self.name}: bounds must be finite, got ({self.low}, {self.high})")
            if not self.low < self.high:
                raise InputError(f"parameter {self.name}: low ({self.low}) must be below high ({self.high})")
        elif not math.isfinite(self.value):
            raise InputError(f"parameter {self.name}: value must be finite, got {self.value}")

    @property
    def free(self) -> bool:
        """True when the parameter varies (bounds given, no ``value``)."""
        return self.value is None


@dataclass(frozen=True)
class DesignSpace:
    """Parameters, requirement, sampling and the base model the designs modify.

    Attributes
    ----------
    name : str
        Name of the space (a design's model is named ``<name>-<design_id>``).
    parameters : tuple of Parameter
        Free and fixed parameters (at least one free).
    requirement, sampling : Requirement, Sampling
        The analysis each design gets (and its thresholds); how ``sweep`` draws designs.
    home : str
        "auto" (place an unreachable home pose, module docstring) or "model" (keep the base model's).
    objectives : tuple of str
        Names of :data:`~origami_haptics.design.objectives.OBJECTIVES` to minimise; a "-" prefix maximises.
    base : DeviceModel
    source : str
        Where the space came from (its TOML file, or "default"); the provenance of exported designs.
    """

    name: str
    parameters: tuple[Parameter, ...]
    requirement: Requirement = field(default_factory=Requirement)
    sampling: Sampling = field(default_factory=Sampling)
    home: str = "auto"
    objectives: tuple[str, ...] = ("-box_volume", "base_size", "-min_torque", "-min_speed")
    base: DeviceModel = field(default_factory=default_model)
    source: str = ""

    def __post_init__(self) -> None:
        known = set(_model_scalars(self.base)) | set(PSEUDO_PARAMETERS)
        seen = set()
        for p in self.parameters:
            if p.name not in known:
                raise InputError(f"unknown design parameter {p.name!r}; known: {sorted(known)}")
            if p.name in seen:
                raise InputError(f"design parameter {p.name!r} given twice")
            seen.add(p.name)
            for key in ("low", "high", "value"):
                if getattr(p, key) is not None:
                    check_parameter_value(p.name, key, getattr(p, key), parameter_unit(p.name, self.base))
        if self.home not in ("auto", "model"):
            raise InputError(f"home must be 'auto' or 'model', got {self.home!r}")
        for o in self.objectives:
            if o.lstrip("-") not in OBJECTIVES:
                raise InputError(f"unknown objective {o!r}; known: {sorted(OBJECTIVES)} (prefix '-' to maximise)")
        if not self.free:
            raise InputError("the design space has no free parameter")

    @property
    def free(self) -> tuple[Parameter, ...]:
        """The free parameters, in the order of a design vector."""
        return tuple(p for p in self.parameters if p.free)

    @property
    def fixed(self) -> dict[str, float]:
        """The fixed parameters, {name: value} in each field's SI unit."""
        return {p.name: float(p.value) for p in self.parameters if not p.free}  # type: ignore[arg-type]

    def paper_values(self) -> dict[str, float]:
        """The base (paper's) design in this space's free parameters: {name: value}, each in its SI unit.

        Returns
        -------
        dict of str to float
        """
        scal = {**_model_scalars(self.base), **PSEUDO_PARAMETERS}
        scal["geometry.joint_offset"] = float(abs(self.base.geometry.joint_centres[0][0]))
        scal["transmission.rotation_amplification"] = self.base.geometry.rotation_amplification
        return {p.name: float(scal[p.name]) for p in self.free}

    def values(self, x: np.ndarray) -> dict[str, float]:
        """Free-parameter vector → {name: value} (same units).

        Parameters
        ----------
        x : array_like, shape (d,)
            Values of the free parameters in the order of :attr:`free`, each in its SI unit.

        Returns
        -------
        dict of str to float
        """
        return {p.name: float(v) for p, v in zip(self.free, np.asarray(x, dtype=float))}

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the free parameters.

        Returns
        -------
        tuple of numpy.ndarray, shape (d,) each
            (low, high) in the order of :attr:`free`, each in its parameter's SI unit.
        """
        return (np.array([p.low for p in self.free], dtype=float), np.array([p.high for p in self.free], dtype=float))

    def sample(self, sampling: Sampling | None = None, include_paper: bool = True) -> list[dict[str, float]]:
        """Designs to sweep: the paper's design first (always, unless ``include_paper`` is False), then the samples.

        Parameters
        ----------
        sampling : Sampling, optional
            How to draw (default: the space's ``sampling``).
        include_paper : bool
            Put the paper's design (:meth:`paper_values`) first.

        Returns
        -------
        list of dict of str to float
            One {name: value} per design, free parameters in their SI units.
        """
        s = sampling or self.sampling
        lo, hi = self.bounds()
        if s.method == "grid":
            axes = [np.linspace(a, b, s.levels) for a, b in zip(lo, hi)]
            pts = np.array(list(itertools.product(*axes)))
        elif s.method == "sobol":
            import warnings

            from scipy.stats import qmc

            # the first n points of one scrambled sequence: a larger n keeps the smaller n's designs (a grown sweep
            # re-uses them); n need not be a power of two (scipy warns that the balance is then not exact)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                pts = lo + qmc.Sobol(d=lo.size, scramble=True, seed=s.seed).random(s.n) * (hi - lo)
        else:
            from scipy.stats import qmc

            pts = lo + qmc.LatinHypercube(d=lo.size, seed=s.seed).random(s.n) * (hi - lo)
        out = [self.paper_values()] if include_paper else []
        out += [self.values(p) for p in pts]
        return out

    @classmethod
    def default(cls) -> "DesignSpace":
        """The default space: leg, plate and base dimensions, the amplification ratio (1.5 to 2.5, the least that
        reaches ±45° with the plate's ±30° and more) and the gearhead ratio (30 to 100; the gearhead's torque
        ratings are kept, module docstring) free; ±45° required at the tactor; objectives box volume (max), base
        size (min), tactor torque (max) and tactor speed at the motors' no-load speed (max).

        Returns
        -------
        DesignSpace
        """
        m = default_model().geometry
        return cls(
            name="default",
            source="default",
            parameters=(
                Parameter("geometry.rod_length", 0.010, 0.024),
                Parameter("geometry.arm_length", 0.012, 0.026),
                Parameter("geometry.joint_offset", 0.010, 0.020),
                Parameter("geometry.plate_offset_x", 0.008, 0.016),
                Parameter("geometry.plate_offset_y", 0.003, 0.008),
                Parameter("transmission.rotation_amplification", 1.5, 2.5),
                Parameter("gearhead.ratio", 30.0, 100.0),
                Parameter("geometry.plate_length", value=m.plate_length),
            ),
        )

    def to_dict(self) -> dict[str, Any]:
        """The space as plain (JSON-ready) data, without the base model.

        Returns
        -------
        dict
            ``name``, ``home``, ``objectives``, ``requirement``, ``sampling`` and ``parameters`` (SI units).
        """
        return {
            "name": self.name,
            "home": self.home,
            "objectives": list(self.objectives),
            "requirement": dataclasses.asdict(self.requirement),
            "sampling": dataclasses.asdict(self.sampling),
            "parameters": {p.name: ({"value": p.value} if not p.free else {"low": p.low, "high": p.high})
                           for p in self.parameters},
            "source": self.source,
        }


def space_toml(space: DesignSpace) -> str:
    """A design space as the TOML text :func:`load_space` reads (a template to edit; the base model is not
    written: a ``model = "FILE"`` key names one).

    Parameters
    ----------
    space : DesignSpace

    Returns
    -------
    str
        TOML text (parameters in SI units; requirement keys carry their unit in the name).
    """
    import tomli_w

    d = space.to_dict()
    d.pop("source")
    d["requirement"]["bounds_mm"] = {a: list(b) for a, b in zip("xyz", d["requirement"]["bounds_mm"])}
    d["parameters"] = {k: {kk: vv for kk, vv in v.items() if vv is not None} for k, v in d["parameters"].items()}
    head = ("# origami-haptics design space (ohd design sweep|optimise FILE). Parameters in the model's SI units\n"
            "# (m, rad): {low, high} is free, {value} is fixed. Requirement keys carry their unit in the name.\n")
    return head + tomli_w.dumps(d)


def load_space(path: str | Path) -> DesignSpace:
    """Read a design space from TOML (module docstring); errors name the file and the key.

    Parameters
    ----------
    path : str or Path
        The TOML file; its ``model = "FILE"`` (relative to its folder) names the base model, else the default one.

    Returns
    -------
    DesignSpace

    Raises
    ------
    ValueError
        Unreadable file, unknown tables, keys or parameters, or a value out of its range.
    """
    p = Path(path)
    try:
        with p.open("rb") as fh:
            data = tomllib.load(fh)
    except OSError as exc:
        raise InputError(f"cannot read design space {p}: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"design space {p} is not valid TOML: {exc}") from None
    unknown = set(data) - {"name", "home", "objectives", "requirement", "sampling", "parameters", "model"}
    if unknown:
        raise InputError(f"{p}: unknown key(s) {sorted(unknown)}")
    try:
        base = default_model()
        if "model" in data:
            from origami_haptics.mechanism.compiled import load_model

            base = load_model((p.parent / data["model"]) if not Path(data["model"]).is_absolute() else data["model"])
        params = []
        for name, spec in data.get("parameters", {}).items():
            if not isinstance(spec, dict) or set(spec) - {"low", "high", "value"}:
                raise InputError(f"parameter {name} must be a table with low/high or value, got {spec!r}")
            unit = parameter_unit(name, base) if name in PSEUDO_PARAMETERS or name in _model_scalars(base) else ""
            params.append(Parameter(name, **{k: check_parameter_value(name, k, v, unit) for k, v in spec.items()}))
        req = data.get("requirement", {})
        for table, cls in (("requirement", Requirement), ("sampling", Sampling)):
            given = data.get(table, {})
            if not isinstance(given, dict):
                raise InputError(f"[{table}] must be a table, got {given!r}")
            bad = sorted(set(given) - set(cls.__dataclass_fields__))
            if bad:
                raise InputError(f"unknown key(s) {bad} in [{table}]; known: {sorted(cls.__dataclass_fields__)}")
        if "bounds_mm" in req:
            b = req["bounds_mm"]
            req = {**req, "bounds_mm": tuple(tuple(b[a]) for a in ("x", "y", "z")) if isinstance(b, dict) else tuple(map(tuple, b))}
        return DesignSpace(
            name=str(data.get("name", p.stem)),
            parameters=tuple(params),
            requirement=Requirement(**req),
            sampling=Sampling(**data.get("sampling", {})),
            home=data.get("home", "auto"),
            objectives=tuple(data.get("objectives", DesignSpace.__dataclass_fields__["objectives"].default)),
            base=base,
            source=str(p),
        )
    except (TypeError, ValueError, KeyError, ModelError) as exc:
        raise InputError(f"{p}: {exc}") from None


def design_id(values: dict[str, float]) -> str:
    """A stable identifier of a design: a hash of its parameter values at 12 significant digits.

    Parameters
    ----------
    values : dict of str to float
        {name: value} of the design's parameters, in their SI units.

    Returns
    -------
    str
        16 hexadecimal digits (of a SHA-1 of the sorted values).
    """
    canon = json.dumps({k: float(f"{v:.12g}") for k, v in sorted(values.items())}, sort_keys=True)
    return hashlib.sha1(canon.encode()).hexdigest()[:16]


def apply_design(space: DesignSpace, values: dict[str, float]) -> tuple[DeviceModel, dict[str, float]]:
    """The device model of a design and its design-only values (amplification, θ limit).

    Parameters
    ----------
    space : DesignSpace
        The space (its fixed parameters and base model apply).
    values : dict of str to float
        {name: value} of the free parameters, in their SI units.

    Returns
    -------
    model : DeviceModel
        The base model with the values set, named ``<space name>-<design_id>`` (not compiled).
    extra : dict of str to float
        :data:`PSEUDO_PARAMETERS` → value: amplification (dimensionless), θ limit [rad], joint offset [m].

    Raises
    ------
    ModelError
        A field rule of the model is broken (a negative length, crossed leg limits, ...). The rules that need the
        kinematics are checked when the model is compiled (:func:`origami_haptics.mechanism.compiled.compiled`).
    """
    allv = {**space.fixed, **values}
    extra = {k: float(allv.get(k, d)) for k, d in PSEUDO_PARAMETERS.items()}
    if "transmission.rotation_amplification" not in allv:
        extra["transmission.rotation_amplification"] = space.base.geometry.rotation_amplification
    sections: dict[str, dict[str, float]] = {}
    for name, v in allv.items():
        if name in PSEUDO_PARAMETERS:
            continue
        sec, key = name.split(".", 1)
        sections.setdefault(sec, {})[key] = float(v)
    m = space.base
    kw: dict[str, Any] = {}
    for sec, upd in sections.items():
        kw[sec] = dataclasses.replace(getattr(m, sec), **upd)
    if "geometry.joint_offset" in allv:
        a = extra["geometry.joint_offset"]
        g = kw.get("geometry", m.geometry)
        kw["geometry"] = dataclasses.replace(g, joint_centres=((a, a, 0.0), (-a, a, 0.0), (-a, -a, 0.0), (a, -a, 0.0)))
    # the evaluation analyses the plate (θ of the plate in every pose) and applies r itself (module docstring)
    kw["geometry"] = dataclasses.replace(kw.get("geometry", m.geometry), rotation_amplification=1.0)
    model = dataclasses.replace(m, name=f"{space.name}-{design_id(values)}", **kw)
    return model, extra
