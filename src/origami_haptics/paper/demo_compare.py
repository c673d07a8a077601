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
  (lag of the loop, dry friction);
* ``carried in``: an achieved peak at the very start of a phase whose desired is (near) zero comes from the phase
  before: the tactor follows its target late (the time lag is measured over the 0.3 s before the phase), as in the
  surface demo's release, where the twist's command has unwound to zero but the tactor has not yet;
* ``dry friction``: the motors' dry friction, before the gearhead, lets the position loop hold the tactor anywhere
  within a dead band about its target (:func:`friction_dead_band`, given in the component's unit).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from origami_haptics.haptics.contact import disc_torsion_arm
from origami_haptics.paper.numbers import FIG6, FIG7

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["compare_demo", "loop_skin_ratio", "friction_dead_band"]

_COMP = ("Fx", "Fy", "Fz", "Mz")
_SCALE = np.array([1.0, 1.0, 1.0, 1e3])  # N, N, N, N·mm for display
_FLOOR = np.array([0.02, 0.02, 0.02, 0.2e-3])  # below this a component counts as absent [N, N·m]


def _loop_and_pad(model: "DeviceModel") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """dψ/dp, the position loop's task-space stiffness K_loop = Jψ⁻ᵀ diag(Kp) Jψ⁻¹ and the fingerpad's diag(k, k,
    k, k_θ), at the neutral pose (SI units)."""
    from origami_haptics.mechanism.kinematics import jacobian_motor

    Jinv = np.linalg.inv(jacobian_motor(model, np.array(model.limits.neutral_pose)))  # dψ/dp
    K_loop = Jinv.T @ (model.controller.kp * np.eye(4)) @ Jinv
    fp = model.fingerpad
    return Jinv, K_loop, np.diag([fp.stiffness] * 3 + [fp.torsional_stiffness])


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
    _, K_loop, k = _loop_and_pad(model)
    M = k @ np.linalg.solve(K_loop + k, K_loop)  # achieved wrench per commanded displacement... per k: /k
    return np.diag(M) / np.diag(k)


def friction_dead_band(model: "DeviceModel") -> np.ndarray:
    """How far from its target the position loop can leave the tactor at rest, per pose component, because of the
    motors' dry friction (before the gearhead, so η N τ_c at the output when motoring and N τ_c / η when
    backdriven, :func:`mechanism.statics.friction_output_torque`): along component j each leg's friction opposes
    the legs' motion dψ/dp_j, and the loop and the pad, in parallel at the neutral pose, resist with K_loop + k:
    Δp = (K_loop + k)⁻¹ Jψ⁻ᵀ τ_f, its j-th entry.

    Parameters
    ----------
    model : DeviceModel
        The device (motor friction, gearhead, PID gain, fingerpad stiffness).

    Returns
    -------
    numpy.ndarray, shape (2, 4)
        Half-width of the dead band in x, y, z [m] and θ [rad]; row 0 with the friction motoring, row 1
        backdriven (the two bounds). Times diag(k, k, k, k_θ) it is the wrench the pad receives [N, N, N, N·m].
    """
    from origami_haptics.mechanism.statics import friction_output_torque

    Jinv, K_loop, k = _loop_and_pad(model)
    out = np.zeros((2, 4))
    for row, flow in enumerate(("motoring", "backdriving")):
        tau = friction_output_torque(model, flow) * np.sign(Jinv)  # column j: the friction against motion along p_j
        out[row] = np.diag(np.linalg.solve(K_loop + k, Jinv.T @ tau))
    return out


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
    k_pad = np.diag(_loop_and_pad(model)[2])
    band = friction_dead_band(model) * k_pad * _SCALE  # (2, 4) in the display units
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
            unit = "N·mm" if name == "Mz" else "N"
            dead = (f"dry friction alone leaves the tactor anywhere within {band[0, j]:.2f}–{band[1, j]:.2f} {unit} of "
                    "its target (dead band N τ_c / Kp through the loop and the pad)")
            if pd >= _FLOOR[j] and got > 1.15:
                reasons.append(f"above desired: {dead}, and the other components couple in through the Jacobian")
            if slip[sel].any() and name != "Fz":
                reasons.append(f"skin friction: the pad slipped (on its limit surface) in {slip[sel].mean():.0%} of the phase")
            if pd >= _FLOOR[j] and got < 0.85 * ratio[j] and not slip[sel].any():
                reasons.append("dynamics: below the static prediction (loop lag and dry friction)")
            if pd < _FLOOR[j] <= pa:
                carried = _carried_in(res, sel, j, k_pad[j])
                reasons.append("achieved without a desired value: " + (f"{carried}; {dead}" if carried else dead))
            rows.append({"phase": label, "window_s": [a, b], "component": name, "unit": unit,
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


def _carried_in(res: Any, sel: np.ndarray, j: int, k: float, window: float = 0.3, max_lag: float = 0.15) -> str:
    """Why a phase starts with an achieved value its desired does not have, measured on the run ("" if its peak is
    not at the start): the achieved then, the pad's displacement it means (``k`` the pad's stiffness of component
    j, N/m or N·m/rad), the time lag with which the achieved followed the desired over the ``window`` [s] before the
    phase (the shift up to ``max_lag`` [s] that matches them best) and when it falls below the floor."""
    idx = np.flatnonzero(sel)
    a, d, t = res.achieved[:, j], res.desired[:, j], res.t
    ia = idx[np.argmax(np.abs(a[idx]))]
    if t[ia] - t[idx[0]] > 0.01:
        return ""
    dt = float(np.median(np.diff(t)))
    before = np.flatnonzero((t >= t[idx[0]] - window) & (t < t[idx[0]]))
    unit, off = ("N·mm", f"{math.degrees(a[ia] / k):+.2f}°") if j == 3 else ("N", f"{a[ia] / k * 1e3:+.3f} mm")
    text = (f"carried in from the phase before: at its start ({t[idx[0]]:.3f} s) the desired is {d[idx[0]] * _SCALE[j]:+.2f} "
            f"{unit} but the achieved still {a[ia] * _SCALE[j]:+.2f} {unit} (the tactor {off} off the pad's rest)")
    if before.size > 1 and np.ptp(d[before]) >= _FLOOR[j]:
        lags = np.arange(min(int(round(max_lag / dt)), before[0]) + 1)
        err = [float(np.mean(np.abs(a[before] - d[before - n]))) for n in lags]
        text += (f", having followed the desired {lags[int(np.argmin(err))] * dt * 1e3:.0f} ms late over the "
                 f"{window:.1f} s before (the position loop's lag, with its dry friction)")
    below = idx[(idx > ia) & (np.abs(a[idx]) < _FLOOR[j])]
    if below.size:
        text += f"; below {_FLOOR[j] * _SCALE[j]:.2f} {unit} {(t[below[0]] - t[ia]) * 1e3:.0f} ms later"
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
