"""``ohd reproduce``: regenerate the paper's results from the model, next to the paper's numbers.

Sections: the specification table (paper Table I) from the model; the kinematics checks (docs/device-facts.md §7
reference poses through IK, FK and the four-bar); the predicted force capability next to the measured Table II;
the workspace (Fig. 5 and its numbers); the bandwidth experiment on the simulated device (Fig. 4); both VR demos
(Figs. 6 and 7). Written as ``results.json`` (every number, and a flat ``comparisons`` list of model vs paper with
the difference and what explains it), ``report.txt`` and an offline ``report.html`` with the figures embedded.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from origami_haptics.mechanism import kinematics as kin
from origami_haptics.model.params import DeviceModel
from origami_haptics.mechanism.statics import force_capability
from origami_haptics.mechanism.fourbar import motor_angle_rate, motor_angles

__all__ = ["Reproduction", "reproduce", "PAPER_FORCES", "PENDING"]

#: Paper Table II: measured maximum forces, mean and standard deviation of 4 repetitions (ATI Nano-17).
PAPER_FORCES = {
    "+x": (1.05, 0.09, "N"),
    "-x": (1.06, 0.05, "N"),
    "+y": (1.25, 0.08, "N"),
    "-y": (1.61, 0.08, "N"),
    "+z": (1.39, 0.13, "N"),
    "theta+": (5.6, 1.4, "N·mm"),
    "theta-": (-8.2, 0.8, "N·mm"),
}

#: Sections of the paper not yet regenerated, with the issue that adds each.
PENDING: dict[str, str] = {}

# docs/device-facts.md §7, derived from §1.
_REFERENCE = [
    ((0.0, 0.0, -31.0, 0.0), (74.42547,) * 4),
    ((0.0, 0.0, -21.0, 0.0), (45.697555,) * 4),
    ((2.0, -1.5, -21.0, 10.0), (48.719949, 50.230104, 50.097394, 37.654279)),
    ((-4.0, 5.0, -25.0, -20.0), (49.235231, 45.933010, 66.349650, 77.398790)),
]


@dataclass(frozen=True)
class Reproduction:
    """Every number of a reproduction run, with the paper's value beside it where the paper has one."""

    model_name: str
    specification: list[dict[str, Any]]
    kinematics: list[dict[str, Any]]
    forces: dict[str, Any]
    workspace: dict[str, Any] = field(default_factory=dict)
    bandwidth: dict[str, Any] = field(default_factory=dict)
    demos: dict[str, Any] = field(default_factory=dict)
    figures: list[str] = field(default_factory=list)
    pending: dict[str, str] = field(default_factory=dict)

    def comparisons(self) -> list[dict[str, Any]]:
        """Every number that has a counterpart in the paper: model, paper, difference, unit, explanation."""
        rows: list[dict[str, Any]] = []

        def add(section, quantity, model, paper, unit, why):  # noqa: ANN001
            rows.append({"section": section, "quantity": quantity, "model": float(model), "paper": float(paper),
                         "difference": float(model) - float(paper), "unit": unit, "explanation": why})

        for s in self.specification:
            add("Table I", s["item"], s["model"], s["paper"], "",
                f"the model uses the exact gear ratio {s['model']:g}; the paper rounds to {s['paper']:g}" if "ratio" in s["item"]
                else "the model is built from these numbers")
        limit = self.forces.get("current_limit_A")
        for label, table in self.forces.items():
            if label in ("note", "current_limit_A"):
                continue
            for k, v in table.items():
                add("Table II", f"max force {k} at the {label} pose", v["model"], v["paper_mean"], v["unit"],
                    f"rigid, frictionless model at the amplifier's {limit:g} A limit; the paper does not give its pose")
        for c in self.workspace.get("paper_comparison", []):
            why = c["note"] or "constraints and grid of the paper unstated; no leg-finger collisions or compliance in the model"
            add("Fig. 5 workspace", c["quantity"], c["model"], c["paper"], c["unit"], why)
        b = self.bandwidth
        if b:
            pd = b["pd_loop"]
            oc = b["overall_cutoff_hz"] if b["overall_cutoff_hz"] is not None else b["highest_frequency_hz"]
            add("Fig. 4 bandwidth", f"overall −3 dB cut-off ({b['limiting_dof']})" + (" (above the range)" if b["overall_cutoff_hz"] is None else ""),
                oc, b["paper"]["overall_cutoff_hz"], "Hz",
                f"PD on the reflected rotor inertia, ζ = {pd['damping_ratio']:.2f}, slow pole {pd['slow_pole_hz']:.1f} Hz; "
                "no pin-joint friction or origami compliance in the model")
        return rows

    def to_json(self) -> str:
        return json.dumps(
            {
                "comparisons": self.comparisons(),
                "model": self.model_name,
                "specification": self.specification,
                "kinematics": self.kinematics,
                "forces": self.forces,
                "workspace": self.workspace,
                "bandwidth": self.bandwidth,
                "demos": self.demos,
                "figures": self.figures,
                "pending": self.pending,
            },
            indent=2,
        )


