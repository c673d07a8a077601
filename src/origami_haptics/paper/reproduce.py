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
from origami_haptics.mechanism.statics import friction_output_torque
from origami_haptics.paper.numbers import BANDWIDTH, TABLE_I, TABLE_II, WORKSPACE
from origami_haptics.paper.workspace_compare import paper_comparison
from origami_haptics.paper.text_report import _FORCE_META, _ROW_NAME, force_note, spec_note, write_text_report

__all__ = ["Reproduction", "reproduce", "PAPER_FORCES", "PENDING", "workspace_grid", "bandwidth_runs"]

#: Paper Table II (kept under this name for the callers; the values live in paper/numbers.py).
PAPER_FORCES = TABLE_II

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
    """Every number of a reproduction run, with the paper's value beside it where the paper has one.

    Values are in the paper's units (mm, °, N, N·mm, Hz, s); rows carry their ``unit`` and keys say theirs.

    Attributes
    ----------
    model_name : str
        The model's name.
    specification, kinematics : list of dict
        Table I rows (item, model, paper, unit); the reference poses through IK, FK and the four-bar [mm, °].
    forces : dict
        Table II per pose (model vs paper mean and std, with unit), and the current limit [A] and friction [mN·m].
    workspace, bandwidth, demos, demo_comparisons, sensitivity : dict
        Fig. 5 summary, Fig. 4 cut-offs [Hz], the VR demos, Figs. 6 and 7 compared, the bandwidth sensitivity.
    figures : list of str
        Absolute paths of the figures written.
    pending : dict of str to str
        Sections not yet regenerated, with their issue.
    failed : dict of str to str
        Sections that raised, with the error (the others are complete and written).
    """

    model_name: str
    specification: list[dict[str, Any]]
    kinematics: list[dict[str, Any]]
    forces: dict[str, Any]
    workspace: dict[str, Any] = field(default_factory=dict)
    bandwidth: dict[str, Any] = field(default_factory=dict)
    demos: dict[str, Any] = field(default_factory=dict)
    demo_comparisons: dict[str, Any] = field(default_factory=dict)
    sensitivity: dict[str, Any] = field(default_factory=dict)
    figures: list[str] = field(default_factory=list)
    pending: dict[str, str] = field(default_factory=dict)
    failed: dict[str, str] = field(default_factory=dict)

    def comparisons(self) -> list[dict[str, Any]]:
        """Every number that has a counterpart in the paper: model, paper, difference, unit, explanation.

        Returns
        -------
        list of dict
            One row per number: section, quantity, model, paper, difference (in ``unit``), unit, explanation.
        """
        rows: list[dict[str, Any]] = []

        def add(section, quantity, model, paper, unit, why):  # noqa: ANN001
            rows.append({"section": section, "quantity": quantity, "model": float(model), "paper": float(paper),
                         "difference": float(model) - float(paper), "unit": unit, "explanation": why})

        for s in self.specification:
            add("Table I", s["item"], s["model"], s["paper"], s["unit"], spec_note(s) or "the model is built from these numbers")
        limit = self.forces.get("current_limit_A")
        for label, table in self.forces.items():
            if label in _FORCE_META:
                continue
            aware = "friction-aware" in label
            for k, v in table.items():
                why = (f"rigid model at the amplifier's {limit:g} A limit less the plant's dry friction "
                       f"(on the motor shaft, before the gear: {self.forces['friction_output_torque_mNm']:.2f} mN·m at each "
                       "gearhead output when motoring); the paper does "
                       "not give its pose" if aware else
                       "upper bound: the same without the dry friction the simulated plant applies (not the comparison)")
                note = force_note(table, k)
                add("Table II", f"{_ROW_NAME[k]} at the {label}", v["model"], v["paper_mean"], v["unit"],
                    why + (f"; {note}" if note else ""))
        for c in self.workspace.get("paper_comparison", []):
            why = c["note"] or "constraints and grid of the paper unstated; no leg-finger collisions or compliance in the model"
            add("Fig. 5 workspace", c["quantity"], c["model"], c["paper"], c["unit"], why)
        conv = self.workspace.get("convergence")
        if conv and conv.get("box"):
            cb = conv["box"]
            for k, a in enumerate("xyz"):
                add("Fig. 5 workspace", f"largest box, {a} side, converged grid (± {conv['dims_uncertainty_mm'][k]:.2g} mm)",
                    cb["dims_mm"][k], WORKSPACE["rotation_cube_mm"][k], "mm",
                    "grid halved until the volume changes < 2 % (coarse-to-fine search); the paper's grid is unstated")
            add("Fig. 5 workspace", f"largest box, volume, converged grid (± {conv['volume_uncertainty_cm3']:.2g} cm³)",
                cb["volume_cm3"], WORKSPACE["rotation_cube_cm3"], "cm³",
                "grid halved until the volume changes < 2 % (coarse-to-fine search); the paper's grid is unstated")
        b = self.bandwidth
        if b:
            pd = b["pd_loop"]
            oc = b["overall_cutoff_hz"] if b["overall_cutoff_hz"] is not None else b["highest_frequency_hz"]
            add("Fig. 4 bandwidth", f"overall −3 dB cut-off ({b['limiting_dof']})" + (" (above the range)" if b["overall_cutoff_hz"] is None else ""),
                oc, b["paper"]["overall_cutoff_hz"], "Hz",
                f"linear PD on the reflected rotor inertia: ζ = {pd['damping_ratio']:.2f}, −3 dB at {pd['pd_cutoff_hz']:.1f} Hz, "
                f"{pd['pd_filtered_cutoff_hz']:.1f} Hz with the assumed {b['derivative_cutoff_hz']:g} Hz derivative filter; "
                "dry friction and the gearhead's braking efficiency bring it to the simulated value. Reference level: "
                f"{b['reference_level']}. See the sensitivity study for what would reach 9 Hz")
        for name, c in self.demo_comparisons.items():
            for r in c["paper_rows"]:
                add(c["figure"], r["quantity"], r["model"], r["paper"], r["unit"], r["explanation"])
        return rows

    def to_dict(self) -> dict[str, Any]:
        """The run as a JSON-ready dict: :meth:`comparisons` and every section, in the paper's units.

        Returns
        -------
        dict
        """
        return {"comparisons": self.comparisons(), "model": self.model_name, "specification": self.specification,
                "kinematics": self.kinematics, "forces": self.forces, "workspace": self.workspace,
                "bandwidth": self.bandwidth, "demos": self.demos, "demo_comparisons": self.demo_comparisons,
                "bandwidth_sensitivity": self.sensitivity, "figures": self.figures, "pending": self.pending,
                "failed": self.failed}

    def to_json(self) -> str:
        """The run as ``results.json`` text (:meth:`to_dict`).

        Returns
        -------
        str
        """
        return json.dumps(self.to_dict(), indent=2)


