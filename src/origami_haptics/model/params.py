"""The device model: geometry, four-bar, motor, gearhead, encoder, electronics, controller defaults.

Every number comes from ``docs/device-facts.md`` (the project's fact sheet; the section is named in each field's
``source``) and is stored in SI units (m, rad, N, N·m, s, A, V). :func:`default_model` is the paper's device;
:func:`load_model` reads a TOML file in which a user overrides only what changes (a re-dimensioned device), and
:func:`save_model` writes a complete file that loads back identical.

Example
-------
>>> import origami_haptics as oh
>>> m = oh.default_model()
>>> round(m.geometry.arm_length * 1e3, 3)   # L in mm
17.5
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from origami_haptics.errors import ModelError

__all__ = [
    "Geometry",
    "Limits",
    "FourBar",
    "Motor",
    "Gearhead",
    "Encoder",
    "Amplifier",
    "Daq",
    "Controller",
    "Mechanism",
    "Fingerpad",
    "DeviceModel",
    "default_model",
]

_DEG = math.pi / 180.0
_RPM = 2.0 * math.pi / 60.0


def _f(default: Any, unit: str, source: str, doc: str, rule: str = "positive") -> Any:
    """A dataclass field carrying its unit, its source and its validation rule in the metadata.

    ``rule`` is one of ``positive`` (finite, > 0), ``nonnegative`` (finite, >= 0), ``finite``, ``fraction``
    (0 < v <= 1), ``none`` (checked by the class itself).
    """
    return field(default=default, metadata={"unit": unit, "source": source, "doc": doc, "rule": rule})


def _check_scalar(cls_name: str, name: str, value: Any, rule: str) -> None:
    where = f"{cls_name}.{name}"
    if rule == "none":
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ModelError(f"{where} must be a number, got {value!r} ({type(value).__name__})")
    v = float(value)
    if not math.isfinite(v):
        raise ModelError(f"{where} must be finite, got {value!r}")
    if rule == "positive" and not v > 0:
        raise ModelError(f"{where} must be > 0, got {value!r}")
    if rule == "nonnegative" and not v >= 0:
        raise ModelError(f"{where} must be >= 0, got {value!r}")
    if rule == "fraction" and not 0 < v <= 1:
        raise ModelError(f"{where} must lie in (0, 1], got {value!r}")


class _Validated:
    """Mixin: check every field against the rule in its metadata after construction."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            rule = f.metadata.get("rule", "none")
            if isinstance(value, tuple):
                continue  # tuple fields are checked by the class's own _check
            _check_scalar(type(self).__name__, f.name, value, rule)
            if rule != "none" and isinstance(value, int) and not isinstance(value, bool):
                object.__setattr__(self, f.name, float(value))
        self._check()

    def _check(self) -> None:
        """Cross-field rules of the class; overridden where there are some."""


