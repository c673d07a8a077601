"""The text report of ``ohd reproduce`` (report.txt): every section of a :class:`~origami_haptics.paper.reproduce.Reproduction`
as aligned lines, each model number beside the paper's, in the paper's units."""

from __future__ import annotations

from typing import Any


__all__ = ["write_text_report"]

#: Row names of Table II in the reports.
_ROW_NAME = {"+x": "max force +x", "-x": "max force −x", "+y": "max force +y", "-y": "max force −y",
             "+z": "max force +z", "theta+": "max torque θ+", "theta-": "max torque θ−"}

#: Keys of a force table that are not rows.
_FORCE_META = ("note", "current_limit_A", "friction_output_torque_mNm", "backdrive_efficiency")


def write_text_report(rep: Any) -> str:
    """Plain-text rendering of a reproduction in the paper's units.

    Parameters
    ----------
    rep : Reproduction
        The result of :func:`origami_haptics.paper.reproduce.reproduce`.

    Returns
    -------
    str
        The report (mm, degrees, N, N·mm, Hz; each model number beside the paper's).
    """
    lines = [f"origami-haptics reproduction of the paper's results — model '{rep.model_name}'", ""]
    lines.append("Table I (specification) — model vs paper")
    for r in rep.specification:
        lines.append(f"  {r['item']:<32} model {r['model']:>10.6g}   paper {r['paper']:>10.6g} {r['unit']}")
    lines += ["", "Kinematics — docs/device-facts.md §7 reference poses (mm, deg)"]
    for r in rep.kinematics:
        lines.append(
            f"  pose {tuple(r['pose_mm_deg'])}: q error {r['max_q_error_deg']:.1e}°, {r['fk_real_solutions']} real FK "
            f"solutions, FK∘IK error {r['fk_round_trip_error_m']:.1e} m, cond {r['condition_number']:.3g}"
        )
    lines += ["", "Table II (maximum forces) — model prediction (continuous actuator limits) vs paper measurement"]
    lines.append(f"  {rep.forces['note']}")
    lines.append(f"  dry friction (on the motor shaft, before the gear) at each gearhead output, motoring "
                 f"{rep.forces['friction_output_torque_mNm']:.2f} mN·m; "
                 f"backdrive efficiency: {rep.forces['backdrive_efficiency']}")
    for label, table in rep.forces.items():
        if label in _FORCE_META:
            continue
        lines.append(f"  at the {label}:")
        for k, v in table.items():
            lines.append(
                f"    {_ROW_NAME[k]:<14} model {v['model']:8.3f} {v['unit']:<5} paper {v['paper_mean']:6.2f} ± {v['paper_std']:.2f}"
                f"   difference {v['difference']:+.3f}"
            )
    lines.append(
        "    (the model is rigid, and the paper does not state the pose of its measurement: the prediction changes "
        "several-fold between the two poses; the friction-aware neutral-pose figures are the comparison)"
    )
    if rep.workspace:
        w = rep.workspace
        lines += ["", "Workspace (Fig. 5) — model vs paper", f"  constraints: {w['constraints']}",
                  f"  constant orientation: {w['rotation_requirement']}; grid steps "
                  + ", ".join(f"{k} {v:g}" for k, v in w["grid_steps_mm_deg"].items()) + " (mm, deg)"]
        for r in w["paper_comparison"]:
            lines.append(f"  {r['quantity']:<62} model {r['model']:7.2f}  paper {r['paper']:7.2f}  "
                         f"diff {r['difference']:+6.2f} {r['unit']}" + (f"  ({r['note']})" if r["note"] else ""))
        conv = w.get("convergence")
        if conv:
            lines.append(f"  largest box against the grid step (halved until the volume changes < {conv['tolerance']:.0%};"
                         f" {'converged' if conv['converged'] else 'NOT converged at the finest step'}):")
            lines += ["    " + s for s in conv["lines"]]
        lines.append(
            "  (gaps: the paper does not state its constraints or grid; its Fig. 5 caption gives other extents "
            "(±24, ±26, ±18 mm) than its text; collisions of legs with finger and plate and the origami's "
            "compliance are not in the model)"
        )
    if rep.bandwidth:
        b = rep.bandwidth
        lines += ["", f"Bandwidth (Fig. 4) — simulated device, {b['protocol']}"]
        lines.append(f"  −3 dB reference: {b['reference_level']}")
        for name in ("x", "y", "z", "theta"):
            c = b["cutoff_hz"][name]
            txt = f"> {b['highest_frequency_hz']:g} Hz" if b["cutoff_above_range"][name] else f"{c:.2f} Hz"
            cp = b["cutoff_within_paper_range_hz"][name]
            lines.append(f"  {name:<6} −3 dB cut-off {txt}  (within the paper's 0.1–15 Hz: "
                         + ("above 15 Hz" if cp is None else f"{cp:.2f} Hz") + ")")
        oc = b["overall_cutoff_hz"]
        lines.append(
            f"  overall {'> %g Hz' % b['highest_frequency_hz'] if oc is None else '%.2f Hz' % oc} ({b['limiting_dof']}); "
            f"paper: {b['paper']['overall_cutoff_hz']:g} Hz ({b['paper']['limiting_dof']})"
        )
        pd = b["pd_loop"]
        lines.append(
            f"  (what sets the model's cut-off: the PD gains on the reflected rotor inertia N²J = "
            f"{pd['reflected_inertia']:.3g} kg·m² give ζ = {pd['damping_ratio']:.2f} and a slow pole at "
            f"{pd['slow_pole_hz']:.1f} Hz; that linear loop alone is −3 dB at {pd['pd_cutoff_hz']:.1f} Hz, with the "
            f"assumed {b['derivative_cutoff_hz']:g} Hz derivative filter at {pd['pd_filtered_cutoff_hz']:.1f} Hz; dry "
            "friction and the gearhead's braking efficiency take the simulation the rest of the way)"
        )
    if rep.sensitivity:
        from origami_haptics.experiments.bandwidth import SensitivityStudy

        sd = rep.sensitivity
        st = SensitivityStudy(sd["dof"], tuple(sd["frequencies_hz"]), tuple(sd["rows"]), sd["baseline_cutoff_hz"],
                              sd["paper_cutoff_hz"], sd["reference"])
        lines += ["", f"Bandwidth sensitivity ({sd['scope']}; z, one sweep, no tracker noise; none of it is in the "
                      "default model)"]
        lines += ["  " + ln for ln in st.table().splitlines()]
        lines.append("  within 1 Hz of the paper's 9 Hz: " + (", ".join(sd["reaches_paper"]) or "none of these variants"))
    for name, d in rep.demos.items():
        fig = {"surface": "Fig. 6", "pick": "Fig. 7"}.get(name, "")
        pd_, pa = d["peak_desired"], d["peak_achieved"]
        lines += ["", f"VR demo '{name}' ({fig}) — through rendering, control and the simulated device"]
        lines.append(f"  first contact at {d['first_contact_s']:.2f} s; phases: " + "; ".join(f"{a:g}-{b:g} s {lab}" for a, b, lab in d["phases"]))
        lines.append("  peak |desired| / |achieved|: " + ", ".join(
            f"{k} {pd_[k]:.2f}/{pa[k]:.2f}" for k in ("Fx_N", "Fy_N", "Fz_N", "Mz_Nmm")))
        ft = d.get("force_tracking", {})
        if ft.get("median_Fz_ratio") is not None:
            lines.append(f"  force tracking: median achieved / commanded Fz in contact {ft['median_Fz_ratio']:.3f} "
                         f"over {ft['ticks']} ticks (commanded Fz > {ft['threshold_N']:g} N; Jᵀ feed-forward on)")
        mg = d.get("position_loop_margins")
        if mg:
            lines.append(f"  position loop (linearised at the neutral pose, pad in contact): gain margin "
                         f"{min(mg['gain_margin_dB']):.1f} dB per leg ({mg['coupled_gain_margin_dB']:.1f} dB coupled), "
                         f"phase margin {min(mg['phase_margin_deg']):.1f}° at {mg['crossover_Hz'][0]:.1f} Hz; the "
                         "feed-forward adds no feedback path")
        if name in rep.demo_comparisons:
            from origami_haptics.paper.demo_compare import text_lines

            lines += text_lines(name, rep.demo_comparisons[name])
    if rep.pending:
        lines += ["", "Not yet regenerated (no numbers shown until the analysis exists):"]
        lines += [f"  - {k}: {v}" for k, v in rep.pending.items()]
    return "\n".join(lines)