def _spec(model: DeviceModel) -> list[dict[str, Any]]:
    g = model.geometry
    values = {"L": g.arm_length * 1e3, "l": g.rod_length * 1e3, "d": g.plate_length * 1e3, "h": g.plate_bar_length * 1e3,
              "d1": g.plate_offset_x * 1e3, "h1": g.plate_offset_y * 1e3, "gear ratio": model.gearhead.ratio,
              "encoder counts per motor turn": float(model.encoder.counts_per_turn), "loop rate": model.controller.rate}
    return [{"item": k, "model": v, "paper": TABLE_I[k][0], "unit": TABLE_I[k][1]} for k, v in values.items()]


def reference_poses(model: DeviceModel) -> list[tuple[tuple[float, ...], tuple[float, ...] | None, str]]:
    """The poses of the kinematics checks, inside ``model``'s workspace: the paper's reference poses (with their
    leg angles, docs/device-facts.md §7) for the paper's geometry; for any other model its home and neutral poses
    and the paper's offsets from its home pose ((0, 0, +10 mm, 0), (+2, −1.5, +10 mm, +10°), (−4, +5, +6 mm, −20°)),
    each halved until the pose is reachable within the leg-angle limits (up to four times; a pose never reached is
    left out).

    Parameters
    ----------
    model : DeviceModel

    Returns
    -------
    list of (pose [mm, mm, mm, °], reference leg angles [°] or None, where the pose comes from)
    """
    from origami_haptics.model.params import default_model

    g0, g = default_model().geometry, model.geometry
    if g == g0:
        return [(p, q, "paper's reference pose (docs/device-facts.md §7)") for p, q in _REFERENCE]
    lim = model.limits
    out: list[tuple[tuple[float, ...], tuple[float, ...] | None, str]] = []
    for label, base in (("home pose", lim.home_pose), ("neutral pose", lim.neutral_pose)):
        out.append((tuple(round(v * 1e3, 6) for v in base[:3]) + (round(math.degrees(base[3]), 6),), None,
                    f"this model's {label}"))
    home = np.array(lim.home_pose, dtype=float)
    for off in ((0.0, 0.0, 10.0, 0.0), (2.0, -1.5, 10.0, 10.0), (-4.0, 5.0, 6.0, -20.0)):
        for k in range(5):
            o = np.array(off) / 2 ** k
            pose = home + np.array([o[0] / 1e3, o[1] / 1e3, o[2] / 1e3, math.radians(o[3])])
            if kin.solve_ik(model, pose).reachable.all():
                out.append((tuple(round(float(v), 6) for v in (*(pose[:3] * 1e3), math.degrees(pose[3]))), None,
                            f"this model's home pose + {tuple(float(f'{v:g}') for v in o)} (mm, °), inside its workspace"))
                break
    return out