def _check_float_tuple(where: str, value: Any, shape: tuple[int, ...]) -> tuple:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{where} must be numbers of shape {shape}, got {value!r}") from None
    if arr.shape != shape:
        raise ModelError(f"{where} must have shape {shape}, got {arr.shape} from {value!r}")
    flat = np.ravel(np.asarray(value, dtype=object))
    if any(isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) for v in flat):
        raise ModelError(f"{where} must hold numbers only, got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ModelError(f"{where} must be finite, got {value!r}")
    return tuple(map(tuple, arr.tolist())) if arr.ndim == 2 else tuple(arr.tolist())


@dataclass(frozen=True)
class Geometry(_Validated):
    """Mechanism geometry (paper Table I and Section III, docs/device-facts.md §1). Lengths in m, angles in rad.

    The plate attachment pattern is fixed by the design: leg i's point B_i sits at
    ``(σx_i (d/2 + d1) ∓ σy_i (h/2) sin θ, σy_i (h1 + (h/2) cos θ), 0)`` from D with σx = (+, −, −, +) and
    σy = (+, +, −, −) for legs 1..4 (paper Appendix A).
    """

    arm_length: float = _f(0.0175, "m", "docs/device-facts.md §1 (paper Table I, L)", "arm length, actuated joint P_i to A_i")
    rod_length: float = _f(0.015, "m", "docs/device-facts.md §1 (paper Table I, l)", "rod length of the leg parallelogram")
    plate_length: float = _f(0.0075, "m", "docs/device-facts.md §1 (paper Table I, d)", "travelling-plate length along x")
    plate_bar_length: float = _f(
        0.0175, "m", "docs/device-facts.md §1 (paper Table I, h)", "length of the travelling plate's parallelogram bars"
    )
    plate_offset_x: float = _f(0.01215, "m", "docs/device-facts.md §1 (paper Table I, d1)", "x offset from C_i to B_i")
    plate_offset_y: float = _f(0.00497, "m", "docs/device-facts.md §1 (paper Table I, h1)", "y offset from C_i to B_i")
    joint_centres: tuple = _f(
        ((0.01485, 0.01485, 0.0), (-0.01485, 0.01485, 0.0), (-0.01485, -0.01485, 0.0), (0.01485, -0.01485, 0.0)),
        "m",
        "docs/device-facts.md §1 (authors' code)",
        "actuated joint centres P_1..P_4 in the base frame",
        rule="none",
    )
    rotation_amplification: float = _f(1.0, "-", "issue 24: design parameter; the paper's device has no stage (1)",
                                       "r = θ_tactor / θ_plate of a lossless stage plate → tactor; pose θ is the tactor's")
    arm_directions: tuple = _f(
        (45 * _DEG, 135 * _DEG, 225 * _DEG, 315 * _DEG),
        "rad",
        "docs/device-facts.md §1 (paper Section III, φ_i)",
        "horizontal direction of arm i, pointing outward",
        rule="none",
    )

    def _check(self) -> None:
        object.__setattr__(
            self, "joint_centres", _check_float_tuple("Geometry.joint_centres", self.joint_centres, (4, 3))
        )
        object.__setattr__(
            self, "arm_directions", _check_float_tuple("Geometry.arm_directions", self.arm_directions, (4,))
        )

    @property
    def rotation_length(self) -> float:
        """Characteristic length [m] that turns θ [rad] into a length: h/2, the lever of θ on every B_i.

        Used wherever a length and an angle are mixed in one norm (condition number, distances between poses).
        """
        return self.plate_bar_length / 2


@dataclass(frozen=True)
class Limits(_Validated):
    """Joint limits and the home pose."""

    leg_angle_min: float = _f(27 * _DEG, "rad", "docs/device-facts.md §1 (authors' MATLAB jt_cap_low)", "lowest leg angle", "finite")
    leg_angle_max: float = _f(
        87 * _DEG, "rad", "docs/device-facts.md §1 (authors' MATLAB jt_cap_high)", "highest leg angle", "finite"
    )
    home_pose: tuple = _f(
        (0.0, 0.0, -0.031, 0.0),
        "m, m, m, rad",
        "docs/device-facts.md §1 (authors' C++ start pose, encoders zeroed there)",
        "pose (x, y, z, θ) of the home (start) configuration",
        rule="none",
    )
    neutral_pose: tuple = _f(
        (0.0, 0.0, -0.0235, 0.0),
        "m, m, m, rad",
        "derived: centre of the largest box in the default workspace analysis (x, y ±4 mm, z −27 to −20 mm; "
        "a test re-derives it)",
        "pose (x, y, z, θ) about which rendering and force tables work",
        rule="none",
    )

    def _check(self) -> None:
        object.__setattr__(self, "home_pose", _check_float_tuple("Limits.home_pose", self.home_pose, (4,)))
        object.__setattr__(self, "neutral_pose", _check_float_tuple("Limits.neutral_pose", self.neutral_pose, (4,)))
        for name in ("leg_angle_min", "leg_angle_max"):
            v = getattr(self, name)
            if not -math.pi < v < math.pi:
                raise ModelError(f"Limits.{name} must lie in (-π, π) rad, got {v!r}")
        if not self.leg_angle_min < self.leg_angle_max:
            raise ModelError(
                f"Limits.leg_angle_min ({self.leg_angle_min!r} rad) must be below "
                f"Limits.leg_angle_max ({self.leg_angle_max!r} rad)"
            )


@dataclass(frozen=True)
class FourBar(_Validated):
    """Four-bar between the gearhead output (motor angle ψ) and the leg (angle q), docs/device-facts.md §2.

    Loop closure: with t = q − motor_offset + leg_offset and ψ' = ψ − motor_offset,
    A1 + A2 cos ψ' + A3 sin ψ' = 0 where A1 = af² − bf² + cf² + df² − 2 af df cos t, A2 = 2 cf df − 2 af cf cos t,
    A3 = −2 af cf sin t.
    """

    leg_link: float = _f(0.01205, "m", "docs/device-facts.md §2 (authors' code, af)", "link on the leg")
    coupler: float = _f(0.008, "m", "docs/device-facts.md §2 (authors' code, bf)", "coupler")
    motor_link: float = _f(0.007, "m", "docs/device-facts.md §2 (authors' code, cf)", "link on the motor (crank)")
    ground: float = _f(0.010, "m", "docs/device-facts.md §2 (authors' code, df)", "ground link between the two pivots")
    motor_offset: float = _f(21.1 * _DEG, "rad", "docs/device-facts.md §2", "ψ = ψ' + motor_offset", "finite")
    leg_offset: float = _f(4.76 * _DEG, "rad", "docs/device-facts.md §2", "t = q − motor_offset + leg_offset", "finite")
    assembly: int = _f(
        -1,
        "-",
        "derived: the branch the authors' window (−25°, 95°) selects at the home pose (ψ = 83.2° at q = 74.43°)",
        "assembly mode: sign of ∂(loop closure)/∂ψ' kept by continuity (+1 or −1)",
        rule="none",
    )

    def _check(self) -> None:
        if isinstance(self.assembly, bool) or self.assembly not in (1, -1):
            raise ModelError(f"FourBar.assembly must be +1 or -1, got {self.assembly!r}")


@dataclass(frozen=True)
class Motor(_Validated):
    """Maxon DCX06M EB SL 3 V (paper Table I; maxon data, docs/device-facts.md §3)."""

    resistance: float = _f(8.92, "Ω", "docs/device-facts.md §3 (maxon data)", "terminal resistance")
    torque_constant: float = _f(1.56e-3, "N·m/A", "docs/device-facts.md §3 (maxon data)", "torque constant = back-EMF constant")
    rotor_inertia: float = _f(1.83e-9, "kg·m²", "docs/device-facts.md §3 (maxon data, 0.0183 g·cm²)", "rotor inertia")
    inductance: float = _f(32e-6, "H", "docs/device-facts.md §3 (maxon data)", "terminal inductance")
    max_continuous_current: float = _f(0.228, "A", "docs/device-facts.md §3 (maxon data)", "max continuous current")
    no_load_speed: float = _f(17500 * _RPM, "rad/s", "docs/device-facts.md §3 (maxon catalogue)", "no-load speed at nominal voltage")
    stall_torque: float = _f(0.524e-3, "N·m", "docs/device-facts.md §3 (maxon catalogue)", "stall torque at nominal voltage")
    stall_current: float = _f(0.336, "A", "docs/device-facts.md §3 (maxon catalogue)", "stall current at nominal voltage")
    nominal_voltage: float = _f(3.0, "V", "docs/device-facts.md §3 (paper Table I)", "nominal voltage")
    thermal_resistance_housing_ambient: float = _f(105.0, "K/W", "docs/device-facts.md §3 (maxon data)", "housing to ambient")
    thermal_resistance_winding_housing: float = _f(20.0, "K/W", "docs/device-facts.md §3 (maxon data)", "winding to housing")
    coulomb_friction: float = _f(
        1.56e-3 * (3.0 - 1.56e-3 * 17500 * _RPM) / 8.92,
        "N·m",
        "derived from docs/device-facts.md §3: no-load current × k_t = k_t (U − k_t ω0)/R at the motor shaft",
        "dry friction of motor and gearhead, at the motor shaft",
        "nonnegative",
    )
    viscous_friction: float = _f(
        0.0, "N·m·s/rad", "assumption: not in the data sheet; all no-load loss is put in the dry term",
        "viscous friction at the motor shaft", "nonnegative",
    )


@dataclass(frozen=True)
class Gearhead(_Validated):
    """Maxon GPX06 A 57:1, three stages (paper Table I; maxon data, docs/device-facts.md §3)."""

    ratio: float = _f(57.385, "-", "docs/device-facts.md §3 (maxon data, exact ratio)", "reduction ratio motor/output")
    efficiency: float = _f(0.68, "-", "docs/device-facts.md §3 (maxon data)", "efficiency (motor driving the load)", "fraction")
    max_continuous_torque: float = _f(0.010, "N·m", "docs/device-facts.md §3 (maxon data)", "output torque, continuous")
    max_intermittent_torque: float = _f(0.020, "N·m", "docs/device-facts.md §3 (maxon data)", "output torque, intermittent")
    backlash: float = _f(
        2.2 * _DEG, "rad", "docs/device-facts.md §3 (third-party figure, unconfirmed)", "backlash at the output", "nonnegative"
    )

    def _check(self) -> None:
        if self.max_intermittent_torque < self.max_continuous_torque:
            raise ModelError(
                f"Gearhead.max_intermittent_torque ({self.max_intermittent_torque!r} N·m) must be >= "
                f"Gearhead.max_continuous_torque ({self.max_continuous_torque!r} N·m)"
            )


@dataclass(frozen=True)
class Encoder(_Validated):
    """Maxon ENX 6 OPT (paper Table I, docs/device-facts.md §3)."""

    lines_per_turn: int = _f(128, "1/turn", "docs/device-facts.md §3 (paper Table I)", "counts per channel per motor turn", "none")
    quadrature: int = _f(4, "-", "docs/device-facts.md §3 (826 counters in ×4 mode)", "edges counted per line", "none")

    def _check(self) -> None:
        for name in ("lines_per_turn", "quadrature"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
                raise ModelError(f"Encoder.{name} must be a positive integer, got {v!r}")

    @property
    def counts_per_turn(self) -> int:
        """Quadrature counts per motor turn (512 for the paper's device)."""
        return self.lines_per_turn * self.quadrature


@dataclass(frozen=True)
class Amplifier(_Validated):
    """Voltage-controlled current source (authors' C++, docs/device-facts.md §3)."""

    transconductance: float = _f(0.1, "A/V", "docs/device-facts.md §3 (authors' C++)", "output current per input volt")
    current_limit: float = _f(0.1, "A", "docs/device-facts.md §3 (authors' C++, software limit)", "commanded current limit")


@dataclass(frozen=True)
class Daq(_Validated):
    """Sensoray 826 channels and DAC range (authors' C++, docs/device-facts.md §3)."""

    dac_range: float = _f(5.0, "V", "docs/device-facts.md §3", "DAC output range ±dac_range")
    dac_bits: int = _f(16, "bit", "docs/device-facts.md §3", "DAC resolution", "none")
    dac_channels: tuple = _f((0, 1, 2, 3), "-", "docs/device-facts.md §3", "DAC channel of legs 1..4", "none")
    counter_channels: tuple = _f((0, 1, 2, 3), "-", "docs/device-facts.md §3", "counter channel of legs 1..4", "none")

    def _check(self) -> None:
        if isinstance(self.dac_bits, bool) or not isinstance(self.dac_bits, int) or not 1 <= self.dac_bits <= 32:
            raise ModelError(f"Daq.dac_bits must be an integer in 1..32, got {self.dac_bits!r}")
        for name in ("dac_channels", "counter_channels"):
            v = getattr(self, name)
            if (
                not isinstance(v, (tuple, list))
                or len(v) != 4
                or any(isinstance(c, bool) or not isinstance(c, int) or c < 0 for c in v)
            ):
                raise ModelError(f"Daq.{name} must be 4 non-negative integers, got {v!r}")
            if len(set(v)) != 4:
                raise ModelError(f"Daq.{name} must be 4 distinct channels, got {v!r}")
            object.__setattr__(self, name, tuple(v))


@dataclass(frozen=True)
class Controller(_Validated):
    """PID per motor on the gearhead output angle (authors' C++, docs/device-facts.md §3)."""

    kp: float = _f(0.4, "N·m/rad", "docs/device-facts.md §3 (authors' C++)", "proportional gain")
    kd: float = _f(0.004, "N·m·s/rad", "docs/device-facts.md §3 (authors' C++)", "derivative gain", "nonnegative")
    ki: float = _f(1e-4, "N·m/(rad·s)", "docs/device-facts.md §3 (authors' C++)", "integral gain", "nonnegative")
    integral_clamp: float = _f(0.15, "rad·s", "docs/device-facts.md §3 (authors' C++)", "anti-windup clamp of the integral")
    rate: float = _f(1900.0, "Hz", "docs/device-facts.md §3 (paper Section II, measured loop rate)", "control loop rate")
    derivative_cutoff: float = _f(
        100.0, "Hz", "assumption: far above the 9 Hz bandwidth, below the 950 Hz Nyquist rate",
        "cut-off of the first-order filter on the derivative term",
    )


@dataclass(frozen=True)
class Mechanism(_Validated):
    """Inertia and compliance of the origami mechanism (the paper gives only the 10 g total, Section II)."""

    plate_mass: float = _f(
        0.004, "kg", "assumption: 4 g of the origami's 10 g (paper Section II) in plate and tactor", "travelling plate mass"
    )
    plate_inertia: float = _f(
        5.9e-7, "kg·m²", "derived: 4 g spread over the plate's 31.8 × 27.4 mm footprint, m (a² + b²)/3 with half-sides",
        "plate inertia about z",
    )
    leg_inertia: float = _f(
        3.1e-7, "kg·m²", "derived: 1.5 g per leg (the rest of the 10 g), half in the arm (m L²/3), half in the rods (m L²)",
        "inertia of one leg about its actuated joint",
    )
    series_stiffness: float = _f(
        0.0, "N·m/rad", "assumption: 0 = rigid; a finite value stands for the origami's flexibility (paper Section IV)",
        "stiffness between gearhead output and four-bar, per leg", "nonnegative",
    )
    series_damping: float = _f(
        0.0, "N·m·s/rad", "assumption", "damping in parallel with the series stiffness", "nonnegative"
    )
    gravity: float = _f(9.81, "m/s²", "standard gravity, along −z of the base frame", "gravity on the plate", "nonnegative")


@dataclass(frozen=True)
class Fingerpad(_Validated):
    """The fingerpad against the tactor: a unilateral, friction-limited spring-damper in task space.

    docs/device-facts.md §4 (skin.k, skin.a, skin.kt, skin.unilateral, soft.hertz, soft.limit). Assumptions of this
    project, stated because the paper gives none of them:

    * **Unilateral normal contact** (skin.unilateral): the pad can only push. The normal force on the finger is
      F_n = max(0, k δ + c δ̇) with δ the tactor's travel into the pad past ``fingerpad_rest`` (zero preload at
      rest); the device never pulls the finger.
    * **Shear and torsion need normal load.** With ``contact = "frictional"`` (default) the tactor sticks to the
      skin at an anchor point set where it touched down; the tangential spring k (p − anchor) and the torsional
      spring k_θ (θ − anchor_θ) are bounded by the elliptical limit surface of a soft finger (Howe & Cutkosky):
      (|F_t| / (μ F_n))² + (|M_z| / M_max)² ≤ 1 with M_max = (2/3) μ a F_n (uniform pressure, soft.uniform, as the stiffness below; owned by
      :mod:`origami_haptics.haptics.contact`). On
      the boundary the anchor slides (the contact slips). With ``contact = "bonded"`` the pad is glued at the rest
      pose: no slip, but still no shear or torsion once it has lifted off (F_n = 0).
    * Torsional stiffness and damping of a uniform contact disc of radius a: k a²/2 and c a²/2 (docs §4 derivation).
    """

    stiffness: float = _f(1580.0, "N/m", "docs/device-facts.md §4 (skin.k: authors' skin model, normal and shear)",
                          "translational stiffness")
    contact_radius: float = _f(0.005, "m", "docs/device-facts.md §4 (skin.a: assumption of this project)",
                               "radius a of the contact disc between tactor and fingerpad")
    torsional_stiffness: float = _f(
        1.975e-2, "N·m/rad", "docs/device-facts.md §4 (skin.kt, derived): k a²/2 = 1580 N/m × (5 mm)²/2",
        "torsional stiffness about z",
    )
    damping: float = _f(1.0, "N·s/m", "assumption: order of published fingerpad damping (1-2 N·s/m)", "translational damping",
                        "nonnegative")
    torsional_damping: float = _f(1.25e-5, "N·m·s/rad", "derived: damping × a²/2 = 1.0 N·s/m × (5 mm)²/2",
                                  "torsional damping", "nonnegative")
    friction: float = _f(
        2.0, "-", "assumption: tactor-skin friction coefficient (not measured for this tactor; order of skin on rubber)",
        "friction coefficient μ between tactor and skin (contact = 'frictional')",
    )
    contact: str = _f("frictional", "-", "assumption of this project (docs/device-facts.md §4 skin.unilateral)",
                      "tactor-skin contact: 'frictional' (sticks, slips on the limit surface) or 'bonded' (never slips)",
                      rule="none")

    def _check(self) -> None:
        if self.contact not in ("frictional", "bonded"):
            raise ModelError(f"Fingerpad.contact must be 'frictional' or 'bonded', got {self.contact!r}")


_SECTIONS: dict[str, type] = {
    "geometry": Geometry,
    "limits": Limits,
    "fourbar": FourBar,
    "motor": Motor,
    "gearhead": Gearhead,
    "encoder": Encoder,
    "amplifier": Amplifier,
    "daq": Daq,
    "controller": Controller,
    "mechanism": Mechanism,
    "fingerpad": Fingerpad,
}


@dataclass(frozen=True)
class DeviceModel:
    """A complete device: every section, plus a name that identifies the device (used by calibration files).

    Construct with :func:`default_model`, :func:`load_model` or :func:`model_from_dict`; ``dataclasses.replace``
    gives a modified copy and re-runs every validation rule.

    Attributes
    ----------
    name : str
        Identifies the device (calibration files are tied to it).
    geometry : Geometry
    limits : Limits
    fourbar : FourBar
    motor : Motor
    gearhead : Gearhead
    encoder : Encoder
    amplifier : Amplifier
    daq : Daq
    controller : Controller
    mechanism : Mechanism
    fingerpad : Fingerpad
    """

    name: str = "paper-device"
    geometry: Geometry = field(default_factory=Geometry)
    limits: Limits = field(default_factory=Limits)
    fourbar: FourBar = field(default_factory=FourBar)
    motor: Motor = field(default_factory=Motor)
    gearhead: Gearhead = field(default_factory=Gearhead)
    encoder: Encoder = field(default_factory=Encoder)
    amplifier: Amplifier = field(default_factory=Amplifier)
    daq: Daq = field(default_factory=Daq)
    controller: Controller = field(default_factory=Controller)
    mechanism: Mechanism = field(default_factory=Mechanism)
    fingerpad: Fingerpad = field(default_factory=Fingerpad)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ModelError(f"DeviceModel.name must be a non-empty string, got {self.name!r}")
        for key, cls in _SECTIONS.items():
            if not isinstance(getattr(self, key), cls):
                raise ModelError(f"DeviceModel.{key} must be a {cls.__name__}, got {type(getattr(self, key)).__name__}")


def default_model() -> DeviceModel:
    """The paper's device, with every number from docs/device-facts.md.

    Returns
    -------
    DeviceModel
        One shared, immutable instance.
    """
    return _DEFAULT


_DEFAULT = DeviceModel()


def _attributes_section(cls: type) -> str:
    """A numpydoc Attributes section built from the fields' metadata (description, unit, source), so that the
    documented unit of every field is the one its validation and TOML file use."""
    lines = ["", "", "    Attributes", "    ----------"]
    for f in dataclasses.fields(cls):
        md = f.metadata
        kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
        lines.append(f"    {f.name} : {kind}")
        unit = md.get("unit", "")
        text = md.get("doc", "") + (f" [{unit}]" if unit and unit != "-" else "")
        lines.append(f"        {text[:1].upper() + text[1:]}. Source: {md.get('source', '')}.")
    return "\n".join(lines) + "\n    "


# Every section documents its fields from their metadata (one source for description, unit and origin).
for _cls in _SECTIONS.values():
    _cls.__doc__ = (_cls.__doc__ or "").rstrip() + _attributes_section(_cls)
del _cls
