"""Names of the objectives a design evaluation computes, and the status of an evaluation (no imports: the space,
the evaluation and the results all use them)."""

from __future__ import annotations

import enum

__all__ = ["DesignStatus", "OBJECTIVES", "DISPLAY"]


class DesignStatus(str, enum.Enum):
    """Outcome of a design evaluation."""

    OK = "ok"
    INVALID = "invalid_model"  # a field rule of the model is broken
    NO_ASSEMBLY = "no_assembly"  # the legs cannot reach any pose
    FOURBAR = "fourbar"  # the four-bar cannot close over the leg-angle limits
    HOME = "home_unreachable"  # the home (or neutral) pose cannot be reached
    ROTATION = "rotation"  # the required rotation exceeds the plate's θ limit times the amplification
    NO_BOX = "no_box"  # no position reaches every required tactor θ
    ERROR = "evaluation_error"  # the evaluation raised: the design is kept as infeasible, with the exception


#: Objective name → (unit, meaning). Prefix "-" in a space's objective list to maximise.
OBJECTIVES = {
    "box_volume": ("m³", "volume of the largest constant-orientation box at the required tactor rotation"),
    "box_x": ("m", "box side along x"),
    "box_y": ("m", "box side along y"),
    "box_z": ("m", "box side along z"),
    "min_shear": ("N", "smallest of F±x, F±y over the box (every pose, every required θ)"),
    "min_normal": ("N", "smallest of F±z over the box"),
    "min_force_any": ("N", "smallest force available in every direction over the box"),
    "min_torque": ("N·m", "smallest of Mz± at the tactor over the box (plate torque / r)"),
    "min_speed": ("m/s", "smallest over the box of the tactor speed reachable in every direction (θ fixed) with each "
                  "gearhead output at the motor's no-load speed / N (docs/device-facts.md mot.n0)"),
    "worst_condition": ("-", "largest condition number of diag(1, 1, 1, r h/2)·J over the box"),
    "base_size": ("m", "side of the square footprint: 2 (a + L), joints at (±a, ±a), arms of length L"),
    "height": ("m", "depth of the box's lowest face below the base plane"),
    "reflected_mass": ("kg", "largest translational effective mass at the box centre (task-space inertia)"),
    "reflected_inertia": ("kg·m²", "rotational inertia the tactor sees at the box centre (Λ_θθ / r²)"),
}

#: Objective name → (scale, unit) in which tables and figures show it (SI value × scale, the paper's units).
DISPLAY = {
    "box_volume": (1e6, "cm³"), "box_x": (1e3, "mm"), "box_y": (1e3, "mm"), "box_z": (1e3, "mm"),
    "min_shear": (1.0, "N"), "min_normal": (1.0, "N"), "min_force_any": (1.0, "N"), "min_torque": (1e3, "N·mm"),
    "worst_condition": (1.0, "-"), "min_speed": (1e3, "mm/s"), "base_size": (1e3, "mm"), "height": (1e3, "mm"),
    "reflected_mass": (1e3, "g"), "reflected_inertia": (1e7, "g·cm²"),
}