def _kinematics(model: DeviceModel) -> list[dict[str, Any]]:
    rows = []
    for pose_p, q_ref, source in reference_poses(model):
        pose = np.array([pose_p[0] / 1e3, pose_p[1] / 1e3, pose_p[2] / 1e3, math.radians(pose_p[3])])
        q = kin.ik(model, pose)
        sols = kin.fk_all(model, q)
        back = kin.fk(model, q)
        rows.append(
            {
                "pose_mm_deg": list(pose_p),
                "pose_source": source,
                "q_deg": np.degrees(q).tolist(),
                "q_reference_deg": None if q_ref is None else list(q_ref),
                "max_q_error_deg": None if q_ref is None else float(np.max(np.abs(np.degrees(q) - q_ref))),
                "psi_deg": np.degrees(motor_angles(model, q)).tolist(),
                "dpsi_dq": motor_angle_rate(model, q).tolist(),
                "fk_real_solutions": int(sols.shape[0]),
                "fk_round_trip_error_m": float(np.max(np.abs(back - pose))),
                "condition_number": float(kin.singularity_measures(model, pose).condition),
            }
        )
    return rows




def force_table(model: DeviceModel, pose: np.ndarray, *, friction: bool = False) -> dict[str, Any]:
    """The model's maximum forces at ``pose`` (combined continuous limits; with ``friction`` less the plant's dry
    friction) next to the paper's Table II."""
    r = force_capability(model, pose, friction=friction).row("combined")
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
    out: dict[str, Any] = {"note": "paper Table II pose not stated; model at the neutral and home poses, combined continuous "
                                   "limits, friction-aware (the comparison) and frictionless (an upper bound)",
                           "current_limit_A": model.amplifier.current_limit,
                           "friction_output_torque_mNm": friction_output_torque(model) * 1e3,
                           "backdrive_efficiency": "assumption: maxon states η = 0.68 for driving only; the statics use "
                                                   "the same η backwards (not a data-sheet figure)"}
    for label, pose in (("neutral", model.limits.neutral_pose), ("home", model.limits.home_pose)):
        p = np.array(pose)
        key = f"{label} pose ({p[0] * 1e3:g}, {p[1] * 1e3:g}, {p[2] * 1e3:g}, {math.degrees(p[3]):g})"
        out[f"{key}, friction-aware"] = force_table(model, p, friction=True)
        out[f"{key}, frictionless"] = force_table(model, p)
    return out