def _spec(model: DeviceModel) -> list[dict[str, Any]]:
    g = model.geometry
    return [
        {"item": "L [mm]", "model": g.arm_length * 1e3, "paper": 17.5},
        {"item": "l [mm]", "model": g.rod_length * 1e3, "paper": 15.0},
        {"item": "d [mm]", "model": g.plate_length * 1e3, "paper": 7.5},
        {"item": "h [mm]", "model": g.plate_bar_length * 1e3, "paper": 17.5},
        {"item": "d1 [mm]", "model": g.plate_offset_x * 1e3, "paper": 12.15},
        {"item": "h1 [mm]", "model": g.plate_offset_y * 1e3, "paper": 4.97},
        {"item": "gear ratio", "model": model.gearhead.ratio, "paper": 57.0},
        {"item": "encoder counts per motor turn", "model": model.encoder.counts_per_turn, "paper": 512},
        {"item": "loop rate [Hz]", "model": model.controller.rate, "paper": 1900.0},
    ]


def _kinematics(model: DeviceModel) -> list[dict[str, Any]]:
    rows = []
    for pose_p, q_ref in _REFERENCE:
        pose = np.array([pose_p[0] / 1e3, pose_p[1] / 1e3, pose_p[2] / 1e3, math.radians(pose_p[3])])
        q = kin.ik(model, pose)
        sols = kin.fk_all(model, q)
        back = kin.fk(model, q)
        rows.append(
            {
                "pose_mm_deg": list(pose_p),
                "q_deg": np.degrees(q).tolist(),
                "q_reference_deg": list(q_ref),
                "max_q_error_deg": float(np.max(np.abs(np.degrees(q) - q_ref))),
                "psi_deg": np.degrees(motor_angles(model, q)).tolist(),
                "dpsi_dq": motor_angle_rate(model, q).tolist(),
                "fk_real_solutions": int(sols.shape[0]),
                "fk_round_trip_error_m": float(np.max(np.abs(back - pose))),
                "condition_number": float(kin.singularity_measures(model, pose).condition),
            }
        )
    return rows


def force_table(model: DeviceModel, pose: np.ndarray) -> dict[str, Any]:
    """The model's maximum forces at ``pose`` (combined continuous limits) next to the paper's Table II."""
    r = force_capability(model, pose).row("combined")
    model_vals = {
        "+x": r["F+x"], "-x": r["F-x"], "+y": r["F+y"], "-y": r["F-y"], "+z": r["F+z"],
        "theta+": r["Mz+"] * 1e3, "theta-": -r["Mz-"] * 1e3,
    }
    return {
        k: {"model": model_vals[k], "paper_mean": v[0], "paper_std": v[1], "unit": v[2], "difference": model_vals[k] - v[0]}
        for k, v in PAPER_FORCES.items()
    }


def _forces(model: DeviceModel) -> dict[str, Any]:
    # The paper does not give the pose of its force measurements: the model's neutral pose (centre of the
    # inscribed workspace box) is the main comparison, the home pose shows how much the answer depends on pose.
    out: dict[str, Any] = {"note": "paper Table II pose not stated; model at the neutral and home poses, combined continuous limits",
                           "current_limit_A": model.amplifier.current_limit}
    for label, pose in (("neutral", model.limits.neutral_pose), ("home", model.limits.home_pose)):
        p = np.array(pose)
        key = f"{label} ({p[0] * 1e3:g}, {p[1] * 1e3:g}, {p[2] * 1e3:g}, {math.degrees(p[3]):g})"
        out[key] = force_table(model, p)
    return out


