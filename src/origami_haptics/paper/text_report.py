"""The text report of ``ohd reproduce`` (report.txt): every section of a :class:`~origami_haptics.paper.reproduce.Reproduction`
as aligned lines, each model number beside the paper's, in the paper's units."""

from __future__ import annotations

import math
from typing import Any


__all__ = ["write_text_report", "spec_note", "force_note", "sensitivity_lines"]

#: Row names of Table II in the reports.
_ROW_NAME = {"+x": "max force +x", "-x": "max force −x", "+y": "max force +y", "-y": "max force −y",
             "+z": "max force +z", "theta+": "max torque θ+", "theta-": "max torque θ−"}

#: Keys of a force table that are not rows.
_FORCE_META = ("note", "current_limit_A", "friction_output_torque_mNm", "backdrive_efficiency")


#: Table II's opposite directions: a model symmetric between them cannot give the paper's asymmetry.
_PAIRS = {"+x": "-x", "-x": "+x", "+y": "-y", "-y": "+y", "theta+": "theta-", "theta-": "theta+"}


def spec_note(row: dict[str, Any]) -> str:
    """Why a Table I row's model value differs from the paper's ("" when they agree): computed from the row.

    Parameters
    ----------
    row : dict
        ``item``, ``model``, ``paper``, ``unit``.

    Returns
    -------
    str
    """
    m, p = float(row["model"]), float(row["paper"])
    if math.isclose(m, p, rel_tol=1e-9):
        return ""
    if "ratio" in row["item"]:
        return (f"the model uses the gearhead's exact ratio {m:g} (maxon data); the paper gives the nominal {p:g}:1 "
                f"({(m - p) / p:+.2%})")
    return f"differs by {m - p:+.6g} {row['unit']}"


def force_note(table: dict[str, Any], key: str) -> str:
    """Why a Table II row lies outside twice the paper's spread ("" if it does not), computed from the table: when
    the model gives the same magnitude in the opposite direction but the paper's two directions differ by more
    than their spreads, the gap is an asymmetry of the built device that the rigid model, symmetric at this pose,
    cannot give.

    Parameters
    ----------
    table : dict
        Rows by direction (``model``, ``paper_mean``, ``paper_std``, ``unit``).
    key : str
        The row ("+x", ..., "theta-").

    Returns
    -------
    str
    """
    v = table[key]
    if abs(v["model"] - v["paper_mean"]) <= 2.0 * v["paper_std"]:
        return ""
    o = table.get(_PAIRS.get(key, ""))
    if o is None:
        return f"outside 2σ of the paper ({(v['model'] - v['paper_mean']) / v['paper_std']:+.1f}σ)"
    sym = math.isclose(abs(v["model"]), abs(o["model"]), rel_tol=0.01)
    gap = abs(abs(v["paper_mean"]) - abs(o["paper_mean"]))
    spread = math.hypot(v["paper_std"], o["paper_std"])
    if sym and gap > spread:
        return (f"the model is symmetric here: {_ROW_NAME[key][-2:].strip()} and {_ROW_NAME[_PAIRS[key]][-2:].strip()} "
                f"both {abs(v['model']):.3g} {v['unit']}; the paper's two differ by {gap:.3g} {v['unit']} "
                f"({abs(v['paper_mean']):.3g} vs {abs(o['paper_mean']):.3g}), beyond their spreads: no rigid model "
                "symmetric at this pose matches both")
    return f"outside 2σ of the paper ({(v['model'] - v['paper_mean']) / v['paper_std']:+.1f}σ)"


def _bandwidth_line(b: dict[str, Any], name: str) -> str:
    """One DoF's cut-off over the measured range, and what the paper's 0.1–15 Hz alone would show."""
    top = b["highest_frequency_hz"]
    c, cp = b["cutoff_hz"][name], b["cutoff_within_paper_range_hz"][name]
    head = f"  {name:<6} −3 dB " + (f"not reached up to {top:g} Hz" if b["cutoff_above_range"][name] else f"at {c:.2f} Hz")
    if cp is None:
        alone = "would not reach it"
    elif c is not None and math.isclose(c, cp, abs_tol=0.005):
        alone = "give the same"
    else:
        alone = f"give {cp:.2f} Hz"
    return f"{head} (measured 0.1–{top:g} Hz; the paper's frequencies alone, 0.1–15 Hz, {alone})"


