"""Figs. 6 and 7 as measured comparisons: the paper's captions (paper/numbers.py FIG6, FIG7) against the demo runs
of :mod:`origami_haptics.experiments.demos`, with desired vs achieved wrench per phase and the reason for each gap.

Reasons are diagnosed, not assumed, from the run and the model:

* ``clip``: the rendering asked for more than the device's capability at the neutral pose (the current limit),
  so the desired wrench was clipped (rendered vs desired);
* ``software box``: the skin model's tactor target left the allowed pose box and was projected back;
* ``position loop``: the authors' scheme is position control, so the PID's stiffness K_loop = Jψ⁻ᵀ Kp Jψ⁻¹ is in
  series with the skin k: statically the pad receives (K_loop + k)⁻¹ K_loop of the commanded displacement (the
  predicted ratio is given per component);
* ``skin friction``: the pad sat on its limit surface (the contact slipped) for part of the phase;
* ``unilateral pad``: the desired normal force was negative (a pad cannot pull);
* ``dynamics``: what remains when the achieved level is below the static prediction by more than 15 %
  (lag of the loop, dry friction).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from origami_haptics.haptics.contact import disc_torsion_arm
from origami_haptics.paper.numbers import FIG6, FIG7

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["compare_demo", "loop_skin_ratio"]

_COMP = ("Fx", "Fy", "Fz", "Mz")
_SCALE = np.array([1.0, 1.0, 1.0, 1e3])  # N, N, N, N·mm for display
_FLOOR = np.array([0.02, 0.02, 0.02, 0.2e-3])  # below this a component counts as absent [N, N·m]


def loop_skin_ratio(model: "DeviceModel") -> np.ndarray:
    """Static achieved/desired per component (Fx, Fy, Fz, Mz) of a position loop in series with the skin, at the
    neutral pose: diag(k (K_loop + k)⁻¹ K_loop / k) with K_loop = Jψ⁻ᵀ diag(Kp) Jψ⁻¹ (torque reaches the output as
    commanded when motoring) and k = diag(k, k, k, k_θ) of the fingerpad.

    Parameters
    ----------
    model : DeviceModel
        The device (its PID gains and fingerpad stiffness).

    Returns
    -------
    numpy.ndarray, shape (4,)
        Achieved over desired for Fx, Fy, Fz, Mz (dimensionless).
    """
    from origami_haptics.mechanism.kinematics import jacobian_motor

    p = np.array(model.limits.neutral_pose)
    Jpsi = jacobian_motor(model, p)  # dp/dψ
    Jinv = np.linalg.inv(Jpsi)
    K_loop = Jinv.T @ (model.controller.kp * np.eye(4)) @ Jinv
    fp = model.fingerpad
    k = np.diag([fp.stiffness] * 3 + [fp.torsional_stiffness])
    M = k @ np.linalg.solve(K_loop + k, K_loop)  # achieved wrench per commanded displacement... per k: /k
    return np.diag(M) / np.diag(k)


def _on_limit_surface(model: "DeviceModel", w: np.ndarray) -> np.ndarray:
    fp = model.fingerpad
    fn = np.maximum(w[:, 2], 1e-12)
    if fp.contact == "bonded":
        return np.zeros(w.shape[0], dtype=bool)
    mmax = fp.friction * disc_torsion_arm(fp.contact_radius) * fn
    s2 = (w[:, 0] ** 2 + w[:, 1] ** 2) / (fp.friction * fn) ** 2 + w[:, 3] ** 2 / mmax**2
    return (w[:, 2] > 1e-6) & (s2 > 0.98)


def _phase_rows(model: "DeviceModel", res: Any, box_moved: np.ndarray) -> list[dict]:
    ratio = loop_skin_ratio(model)
    slip = _on_limit_surface(model, res.achieved)
    rows = []
    for a, b, label in res.phases:
        sel = (res.t >= a) & (res.t < b)
        if not sel.any():
            continue
        for j, name in enumerate(_COMP):
            d = res.desired[sel, j]
            ach = res.achieved[sel, j]
            pd, pa = float(np.max(np.abs(d))), float(np.max(np.abs(ach)))
            if pd < _FLOOR[j] and pa < _FLOOR[j]:
                continue
            reasons = []
            clipped = np.abs(res.rendered[sel, j]) > np.abs(d) + 1e-9
            if clipped.any():
                reasons.append(f"clip: rendered up to {np.max(np.abs(res.rendered[sel, j])) * _SCALE[j]:.2f}, the "
                               f"device's capability at the neutral pose allows {pd * _SCALE[j]:.2f} ({clipped.mean():.0%} of the phase)")
            if box_moved[sel].any():
                reasons.append(f"software box: the tactor target was projected in {box_moved[sel].mean():.0%} of the phase")
            if name == "Fz" and np.any(d < -1e-9):
                reasons.append("unilateral pad: the desired normal force was negative (a pull)")
            got = pa / pd if pd >= _FLOOR[j] else math.nan
            if pd >= _FLOOR[j] and got < 1.0:
                reasons.append(f"position loop in series with the skin: static prediction {ratio[j]:.2f} of desired")
            if pd >= _FLOOR[j] and got > 1.0:
                reasons.append(_above_desired(res, sel, j))
            if pd >= _FLOOR[j] and got > 1.15:
                reasons.append("above desired: dry friction holds the tactor off its target (dead band N τ_c / Kp of "
                               "the position loop) and the other components couple in through the Jacobian")
            if slip[sel].any() and name != "Fz":
                reasons.append(f"skin friction: the pad slipped (on its limit surface) in {slip[sel].mean():.0%} of the phase")
            if pd >= _FLOOR[j] and got < 0.85 * ratio[j] and not slip[sel].any():
                reasons.append("dynamics: below the static prediction (loop lag and dry friction)")
            if pd < _FLOOR[j] <= pa:
                reasons.append("achieved without a desired value: dry friction holds the tactor off its target "
                               "(dead band N τ_c / Kp of the position loop)")
            rows.append({"phase": label, "window_s": [a, b], "component": name,
                         "unit": "N·mm" if name == "Mz" else "N",
                         "desired_peak": pd * _SCALE[j], "achieved_peak": pa * _SCALE[j],
                         "desired_mean_abs": float(np.mean(np.abs(d))) * _SCALE[j],
                         "achieved_mean_abs": float(np.mean(np.abs(ach))) * _SCALE[j],
                         "achieved_over_desired": None if math.isnan(got) else got,
                         "reasons": reasons})
    return rows


def _above_desired(res: Any, sel: np.ndarray, j: int) -> str:
    """Where an achieved peak above the desired one comes from, measured on the run: when it comes and what the
    desired was then, and how far the achieved was already above the desired just before the phase (an excess
    carried in from the previous phase, as in the surface demo's release, where the desired falls to zero and the
    achieved follows it late)."""
    idx = np.flatnonzero(sel)
    d, a = np.abs(res.desired[:, j]), np.abs(res.achieved[:, j])
    ia, i_d = idx[np.argmax(a[idx])], idx[np.argmax(d[idx])]
    before = (res.t >= res.t[idx[0]] - 0.1) & (res.t < res.t[idx[0]])
    carry = float(np.mean(a[before] - d[before])) * _SCALE[j] if before.any() else math.nan
    unit = "N·mm" if j == 3 else "N"
    text = (f"above desired: the achieved peak comes at {res.t[ia]:.3f} s, {(res.t[ia] - res.t[i_d]) * 1e3:+.0f} ms from "
            f"the desired's, when the desired was {d[ia] * _SCALE[j]:.2f} {unit}")
    if math.isfinite(carry):
        text += (f"; over the 0.1 s before the phase the achieved was already {carry:+.2f} {unit} off the desired"
                 + (" (carried in from the phase before, not made in this one)" if carry > 0 else ""))
    return text


def _window(t: np.ndarray, mask: np.ndarray) -> tuple[float | None, float | None]:
    if not mask.any():
        return None, None
    return float(t[np.argmax(mask)]), float(t[len(mask) - 1 - np.argmax(mask[::-1])])


def _signs(x: np.ndarray, floor: float) -> list[int]:
    """The sequence of signs of x where |x| > floor, repeats removed."""
    s = np.sign(x[np.abs(x) > floor]).astype(int)
    out: list[int] = []
    for v in s.tolist():
        if not out or out[-1] != v:
            out.append(v)
    return out


def compare_demo(model: "DeviceModel", res: Any) -> dict[str, Any]:
    """The measured comparison of a demo run with its paper figure (surface: Fig. 6, pick: Fig. 7).

    Levels are in N and N·mm, times in s; ``phases`` lists desired vs achieved per phase and component with the
    diagnosed reasons (module docstring).

    Parameters
    ----------
    model : DeviceModel
        The device.
    res : DemoResult
        The run (:class:`~origami_haptics.experiments.demos.DemoResult`, SI units: N, N·m, s).

    Returns
    -------
    dict
        ``figure``, ``phases`` (desired vs achieved peaks per phase and component, with reasons),
        ``loop_skin_ratio`` (dimensionless), ``paper_rows`` (model vs paper, with unit) and the figure's checks
        (``signs``, or ``hold``, ``turn_in_grasp``, ``after_release``); N, N·mm, s, keys say which.
    """
    from origami_haptics.control.pipeline import PoseCommander

    cmd = PoseCommander(model)
    raw = np.array([cmd.pose_for_wrench(w) for w in res.desired])
    box_moved = np.any(np.abs(cmd.project(raw) - raw) > np.array([1e-6, 1e-6, 1e-6, 1e-4]), axis=1)
    out: dict[str, Any] = {"phases": _phase_rows(model, res, box_moved),
                           "loop_skin_ratio": dict(zip(_COMP, loop_skin_ratio(model).tolist())),
                           "achieved_source": "demo result (the fingerpad's reaction computed by experiments.demos)",
                           "paper_rows": []}
    t, d = res.t, res.desired
    rows = out["paper_rows"]
    if res.name == "surface":
        fig = "Fig. 6"
        start, end = _window(t, res.contact & (np.abs(d[:, 1]) > 0.1))
        ts, te = _window(t, np.abs(d[:, 3]) > 0.5e-3)
        p_sh, p_to = FIG6["shear"]["window_s"], FIG6["torsion"]["window_s"]
        for q, m, p in (("shear (|Fy| > 0.1 N) starts", start, p_sh[0]), ("shear ends", end, p_sh[1]),
                        ("torsion (|Mz| > 0.5 N·mm) starts", ts, p_to[0]), ("torsion ends", te, p_to[1])):
            if m is not None:
                rows.append({"quantity": q, "model": m, "paper": p, "unit": "s",
                             "explanation": "the scripted finger follows the caption's timing; contact and thresholds set the edges"})
        sh = (t >= p_sh[0]) & (t < p_sh[1])
        out["signs"] = {"shear_Fy_desired": _signs(d[sh, 1], 0.1), "shear_Fy_achieved": _signs(res.achieved[sh, 1], 0.1),
                        "torsion_Mz_desired": _signs(d[(t >= p_to[0]) & (t < p_to[1]), 3], 0.5e-3),
                        "torsion_Mz_achieved": _signs(res.achieved[(t >= p_to[0]) & (t < p_to[1]), 3], 0.5e-3),
                        "paper": "shear back and forth (both signs), twist clockwise then counter-clockwise"}
    else:
        fig = "Fig. 7"
        touch, _ = _window(t, d[:, 2] > 0.05)
        if touch is not None:
            rows.append({"quantity": "contact (desired Fz > 0.05 N)", "model": touch, "paper": FIG7["contact_s"], "unit": "s",
                         "explanation": "the paper gives 'about 2 s'; the script closes the grasp from 0.5 s and reaches the block before"})
        hold = next(((a, b) for a, b, lab in res.phases if lab == "hold"), None)
        if hold is not None:
            h = (t >= hold[0]) & (t < hold[1])
            fz = d[h, 2]
            sign_fy = float(np.sign(np.mean(d[h, 1])))
            rows.append({"quantity": "hold: sign of the shear Fy", "model": sign_fy, "paper": float(FIG7["hold"]["shear_y_sign"]),
                         "unit": "-", "explanation": "the block's weight pulls the finger pad toward −y of the device frame"})
            out["hold"] = {"Fz_mean_N": float(np.mean(fz)), "Fz_variation": float(np.std(fz) / max(np.mean(fz), 1e-12)),
                           "Fy_mean_N": float(np.mean(d[h, 1])), "Mz_mean_Nmm": float(np.mean(d[h, 3]) * 1e3),
                           "Fz_achieved_mean_N": float(np.mean(res.achieved[h, 2])),
                           "Fy_achieved_mean_N": float(np.mean(res.achieved[h, 1])),
                           "Mz_achieved_mean_Nmm": float(np.mean(res.achieved[h, 3]) * 1e3),
                           "paper": "constant normal force, shear toward −y and a twist until release"}
        lift = next(((a, b) for a, b, lab in res.phases if lab.startswith("lift")), None)
        if lift is not None and res.block_pose is not None:
            sl = (t >= lift[0]) & (t < lift[1])
            out["turn_in_grasp"] = {"block_turn_deg": float(np.degrees(np.ptp(res.block_pose[sl, 3]))),
                                    "Mz_desired_peak_Nmm": float(np.max(np.abs(d[sl, 3])) * 1e3),
                                    "paper": "torsion grows as the block turns in the grasp"}
        last = t > t[-1] - 0.2
        out["after_release"] = {"desired": (np.mean(d[last], axis=0) * _SCALE).tolist(),
                                "achieved": (np.mean(res.achieved[last], axis=0) * _SCALE).tolist(),
                                "units": "N, N, N, N·mm"}
    out["figure"] = fig
    return out


def text_lines(name: str, c: dict[str, Any]) -> list[str]:
    """The comparison as report lines."""
    lines = [f"  {c['figure']} measured comparison (achieved: {c['achieved_source']})"]
    for r in c["paper_rows"]:
        lines.append(f"    {r['quantity']:<36} model {r['model']:7.2f}  paper {r['paper']:6.2f} {r['unit']}")
    if "signs" in c:
        s = c["signs"]
        lines.append(f"    signs: shear Fy desired {s['shear_Fy_desired']}, achieved {s['shear_Fy_achieved']}; torsion Mz "
                     f"desired {s['torsion_Mz_desired']}, achieved {s['torsion_Mz_achieved']} (paper: {s['paper']})")
    if "hold" in c:
        h = c["hold"]
        lines.append(f"    hold: desired Fz {h['Fz_mean_N']:.2f} N (variation {h['Fz_variation']:.1%}), Fy {h['Fy_mean_N']:+.2f} N, "
                     f"Mz {h['Mz_mean_Nmm']:+.2f} N·mm; achieved {h['Fz_achieved_mean_N']:.2f}, {h['Fy_achieved_mean_N']:+.2f}, "
                     f"{h['Mz_achieved_mean_Nmm']:+.2f}")
    if "after_release" in c:
        lines.append("    after release: achieved " + ", ".join(f"{v:+.3f}" for v in c["after_release"]["achieved"])
                     + f" ({c['after_release']['units']})")
    lines.append("    per phase: desired peak → achieved peak (ratio); reasons")
    for r in c["phases"]:
        ratio = "—" if r["achieved_over_desired"] is None else f"{r['achieved_over_desired']:.2f}"
        lines.append(f"      {r['phase']:<30} {r['component']:<3} {r['desired_peak']:6.2f} → {r['achieved_peak']:6.2f} "
                     f"{r['unit']:<5} ({ratio}); " + "; ".join(r["reasons"]))
    return lines