def _demos(model: DeviceModel, out_dir: Path | None, figures: list[str]) -> dict[str, Any]:
    """Run both VR demos; per demo the peak desired and achieved wrench and the time of first contact."""
    from origami_haptics.experiments.demos import run_pick_demo, run_surface_demo, write_log

    out: dict[str, Any] = {}
    for run in (run_surface_demo, run_pick_demo):
        res = run(model)
        peak_d = np.max(np.abs(res.desired), axis=0)
        peak_a = np.max(np.abs(res.achieved), axis=0)
        touch = res.t[np.argmax(res.desired[:, 2] > 0.05)] if np.any(res.desired[:, 2] > 0.05) else None
        out[res.name] = {
            "peak_desired": {"Fx_N": peak_d[0], "Fy_N": peak_d[1], "Fz_N": peak_d[2], "Mz_Nmm": peak_d[3] * 1e3},
            "peak_achieved": {"Fx_N": peak_a[0], "Fy_N": peak_a[1], "Fz_N": peak_a[2], "Mz_Nmm": peak_a[3] * 1e3},
            "first_contact_s": None if touch is None else float(touch),
            "render_us_per_tick": res.render_seconds / res.t.size * 1e6,
            "phases": [[a, b, lab] for a, b, lab in res.phases],
        }
        if out_dir is not None:
            from origami_haptics.experiments.demo_plots import save_demo_figures

            figures.extend(str(p) for p in save_demo_figures(res, out_dir / "demos"))
            write_log(res, out_dir / "demos" / f"demo_{res.name}.csv")
    return out


def quick_bandwidth_protocol():  # noqa: ANN201 - experiments.BandwidthProtocol
    """The bandwidth protocol of ``--quick``: 7 of the paper's frequencies, one sweep."""
    from origami_haptics.experiments.bandwidth import BandwidthProtocol

    return BandwidthProtocol(frequencies=(0.1, 1.0, 3.0, 6.0, 9.0, 12.0, 15.0), sweeps=1)


def reproduce(
    model: DeviceModel, *, quick: bool = False, out_dir: Path | None = None, progress: Any = None,
    bandwidth_progress: Any = None,
) -> Reproduction:
    """Compute every available section of the paper's results for ``model``.

    ``quick`` uses a coarse workspace grid (2 mm, 5°) instead of the default (1 mm, 2.5°). With ``out_dir`` the
    figures are written there. ``progress`` is a callable taking a count of poses (a progress bar's update).
    """
    from origami_haptics.workspace import analysis as ws

    grid = ws.GridSpec.from_steps(2.0, 5.0) if quick else ws.GridSpec()
    result = ws.analyse_workspace(model, grid, progress=progress)
    summary = result.summary()
    summary["paper_comparison"] = ws.paper_comparison(result)
    figures: list[str] = []
    if out_dir is not None:
        from origami_haptics.workspace.plots import save_figures

        figures = [str(p) for p in save_figures(result, out_dir / "workspace")]
    from origami_haptics.experiments.bandwidth import PAPER_BANDWIDTH, BandwidthProtocol, run_bandwidth

    proto = quick_bandwidth_protocol() if quick else BandwidthProtocol()
    bw = run_bandwidth(model, proto, progress=bandwidth_progress)
    from origami_haptics.experiments.bandwidth import pd_poles

    bandwidth = {**bw.to_dict(), "paper": PAPER_BANDWIDTH, "pd_loop": pd_poles(model),
                 "protocol": "quick (7 frequencies, 1 sweep)" if quick else "paper (18 frequencies, 3 sweeps)"}
    if out_dir is not None:
        (out_dir / "bandwidth").mkdir(parents=True, exist_ok=True)
        fig = bw.plot()
        fig.savefig(out_dir / "bandwidth" / "bode.png", dpi=110)
        figures.append(str(out_dir / "bandwidth" / "bode.png"))
    demos = _demos(model, out_dir, figures)
    return Reproduction(
        model_name=model.name,
        specification=_spec(model),
        kinematics=_kinematics(model),
        forces=_forces(model),
        workspace=summary,
        bandwidth=bandwidth,
        demos=demos,
        figures=figures,
        pending=dict(PENDING),
    )