def sensitivity_lines(sd: dict[str, Any]) -> list[str]:
    """The bandwidth sensitivity study as report lines (cut-off per variant [Hz]; a resonance-peak column only if
    some variant has a peak: the magnitude is measured against its value at the lowest frequency, so a response
    that only falls has a peak of exactly 0 dB, and a column of zeros says nothing).

    Parameters
    ----------
    sd : dict
        :meth:`experiments.bandwidth.SensitivityStudy.to_dict`.

    Returns
    -------
    list of str
    """
    top = sd["frequencies_hz"][-1]
    peaks = any(r["peak_db"] > 0.005 for r in sd["rows"])
    lines = [f"{'group':<18}{'variant':<38}{'cut-off [Hz]':>13}" + (f"{'peak [dB]':>11}" if peaks else "")]
    for r in sd["rows"]:
        c = f"> {top:g}" if r["cutoff_hz"] is None else f"{r['cutoff_hz']:.2f}"
        lines.append(f"{r['group']:<18}{r['variant']:<38}{c:>13}" + (f"{r['peak_db']:>11.2f}" if peaks else ""))
    if not peaks:
        lines.append("no variant has a resonance peak: each magnitude only falls from its value at "
                     f"{sd['frequencies_hz'][0]:g} Hz (so no peak column)")
    near = [r for r in sd["rows"] if r["cutoff_hz"] is not None and math.isfinite(sd["paper_cutoff_hz"])
            and abs(r["cutoff_hz"] - sd["paper_cutoff_hz"]) <= 1.0]
    lines.append(f"variants whose cut-off is within 1 Hz of the paper's {sd['paper_cutoff_hz']:g} Hz: " + (
        "; ".join(f"{r['group']} {r['variant']} ({r['cutoff_hz']:.2f} Hz)" for r in near) or "none"))
    return lines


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
        note = spec_note(r)
        lines.append(f"  {r['item']:<32} model {r['model']:>10.6g}   paper {r['paper']:>10.6g} {r['unit']}"
                     + (f"   ({note})" if note else ""))
    lines += ["", "Kinematics — reference poses (mm, deg), each with where it comes from"]
    for r in rep.kinematics:
        err = "no reference leg angles" if r["max_q_error_deg"] is None else f"q error {r['max_q_error_deg']:.1e}°"
        lines.append(
            f"  pose {tuple(r['pose_mm_deg'])}: {err}, {r['fk_real_solutions']} real FK "
            f"solutions, FK∘IK error {r['fk_round_trip_error_m']:.1e} m, cond {r['condition_number']:.3g}"
            f" [{r.get('pose_source', '')}]"
        )
    lines += ["", "Table II (maximum forces) — model prediction (continuous actuator limits) vs paper measurement"]
    lines.append(f"  {rep.forces.get('note', 'not computed (see the failed sections)')}")
    if rep.forces:
        lines.append(f"  dry friction (on the motor shaft, before the gear) at each gearhead output, motoring "
                     f"{rep.forces['friction_output_torque_mNm']:.2f} mN·m; "
                     f"backdrive efficiency: {rep.forces['backdrive_efficiency']}")
    for label, table in rep.forces.items():
        if label in _FORCE_META:
            continue
        lines.append(f"  at the {label}:")
        for k, v in table.items():
            note = force_note(table, k)
            lines.append(
                f"    {_ROW_NAME[k]:<14} model {v['model']:8.3f} {v['unit']:<5} paper {v['paper_mean']:6.2f} ± {v['paper_std']:.2f}"
                f"   difference {v['difference']:+.3f}" + (f"   ({note})" if note else "")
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
        lines += [_bandwidth_line(b, name) for name in ("x", "y", "z", "theta")]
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
        sd = rep.sensitivity
        lines += ["", f"Bandwidth sensitivity ({sd['scope']}; z, one sweep, no tracker noise; none of it is in the "
                      "default model)"]
        lines += ["  " + ln for ln in sensitivity_lines(sd)]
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
    if getattr(rep, "failed", None):
        lines += ["", "FAILED sections (the others above are complete):"]
        lines += [f"  - {k}: {v}" for k, v in rep.failed.items()]
    if rep.pending:
        lines += ["", "Not yet regenerated (no numbers shown until the analysis exists):"]
        lines += [f"  - {k}: {v}" for k, v in rep.pending.items()]
    return "\n".join(lines)