def _demos(model: DeviceModel, out_dir: Path | None, figures: list[str], progress: Any = None
           ) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run both VR demos; per demo the peak desired and achieved wrench and the time of first contact, and the
    measured comparison with Figs. 6 and 7 (:mod:`origami_haptics.paper.demo_compare`). ``progress(n)`` is called
    with 0 before the first (so that a display names this stage while it runs) and with 1 after each."""
    from origami_haptics.experiments.demos import run_pick_demo, run_surface_demo, write_log
    from origami_haptics.paper.demo_compare import compare_demo

    from origami_haptics.experiments.tracking import position_loop_margins

    out: dict[str, Any] = {}
    comparisons: dict[str, Any] = {}
    if progress is not None:
        progress(0)
    margins = position_loop_margins(model).to_dict()  # the loop both demos run through (feed-forward: no feedback)
    for run in (run_surface_demo, run_pick_demo):
        res = run(model)
        if progress is not None:
            progress(1)
        comparisons[res.name] = compare_demo(model, res)
        out[res.name] = {**res.to_dict(), "position_loop_margins": margins,
                         "render_timing": "wall clock of the rendering loop inside this run, measured while the rest "
                                          "of the reproduction and any other processes shared the machine; not an "
                                          "isolated benchmark (see benchmarks/)"}
        if out_dir is not None:
            figures.extend(str(p.resolve()) for p in res.save_figures(out_dir / "demos"))
            write_log(res, out_dir / "demos" / f"demo_{res.name}.csv")
    return out, comparisons


def quick_bandwidth_protocol():  # noqa: ANN201 - experiments.BandwidthProtocol
    """The bandwidth protocol of ``--quick``: 7 of the paper's frequencies and 3 past them, one sweep."""
    from origami_haptics.experiments.bandwidth import BandwidthProtocol

    return BandwidthProtocol(frequencies=(0.1, 1.0, 3.0, 6.0, 9.0, 12.0, 15.0, 20.0, 30.0, 50.0), sweeps=1)


def full_bandwidth_protocol():  # noqa: ANN201 - experiments.BandwidthProtocol
    """The paper's protocol (3 sweeps) on the paper's frequencies and past them up to 50 Hz."""
    from origami_haptics.experiments.bandwidth import EXTENDED_FREQUENCIES, BandwidthProtocol

    return BandwidthProtocol(frequencies=EXTENDED_FREQUENCIES)


#: The sensitivity study of ``--quick``: two groups on 6 frequencies (the full study runs every group).
_QUICK_STUDY = {"frequencies": (0.5, 6.0, 10.0, 14.0, 20.0, 30.0), "groups": ("conversion", "dry friction")}


def workspace_grid(quick: bool):  # noqa: ANN201 - workspace.grid.GridSpec
    """The grid :func:`reproduce` analyses the workspace on: 2 mm / 5° when ``quick``, else the default 1 mm / 2.5°.

    Parameters
    ----------
    quick : bool
        The quick run's coarser grid.

    Returns
    -------
    workspace.grid.GridSpec
        The grid (its ``size`` is the length of the workspace progress bar).
    """
    from origami_haptics.workspace.grid import GridSpec

    return GridSpec.from_steps(2.0, 5.0) if quick else GridSpec()