def write_text_report(rep: Reproduction) -> str:
    """Plain-text rendering of a :class:`Reproduction` in the paper's units."""
    lines = [f"origami-haptics reproduction of the paper's results — model '{rep.model_name}'", ""]
    lines.append("Table I (specification) — model vs paper")
    for r in rep.specification:
        lines.append(f"  {r['item']:<32} model {r['model']:>10.4g}   paper {r['paper']:>10.4g}")
    lines += ["", "Kinematics — docs/device-facts.md §7 reference poses (mm, deg)"]
    for r in rep.kinematics:
        lines.append(
            f"  pose {tuple(r['pose_mm_deg'])}: q error {r['max_q_error_deg']:.1e}°, {r['fk_real_solutions']} real FK "
            f"solutions, FK∘IK error {r['fk_round_trip_error_m']:.1e} m, cond {r['condition_number']:.3g}"
        )
    lines += ["", "Table II (maximum forces) — model prediction (continuous actuator limits) vs paper measurement"]
    lines.append(f"  {rep.forces['note']}")
    for label, table in rep.forces.items():
        if label in ("note", "current_limit_A"):
            continue
        lines.append(f"  at {label}:")
        for k, v in table.items():
            lines.append(
                f"    {k:<7} model {v['model']:8.3f} {v['unit']:<5} paper {v['paper_mean']:6.2f} ± {v['paper_std']:.2f}"
                f"   difference {v['difference']:+.3f}"
            )
    lines.append(
        "    (the model is rigid and frictionless, and the paper does not state the pose of its measurement: the "
        "prediction changes several-fold between the two poses, so only the pattern y > x is a firm comparison)"
    )
    if rep.workspace:
        w = rep.workspace
        lines += ["", "Workspace (Fig. 5) — model vs paper", f"  constraints: {w['constraints']}",
                  f"  constant orientation: {w['rotation_requirement']}; grid steps "
                  + ", ".join(f"{k} {v:g}" for k, v in w["grid_steps_mm_deg"].items()) + " (mm, deg)"]
        for r in w["paper_comparison"]:
            lines.append(f"  {r['quantity']:<62} model {r['model']:7.2f}  paper {r['paper']:7.2f}  "
                         f"diff {r['difference']:+6.2f} {r['unit']}" + (f"  ({r['note']})" if r["note"] else ""))
        lines.append(
            "  (gaps: the paper does not state its constraints or grid; its Fig. 5 caption gives other extents "
            "(±24, ±26, ±18 mm) than its text; collisions of legs with finger and plate and the origami's "
            "compliance are not in the model)"
        )
    if rep.bandwidth:
        b = rep.bandwidth
        lines += ["", f"Bandwidth (Fig. 4) — simulated device, {b['protocol']}"]
        for name in ("x", "y", "z", "theta"):
            c = b["cutoff_hz"][name]
            txt = f"> {b['highest_frequency_hz']:g} Hz" if b["cutoff_above_range"][name] else f"{c:.2f} Hz"
            lines.append(f"  {name:<6} −3 dB cut-off {txt}")
        oc = b["overall_cutoff_hz"]
        lines.append(
            f"  overall {'> %g Hz' % b['highest_frequency_hz'] if oc is None else '%.2f Hz' % oc} ({b['limiting_dof']}); "
            f"paper: {b['paper']['overall_cutoff_hz']:g} Hz ({b['paper']['limiting_dof']})"
        )
        pd = b["pd_loop"]
        lines.append(
            f"  (what sets the model's cut-off: the PD gains on the reflected rotor inertia N²J = "
            f"{pd['reflected_inertia']:.3g} kg·m² give ζ = {pd['damping_ratio']:.2f}, so the slow closed-loop pole sits "
            f"at {pd['slow_pole_hz']:.1f} Hz; the paper's lower cut-off and its resonance peaks point to pin-joint "
            "friction and origami compliance, which the model leaves out by default)"
        )
    for name, d in rep.demos.items():
        fig = {"surface": "Fig. 6", "pick": "Fig. 7"}.get(name, "")
        pd_, pa = d["peak_desired"], d["peak_achieved"]
        lines += ["", f"VR demo '{name}' ({fig}) — through rendering, control and the simulated device"]
        lines.append(f"  first contact at {d['first_contact_s']:.2f} s; phases: " + "; ".join(f"{a:g}-{b:g} s {lab}" for a, b, lab in d["phases"]))
        lines.append("  peak |desired| / |achieved|: " + ", ".join(
            f"{k} {pd_[k]:.2f}/{pa[k]:.2f}" for k in ("Fx_N", "Fy_N", "Fz_N", "Mz_Nmm")))
    if rep.pending:
        lines += ["", "Not yet regenerated (no numbers shown until the analysis exists):"]
        lines += [f"  - {k}: {v}" for k, v in rep.pending.items()]
    return "\n".join(lines)


def save(rep: Reproduction, out_dir: Path) -> list[Path]:
    """Write ``results.json``, ``report.txt`` and ``report.html`` into ``out_dir``."""
    from origami_haptics.paper.html import write_html

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / "results.json", out_dir / "report.txt", out_dir / "report.html"]
    paths[0].write_text(rep.to_json(), encoding="utf-8")
    paths[1].write_text(write_text_report(rep) + "\n", encoding="utf-8")
    write_html(rep, paths[2])
    return paths