def bandwidth_runs(quick: bool) -> int:
    """Number of closed-loop runs the bandwidth part of :func:`reproduce` makes (for one progress bar).

    Parameters
    ----------
    quick : bool
        The quick run's shorter protocol and study.

    Returns
    -------
    int
        Runs of the protocol plus runs of the sensitivity study (dimensionless).
    """
    from origami_haptics.experiments.bandwidth import STUDY_FREQUENCIES, study_runs

    proto = quick_bandwidth_protocol() if quick else full_bandwidth_protocol()
    study = study_runs(**_QUICK_STUDY) if quick else study_runs(STUDY_FREQUENCIES)
    return len(proto.dofs) * proto.sweeps * len(proto.frequencies) + study


def _bandwidth(model: DeviceModel, quick: bool, out_dir: Path | None, figures: list[str], progress: Any
               ) -> tuple[dict[str, Any], dict[str, Any]]:
    from origami_haptics.experiments.bandwidth import (PAPER_FREQUENCIES, REFERENCE_LEVEL, pd_poles, run_bandwidth,
                                                       sensitivity_study)
    from origami_haptics.experiments.frequency import DOF_NAMES, cutoff_frequency

    proto = quick_bandwidth_protocol() if quick else full_bandwidth_protocol()
    bw = run_bandwidth(model, proto, progress=progress)
    in_paper = bw.frequencies <= max(PAPER_FREQUENCIES) + 1e-9
    paper_range = {}
    for d, name in enumerate(DOF_NAMES):
        c = cutoff_frequency(bw.frequencies[in_paper], bw.magnitude_db[d, in_paper])
        paper_range[name] = c if math.isfinite(c) else None
    paper = {"overall_cutoff_hz": BANDWIDTH["overall_cutoff_hz"], "limiting_dof": BANDWIDTH["limiting_dof"]}
    bandwidth = {**bw.to_dict(), "paper": paper, "pd_loop": pd_poles(model),
                 "cutoff_within_paper_range_hz": paper_range, "reference_level": REFERENCE_LEVEL,
                 "derivative_cutoff_hz": model.controller.derivative_cutoff,
                 "protocol": (f"quick ({len(proto.frequencies)} frequencies to {proto.frequencies[-1]:g} Hz, 1 sweep)" if quick
                              else f"paper's, 3 sweeps, on its 18 frequencies and {len(proto.frequencies) - 18} more up to "
                                   f"{proto.frequencies[-1]:g} Hz")}
    study = sensitivity_study(model, progress=progress, paper_cutoff_hz=BANDWIDTH["overall_cutoff_hz"],
                              **(_QUICK_STUDY if quick else {}))
    sens = {**study.to_dict(), "scope": "quick: two groups" if quick else "full"}
    if out_dir is not None:
        (out_dir / "bandwidth").mkdir(parents=True, exist_ok=True)
        for name, fig in (("bode.png", bw.plot(BANDWIDTH["overall_cutoff_hz"])), ("sensitivity.png", study.plot())):
            fig.savefig(out_dir / "bandwidth" / name, dpi=110)
            figures.append(str((out_dir / "bandwidth" / name).resolve()))
    return bandwidth, sens


def _box_convergence(model: DeviceModel, quick: bool) -> dict[str, Any]:
    """The largest constant-orientation box against the grid step (issue: the box depended on the grid): the step
    is halved from 1 mm (quick: from 4 to 2 mm) until the volume changes less than 2 %.

    Parameters
    ----------
    model : DeviceModel
    quick : bool
        Coarse steps only (for a fast check).

    Returns
    -------
    dict
        :meth:`workspace.convergence.Convergence.to_dict` plus its text ``lines`` (mm, cm³).
    """
    from origami_haptics.workspace import convergence as cv

    study = (cv.convergence_study(model, start_step=0.004, min_step=0.002) if quick
             else cv.convergence_study(model, start_step=0.001, min_step=0.000125))
    return {**study.to_dict(), "lines": study.lines()}


def reproduce(
    model: DeviceModel, *, quick: bool = False, out_dir: Path | None = None, progress: Any = None,
    bandwidth_progress: Any = None, demo_progress: Any = None,
) -> Reproduction:
    """Compute every available section of the paper's results for ``model``.

    ``quick`` uses a coarse workspace grid (2 mm, 5°) instead of the default (1 mm, 2.5°), a short bandwidth
    protocol and a reduced sensitivity study. With ``out_dir`` the figures are written there. ``progress`` is a
    callable taking a count of poses (a progress bar's update); ``bandwidth_progress`` one taking a count of
    closed-loop runs (:func:`bandwidth_runs` of them: the bandwidth protocol and the sensitivity study);
    ``demo_progress`` one taking a count of the two VR demos (called with 0 as they start).

    Parameters
    ----------
    model : DeviceModel
        The device.
    quick : bool
        Coarse grid and short protocols.
    out_dir : pathlib.Path, optional
        Folder for the figures (none written without it).
    progress, bandwidth_progress, demo_progress : callable, optional
        ``update(n)`` for workspace poses, closed-loop runs and demos (dimensionless counts).

    Returns
    -------
    Reproduction
        Every number, in the paper's units.
    """
    failed: dict[str, str] = {}
    figures: list[str] = []

    def section(name: str, fn: Any, default: Any) -> Any:
        # one section that raises must not lose the others: it is reported as failed, the rest is written
        try:
            return fn()
        except Exception as exc:  # noqa: BLE001 - every error, named in the report
            failed[name] = f"{type(exc).__name__}: {exc}"
            return default

    kinematics = section("kinematics", lambda: _kinematics(model), [])
    forces = section("forces", lambda: _forces(model), {})
    summary = section("workspace", lambda: _workspace(model, quick, out_dir, figures, progress), {})
    bandwidth, sens = section("bandwidth", lambda: _bandwidth(model, quick, out_dir, figures, bandwidth_progress),
                              ({}, {}))
    demos, comparisons = section("demos", lambda: _demos(model, out_dir, figures, demo_progress), ({}, {}))
    return Reproduction(
        model_name=model.name,
        specification=_spec(model),
        kinematics=kinematics,
        forces=forces,
        workspace=summary,
        bandwidth=bandwidth,
        demos=demos,
        demo_comparisons=comparisons,
        sensitivity=sens,
        figures=figures,
        pending=dict(PENDING),
        failed=failed,
    )


def _workspace(model: DeviceModel, quick: bool, out_dir: Path | None, figures: list[str], progress: Any
               ) -> dict[str, Any]:
    from origami_haptics.workspace import analysis as ws

    result = ws.analyse_workspace(model, workspace_grid(quick), progress=progress)
    summary = result.summary()
    summary["paper_comparison"] = paper_comparison(result)
    summary["convergence"] = _box_convergence(model, quick)
    if out_dir is not None:
        from origami_haptics.workspace.force_map import force_map
        # the workspace's own force maps sit on its grid's nearest z; the report draws them at the neutral pose
        figures += [str(p.resolve()) for p in result.save_figures(out_dir / "workspace") if p.name != "force_maps.png"]
        fm = force_map(model, model.limits.neutral_pose[2], n=13 if quick else 25)
        path = out_dir / "workspace" / "force_maps_neutral.png"
        fm.plot().savefig(path, dpi=110)
        figures.append(str(path.resolve()))
    return summary


def save(rep: Reproduction, out_dir: Path) -> list[Path]:
    """Write ``results.json``, ``report.txt`` and ``report.html`` into ``out_dir``."""
    from origami_haptics.paper.html import write_html

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / "results.json", out_dir / "report.txt", out_dir / "report.html"]
    paths[0].write_text(rep.to_json(), encoding="utf-8")
    paths[1].write_text(write_text_report(rep) + "\n", encoding="utf-8")
    write_html(rep, paths[2])
    return paths
