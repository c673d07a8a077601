"""The ``ohd`` command line. It speaks the paper's units (mm, degrees, N, N·mm) and labels them; ``--json`` gives
machine-readable output in the same units (keys say the unit)."""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import os
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from origami_haptics.mechanism import kinematics as kin
from origami_haptics.errors import OrigamiHapticsError
from origami_haptics.model.params import DeviceModel, default_model, describe, load_model, save_model
from origami_haptics.mechanism.statics import DIRECTIONS, force_capability

__all__ = ["main"]

_MM = 1e3


def _pose_si(x: float, y: float, z: float, th: float) -> np.ndarray:
    return np.array([x / _MM, y / _MM, z / _MM, math.radians(th)])


def _pose_paper(p: np.ndarray) -> list[float]:
    return [float(p[0] * _MM), float(p[1] * _MM), float(p[2] * _MM), float(np.degrees(p[3]))]


def _load(args: argparse.Namespace) -> DeviceModel:
    return load_model(args.model) if getattr(args, "model", None) else default_model()


def _emit(args: argparse.Namespace, data: Any, text: str) -> None:
    print(json.dumps(data, indent=2) if args.json else text)


# ---------------------------------------------------------------------------------------------------------- model


def _cmd_model_show(args: argparse.Namespace) -> int:
    model = _load(args)
    rows = describe(model)
    if args.json:
        print(json.dumps({"name": model.name, "fields": [dict(zip(("section", "field", "value", "unit", "source"), r)) for r in rows]}, indent=2))
        return 0
    print(f"device model: {model.name}" + (f"  (from {args.model})" if args.model else "  (the paper's device)"))
    w = max(len(r[1]) for r in rows)
    section = None
    for sec, name, value, unit, source in rows:
        if sec != section:
            print(f"\n[{sec}]")
            section = sec
        print(f"  {name:<{w}}  {value:>28} {unit:<14} {source}")
    print("\nderived:")
    print(f"  encoder counts per motor turn      {model.encoder.counts_per_turn}")
    print(f"  device assembly mode (sign det A)  {kin.assembly_sign(model):+.0f}")
    return 0


def _cmd_model_save(args: argparse.Namespace) -> int:
    model = _load(args)
    save_model(model, args.file)
    print(f"wrote the complete model '{model.name}' to {args.file}")
    return 0


# ---------------------------------------------------------------------------------------------------------- CSV


def _read_csv(path: str, names: Sequence[str]) -> np.ndarray:
    """Read rows of len(names) numbers; a first row that is not numeric is a header. Errors name the row."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise OrigamiHapticsError(f"cannot read {p}: {exc.strerror or exc}") from None
    rows = []
    for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or all(not c.strip() for c in row):
            continue
        try:
            vals = [float(c) for c in row]
        except ValueError:
            if not rows and lineno == 1:
                continue  # header
            raise OrigamiHapticsError(f"{p}, row {lineno}: expected {len(names)} numbers ({', '.join(names)}), got {row}") from None
        if len(vals) != len(names):
            raise OrigamiHapticsError(f"{p}, row {lineno}: expected {len(names)} values ({', '.join(names)}), got {len(vals)}")
        if not all(math.isfinite(v) for v in vals):
            raise OrigamiHapticsError(f"{p}, row {lineno}: values must be finite, got {row}")
        rows.append(vals)
    if not rows:
        raise OrigamiHapticsError(f"{p}: no data rows (expected columns {', '.join(names)})")
    return np.array(rows)


def _write_csv(path: str, header: Sequence[str], rows: list[list[Any]]) -> None:
    try:
        with open(path, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            w.writerows(rows)
    except OSError as exc:
        raise OrigamiHapticsError(f"cannot write {path}: {exc.strerror or exc}") from None


def _emit_rows(args: argparse.Namespace, header: Sequence[str], rows: list[list[Any]], summary: str) -> None:
    """Batch results to --output (with a one-line summary) or as CSV on standard output."""
    if args.output:
        _write_csv(args.output, header, rows)
        print(f"{summary}; wrote {args.output}")
    else:
        w = csv.writer(sys.stdout)
        w.writerow(header)
        w.writerows(rows)


# ---------------------------------------------------------------------------------------------------------- ik / fk


def _cmd_ik(args: argparse.Namespace) -> int:
    model = _load(args)
    if args.input:
        data = _read_csv(args.input, ("x_mm", "y_mm", "z_mm", "theta_deg"))
        poses = np.column_stack([data[:, :3] / _MM, np.radians(data[:, 3])])
        sol = kin.solve_ik(model, poses, limits=not args.no_limits)
        out = []
        for i in range(poses.shape[0]):
            if sol.reachable[i]:
                out.append([f"{v:.9f}" for v in np.degrees(sol.q[i])] + ["1", ""])
            else:
                out.append(["", "", "", "", "0", sol.explain((i,))])
        header = ["q1_deg", "q2_deg", "q3_deg", "q4_deg", "reachable", "reason"]
        _emit_rows(args, header, out, f"{int(sol.reachable.sum())} of {poses.shape[0]} poses reachable")
        return 0 if sol.reachable.all() else 1
    if args.pose is None or len(args.pose) != 4:
        raise OrigamiHapticsError("give a pose X Y Z THETA (mm, mm, mm, degrees) or --input FILE")
    pose = _pose_si(*args.pose)
    q = kin.ik(model, pose, limits=not args.no_limits)
    from origami_haptics.mechanism.fourbar import motor_angles

    psi = motor_angles(model, q)
    data = {"pose_mm_deg": _pose_paper(pose), "q_deg": np.degrees(q).tolist(), "psi_deg": np.degrees(psi).tolist()}
    text = (
        f"pose  x={args.pose[0]:g} mm  y={args.pose[1]:g} mm  z={args.pose[2]:g} mm  θ={args.pose[3]:g}°\n"
        + "leg angles q [deg]:   " + "  ".join(f"{v:10.6f}" for v in np.degrees(q)) + "\n"
        + "motor angles ψ [deg]: " + "  ".join(f"{v:10.6f}" for v in np.degrees(psi))
    )
    _emit(args, data, text)
    return 0


def _cmd_fk(args: argparse.Namespace) -> int:
    model = _load(args)
    if args.input:
        data = _read_csv(args.input, ("q1_deg", "q2_deg", "q3_deg", "q4_deg"))
        q = np.radians(data)
        sols = kin.fk_all_batch(model, q)
        out = []
        for i in range(q.shape[0]):
            try:
                p = kin.fk(model, q[i])
                out.append([f"{v:.9f}" for v in _pose_paper(p)] + [str(int(sols.count[i]))])
            except OrigamiHapticsError:
                out.append(["", "", "", "", str(int(sols.count[i]))])
        header = ["x_mm", "y_mm", "z_mm", "theta_deg", "n_solutions"]
        _emit_rows(args, header, out, f"solved {q.shape[0]} leg-angle vectors")
        return 0
    if args.q is None or len(args.q) != 4:
        raise OrigamiHapticsError("give leg angles Q1 Q2 Q3 Q4 (degrees) or --input FILE")
    q = np.radians(args.q)
    sols = kin.fk_all(model, q)
    device = kin.fk(model, q) if sols.shape[0] else None
    entries = []
    lines = [f"leg angles q = ({', '.join(f'{v:g}' for v in args.q)})°: {sols.shape[0]} real solution(s)"]
    lines.append(f"  {'':2} {'x [mm]':>12} {'y [mm]':>12} {'z [mm]':>12} {'θ [deg]':>12}")
    for s in sols:
        is_dev = device is not None and np.allclose(s, device, atol=1e-12)
        entries.append({"pose_mm_deg": _pose_paper(s), "device_mode": bool(is_dev)})
        mark = "*" if is_dev else " "
        lines.append(f"  {mark:2} " + " ".join(f"{v:12.6f}" for v in _pose_paper(s)))
    lines.append("  * = the device's assembly mode (sign of det A as at the home pose)")
    _emit(args, {"q_deg": list(args.q), "solutions": entries}, "\n".join(lines))
    return 0


def _cmd_jacobian(args: argparse.Namespace) -> int:
    model = _load(args)
    pose = _pose_si(*args.pose)
    q = kin.ik(model, pose, limits=not args.no_limits)
    J = kin.jacobian(model, pose, q)
    sm = kin.singularity_measures(model, pose, q)
    sd = kin.distance_to_singularity(model, pose)
    # Paper units: rows x, y, z in mm per degree of leg angle, row θ in degrees per degree.
    Jp = J * np.array([_MM, _MM, _MM, 180 / math.pi])[:, None] * (math.pi / 180)
    data = {
        "pose_mm_deg": _pose_paper(pose),
        "q_deg": np.degrees(q).tolist(),
        "jacobian_rows_mm_per_deg_and_deg_per_deg": Jp.tolist(),
        "det_A_normalised": float(sm.det_A),
        "det_B_normalised": float(sm.det_B),
        "condition_number": float(sm.condition),
        "distance_to_parallel_singularity_mm": float(sd.distance * _MM),
        "distance_converged": sd.converged,
        "nearest_singular_pose_mm_deg": _pose_paper(sd.pose),
    }
    labels = ("dx [mm/°]", "dy [mm/°]", "dz [mm/°]", "dθ [°/°]")
    lines = ["Jacobian dp/dq (columns: legs 1..4, per degree of leg angle)"]
    lines += [f"  {lab:<10} " + " ".join(f"{v:10.5f}" for v in row) for lab, row in zip(labels, Jp)]
    lines.append(f"det Â (rows / 2l, θ column / (h/2)) = {sm.det_A:.5g}    det B̂ = {sm.det_B:.5g}")
    lines.append(f"condition number of diag(1,1,1,h/2)·J = {sm.condition:.4g}")
    lines.append(
        f"distance to the nearest parallel singularity = {sd.distance * _MM:.4g} mm"
        + (f" (at {', '.join(f'{v:.3f}' for v in _pose_paper(sd.pose))})" if sd.converged else " (first-order estimate)")
    )
    _emit(args, data, "\n".join(lines))
    return 0


def _cmd_forces(args: argparse.Namespace) -> int:
    from origami_haptics.paper.reproduce import force_table

    model = _load(args)
    pose = _pose_si(*args.pose) if args.pose else np.array(model.limits.neutral_pose)
    cap = force_capability(model, pose)
    names = list(cap.limit_names)
    data: dict[str, Any] = {"pose_mm_deg": _pose_paper(pose), "limits": {}}
    head = f"{'limit':<30}" + "".join(f"{'F' + d + ' [N]':>10}" for d in DIRECTIONS) + f"{'Mz+ [N·mm]':>12}{'Mz- [N·mm]':>12}{'any dir [N]':>12}{'peak [N]':>10}"
    where = "" if args.pose else " (the model's neutral pose)"
    lines = [f"force capability at pose ({', '.join(f'{v:g}' for v in _pose_paper(pose))}) (mm, deg){where}", head]
    for k, n in enumerate(names):
        r = cap.row(n)
        data["limits"][n] = {
            **{f"F{d}_N": r[f"F{d}"] for d in DIRECTIONS},
            "Mz+_Nmm": r["Mz+"] * 1e3,
            "Mz-_Nmm": r["Mz-"] * 1e3,
            "isotropic_N": r["isotropic"],
            "peak_N": r["peak"],
            "leg_torque_limit_mNm": (cap.leg_torque_limit[k] * 1e3).tolist(),
        }
        lines.append(
            f"{n:<30}" + "".join(f"{r['F' + d]:10.3f}" for d in DIRECTIONS)
            + f"{r['Mz+'] * 1e3:12.3f}{r['Mz-'] * 1e3:12.3f}{r['isotropic']:12.3f}{r['peak']:10.3f}"
        )
    lines.append("combined = the tightest continuous limit per leg (amplifier, motor current, gearhead continuous)")
    table = force_table(model, pose)
    data["paper_table_II"] = table
    lines += ["", "paper Table II (measured, ATI Nano-17) next to the model (combined limits):",
              f"  {'direction':<10}{'model':>10}{'paper':>16}{'diff':>10}"]
    for k, v in table.items():
        lines.append(f"  {k:<10}{v['model']:>10.3f}{v['paper_mean']:>9.2f} ± {v['paper_std']:<4.2f}{v['difference']:>+10.3f} {v['unit']}")
    _emit(args, data, "\n".join(lines))
    return 0


def _cmd_workspace(args: argparse.Namespace) -> int:
    from origami_haptics.workspace import analysis as ws

    model = _load(args)
    D = math.pi / 180
    bounds = {}
    for a in ("x", "y", "z"):
        v = getattr(args, a)
        if v is not None:
            bounds[a] = (v[0] / _MM, v[1] / _MM)
    if args.theta is not None:
        bounds["theta"] = (args.theta[0] * D, args.theta[1] * D)
    try:
        grid = ws.GridSpec.from_steps(args.step, args.theta_step, **bounds)
        cons = ws.Constraints(
            leg_limits=not args.no_leg_limits,
            leg_angle_range=tuple(v * D for v in args.leg_range) if args.leg_range else None,
            fourbar=not args.no_fourbar,
            motor_angle_window=tuple(v * D for v in args.motor_window) if args.motor_window else None,
            max_condition=args.max_condition,
            theta_limits=None if args.no_theta_limits else tuple(v * D for v in args.theta_limits),
            min_force=args.min_force,
            min_torque=None if args.min_torque is None else args.min_torque / _MM,
            force_limit=args.force_limit,
        )
        if args.rotation == "range":
            rot = ws.RotationRequirement(mode="range", low=args.rotation_range[0] * D, high=args.rotation_range[1] * D)
        else:
            rot = ws.RotationRequirement(mode="total", total=args.total_rotation * D)
    except ValueError as exc:
        raise OrigamiHapticsError(str(exc)) from None
    from tqdm import tqdm

    with tqdm(total=grid.size, unit="pose", unit_scale=True, desc="workspace", file=sys.stderr,
              disable=args.quiet) as bar:
        try:
            result = ws.analyse_workspace(model, grid, cons, rot, progress=bar.update)
        except ValueError as exc:
            raise OrigamiHapticsError(str(exc)) from None
    summary = result.summary()
    summary["paper_comparison"] = ws.paper_comparison(result)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "workspace.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    figures = []
    if not args.no_plots:
        from origami_haptics.workspace.plots import save_figures

        figures = save_figures(result, out, None if args.slice_z is None else args.slice_z / _MM, args.slice_theta * D)
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    c = summary["counts"]
    lines = [
        f"workspace of '{model.name}': {c['poses']:,} poses on a {args.step:g} mm / {args.theta_step:g}° grid",
        f"constraints: {summary['constraints']}",
        f"passing: {c['passing']:,}; rejected by " + ", ".join(f"{k} {v:,}" for k, v in c["rejected_by"].items()),
        "",
        f"{'quantity':<62}{'model':>10}{'paper':>10}{'diff':>10}",
    ]
    for r in summary["paper_comparison"]:
        lines.append(f"{r['quantity']:<62}{r['model']:>10.2f}{r['paper']:>10.2f}{r['difference']:>+10.2f} {r['unit']}"
                     + (f"  ({r['note']})" if r["note"] else ""))
    if summary["cube"]:
        lines.append(f"largest cube: {summary['cube']['dims_mm'][0]:.2f} mm side, centre "
                     f"({', '.join(f'{v:.1f}' for v in summary['cube']['centre_mm'])}) mm")
    lines += [f"note: {n}" for n in summary["notes"]]
    lines.append(f"wrote {out / 'workspace.json'}" + "".join(f", {p}" for p in figures))
    print("\n".join(lines))
    return 0


def _cmd_bandwidth(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from origami_haptics.experiments.bandwidth import PAPER_BANDWIDTH, BandwidthProtocol, run_bandwidth

    model = _load(args)
    D = math.pi / 180
    dofs = tuple("xyz".index(d) if d in "xyz" else 3 for d in args.dof)
    try:
        proto = BandwidthProtocol(
            frequencies=tuple(args.frequencies) if args.frequencies else BandwidthProtocol().frequencies,
            amplitudes=(args.amplitude / _MM,) * 3 + (args.theta_amplitude * D,),
            dofs=dofs,
            sweeps=args.sweeps,
            tracker_rate=args.tracker_rate,
            tracker_noise=(args.noise[0] / _MM, args.noise[1] * D),
        )
        total = len(proto.dofs) * proto.sweeps * len(proto.frequencies)
        with tqdm(total=total, unit="run", desc="bandwidth", file=sys.stderr, disable=args.quiet) as bar:
            res = run_bandwidth(model, proto, progress=bar.update)
    except ValueError as exc:
        raise OrigamiHapticsError(str(exc)) from None
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    data = {**res.to_dict(), "paper": PAPER_BANDWIDTH}
    (out / "bandwidth.json").write_text(json.dumps(data, indent=2), encoding="utf-8")
    fig = res.plot()
    fig.savefig(out / "bode.png", dpi=110)
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    lines = [f"bandwidth of '{model.name}' (simulated, PID at {model.controller.rate:g} Hz, {proto.sweeps} sweeps)",
             f"{'DoF':<6}{'-3 dB cut-off':>16}   (paper: overall {PAPER_BANDWIDTH['overall_cutoff_hz']:g} Hz, limited by z)"]
    for name, cut in zip(("x", "y", "z", "theta"), res.cutoff_hz):
        text = "not measured" if math.isnan(cut) else (f"> {res.frequencies[-1]:g} Hz" if math.isinf(cut) else f"{cut:.2f} Hz")
        lines.append(f"{name:<6}{text:>16}")
    oc = res.overall_cutoff_hz
    lines.append(f"overall: {oc:.2f} Hz ({res.limiting_dof})" if math.isfinite(oc) else f"overall: > {res.frequencies[-1]:g} Hz")
    lines += [f"note: {n}" for n in res.notes]
    lines.append(f"wrote {out / 'bandwidth.json'}, {out / 'bode.png'}")
    print("\n".join(lines))
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from origami_haptics.experiments.demo_plots import save_demo_figures
    from origami_haptics.experiments.demos import run_pick_demo, run_surface_demo, write_log

    model = _load(args)
    if args.tracker:
        if args.which != "surface":
            raise OrigamiHapticsError("--tracker drives the surface demo (the pick demo needs two fingers)")
        from origami_haptics.experiments.demos import load_finger_trajectory

        try:
            traj = load_finger_trajectory(args.tracker, model.controller.rate, allow_gaps=args.allow_gaps)
        except ValueError as exc:
            raise OrigamiHapticsError(str(exc)) from None
        res = run_surface_demo(model, feedforward=args.feedforward, trajectory=traj)
    else:
        run = {"surface": run_surface_demo, "pick": run_pick_demo}[args.which]
        res = run(model, feedforward=args.feedforward)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    figs = save_demo_figures(res, out)
    log = write_log(res, out / f"demo_{res.name}.csv")
    peak = np.max(np.abs(res.desired), axis=0)
    ach = np.max(np.abs(res.achieved), axis=0)
    data = {
        "demo": res.name,
        "peak_desired": {"Fx_N": peak[0], "Fy_N": peak[1], "Fz_N": peak[2], "Mz_Nmm": peak[3] * 1e3},
        "peak_achieved": {"Fx_N": ach[0], "Fy_N": ach[1], "Fz_N": ach[2], "Mz_Nmm": ach[3] * 1e3},
        "render_us_per_tick": res.render_seconds / res.t.size * 1e6,
        "phases": [{"start_s": a, "end_s": b, "label": lab} for a, b, lab in res.phases],
        "files": [str(p) for p in (*figs, log)],
    }
    (out / f"demo_{res.name}.json").write_text(json.dumps(data, indent=2), encoding="utf-8")
    text = [f"demo '{res.name}': {res.t[-1]:.1f} s at {model.controller.rate:g} Hz through rendering, control and the simulated device",
            "peak |desired| / |achieved|: " + ", ".join(f"{k} {peak[i] * (1e3 if i == 3 else 1):.2f}/{ach[i] * (1e3 if i == 3 else 1):.2f}"
                                                     for i, k in enumerate(("Fx N", "Fy N", "Fz N", "Mz N·mm"))),
            f"rendering: {data['render_us_per_tick']:.0f} µs per tick",
            "wrote " + ", ".join(data["files"])]
    _emit(args, data, "\n".join(text))
    return 0


def _cmd_force_table(args: argparse.Namespace) -> int:
    from origami_haptics.experiments.characterisation import force_table, read_force_log
    from origami_haptics.paper.reproduce import PAPER_FORCES
    from origami_haptics.paper.reproduce import force_table as model_table

    model = _load(args)
    try:
        table = force_table(read_force_log(args.log), threshold=args.threshold, torque_threshold=args.torque_threshold / _MM,
                            min_repetitions=args.min_repetitions)
    except ValueError as exc:
        raise OrigamiHapticsError(str(exc)) from None
    predicted = model_table(model, np.array(model.limits.neutral_pose))
    data = {}
    lines = [f"Table II from {args.log} (mean ± std of the repetitions' maxima) next to the paper and the model:",
             f"  {'direction':<9}{'measured':>18}{'n':>4}{'paper':>16}{'model':>10}"]
    for k, (pm, ps, unit) in PAPER_FORCES.items():
        scale = 1e3 if k.startswith("theta") else 1.0
        m, s, n = table.mean[k] * scale, table.std[k] * scale, len(table.maxima[k])
        data[k] = {"mean": m, "std": s, "n": n, "unit": unit, "paper_mean": pm, "paper_std": ps,
                   "model": predicted[k]["model"]}
        lines.append(f"  {k:<9}{m:>10.3f} ± {s:<5.3f}{n:>4}{pm:>9.2f} ± {ps:<4.2f}{predicted[k]['model']:>10.3f} {unit}")
    _emit(args, data, "\n".join(lines))
    return 0


def _open_backend(args: argparse.Namespace, model: DeviceModel, cal, **sim_kw):  # noqa: ANN001, ANN202
    """The backend --backend names, with the calibration's wiring for the 826."""
    from origami_haptics.device.device import make_backend

    if args.backend == "s826":
        return make_backend("s826", model, calibration=cal, board=args.board, library=args.s826_lib)
    return make_backend("sim", model, **sim_kw)


def _calibration(args: argparse.Namespace, model: DeviceModel):  # noqa: ANN202
    from origami_haptics.device.calibration import CalibrationError, load_calibration

    if not args.calibration:
        if args.backend == "s826":
            raise OrigamiHapticsError("--backend s826 needs --calibration FILE (make one with ohd calibrate)")
        return None
    try:
        return load_calibration(args.calibration, model=model, device_id=args.device_id)
    except CalibrationError as exc:
        raise OrigamiHapticsError(str(exc)) from None


def _confirm(args: argparse.Namespace, what: str) -> None:
    """On real hardware, wait for the operator (skipped with --yes and on the simulated device)."""
    if args.backend == "sim" or args.yes:
        return
    try:
        input(f"{what} — then press Enter (Ctrl-C aborts) ")
    except EOFError:
        raise OrigamiHapticsError(f"no operator to confirm: {what!r} (pass --yes to skip the prompts)") from None


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from origami_haptics.device.calibration import Calibration, HomingError, load_calibration, save_calibration
    from origami_haptics.device.device import Device

    model = _load(args)
    if not args.device_id:
        raise OrigamiHapticsError("ohd calibrate needs --device-id ID (the label of the physical device)")
    pose = tuple(float(v) * s for v, s in zip(args.fixture_pose, (1e-3, 1e-3, 1e-3, math.pi / 180))) \
        if args.fixture_pose else tuple(model.limits.home_pose)
    cal = Calibration.for_model(model, args.device_id, fixture_pose=pose, notes=args.notes or "")
    dev = Device(model, _open_backend(args, model, cal), calibration=cal)
    with dev:
        _confirm(args, "Seat the tactor in the homing fixture and let go of the device")
        try:
            dev.home(settle=args.settle)
        except HomingError as exc:
            raise OrigamiHapticsError(str(exc)) from None
        identity = getattr(dev.backend, "identity", args.backend)
    cal = dataclasses.replace(cal, notes=(cal.notes + "; " if cal.notes else "") + f"homed on {identity}")
    path = save_calibration(cal, args.out)
    load_calibration(path, model=model, device_id=args.device_id)  # what a later run will check
    _emit(args, {"calibration": str(path), "device_id": cal.device_id, "model_fingerprint": cal.model_fingerprint,
                 "fixture_pose": cal.fixture_pose},
          f"homing at the fixture pose checked (device at rest); wrote {path} for device {cal.device_id!r}")
    return 0


def _finger_input(args: argparse.Namespace):  # noqa: ANN202
    """--tracker: 'trakstar' (live) or a recorded CSV (replayed), wrapped in the dropout policy."""
    from origami_haptics.device.trackers import FingerInput, ReplayTracker, TrakStarTracker

    if args.tracker == "trakstar":
        tracker = TrakStarTracker(sensor=args.sensor, library=args.trakstar_lib)
    else:
        try:
            tracker = ReplayTracker(args.tracker)
        except ValueError as exc:
            raise OrigamiHapticsError(str(exc)) from None
    return FingerInput(tracker, hold=args.hold, fade=args.fade)


def _cmd_run(args: argparse.Namespace) -> int:
    from origami_haptics.device.calibration import HomingError
    from origami_haptics.device.device import Device
    from origami_haptics.device.runlog import LogError, RunLogger
    from origami_haptics.device.loop import RealTimeLoop

    model = _load(args)
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise OrigamiHapticsError(f"--duration must be a finite number > 0 s, got {args.duration}")
    cal = _calibration(args, model)
    neutral = np.array(model.limits.neutral_pose)

    def hold(d, t):  # noqa: ANN001, ANN202 - without a scene: hold the neutral pose
        d.command_pose(neutral)

    tick, finger = hold, None
    if args.scene:
        if not args.tracker:
            raise OrigamiHapticsError("--scene needs a finger: give --tracker FILE (t, x, y, z, qw, qx, qy, qz) "
                                      "or --tracker trakstar")
        from origami_haptics.haptics.bodies import load_world
        from origami_haptics.haptics.frames import FingerFrames, load_frames

        try:
            world = load_world(args.scene)  # grounded objects and dynamic bodies
        except ValueError as exc:
            raise OrigamiHapticsError(str(exc)) from None
        finger = _finger_input(args)
        try:
            frames = load_frames(args.frames) if args.frames else FingerFrames()
        except ValueError as exc:
            raise OrigamiHapticsError(str(exc)) from None
        dt = 1.0 / (args.rate or model.controller.rate)

        def render(d, t):  # noqa: ANN001, ANN202 - rendering at the loop rate, the finger from the tracker
            gain = finger.update(t)
            if finger.position is None:  # no valid sample yet: no force
                d.command_wrench(np.zeros(4))
                return
            p_w, R_w = frames.fingertip_in_world(finger.position, finger.rotation)  # tracker → world
            if not world.fingers:
                try:
                    world.add_finger(p_w, rate=1.0 / dt)
                except ValueError as exc:  # the finger starts inside an object
                    raise OrigamiHapticsError(f"{args.tracker}: {exc}") from None
            o = world.tick([p_w], [R_w], dt=dt)[0]  # render, step the bodies
            w = frames.wrench_to_device(o[0:3], o[3] * o[4:7], R_w, validate=False)
            d.command_wrench(gain * w)  # the dropout policy's fade

        tick = render

    out = Path(args.out)
    try:
        logger = RunLogger(out / "log", RealTimeLoop.LOG_COLUMNS)
    except LogError as exc:
        raise OrigamiHapticsError(str(exc)) from None
    backend = _open_backend(args, model, cal, fingerpad_rest=neutral if args.scene else None)
    dev = Device(model, backend, calibration=cal, soft_start=args.soft_start)
    try:
        with dev:
            _confirm(args, "Seat the tactor in the homing fixture and let go of the device")
            try:
                dev.home()
            except HomingError as exc:
                raise OrigamiHapticsError(str(exc)) from None
            _confirm(args, "Remove the fixture and put the finger in the device")
            if finger is not None:
                finger.tracker.open()
            dev.enable()
            tick(dev, 0.0)  # warm up every code path once (first calls compile) before the clock starts
            dev.step()
            loop = RealTimeLoop(dev, tick, logger=logger, rate=args.rate)
            loop.supervisor.max_missed = args.max_missed
            import signal

            # `ohd stop DIR` (or `kill PID`) from another terminal is an emergency stop too (Ctrl-C already is)
            old = signal.signal(signal.SIGTERM, lambda *_: loop.stop("terminated (SIGTERM: ohd stop or kill)"))
            pid_file = out / "run.pid"
            pid_file.write_text(f"{os.getpid()}\n")
            try:
                stats = loop.run(args.duration)
            finally:
                signal.signal(signal.SIGTERM, old)
                pid_file.unlink(missing_ok=True)
    finally:
        logger.close()
        if finger is not None:
            finger.tracker.close()
    data = {"backend": args.backend, "identity": getattr(backend, "identity", args.backend),
            "ticks": stats.ticks, "rate_hz": stats.rate, "overruns": stats.overruns,
            "jitter_p50_us": stats.jitter_p50 * 1e6, "jitter_p99_us": stats.jitter_p99 * 1e6,
            "jitter_max_us": stats.jitter_max * 1e6, "max_compute_us": stats.max_compute * 1e6,
            "stop_reason": stats.stop_reason, "log": str(out / "log"), "dropped_log_records": logger.dropped,
            "tracker_dropouts": finger.dropouts if finger is not None else 0}
    text = (f"ran {stats.ticks} ticks in {stats.duration:.2f} s on {data['identity']}: {stats.rate:.1f} Hz, "
            f"{stats.overruns} overruns, jitter p50 {data['jitter_p50_us']:.0f} µs / p99 {data['jitter_p99_us']:.0f} µs / "
            f"max {data['jitter_max_us']:.0f} µs; tracker dropouts {data['tracker_dropouts']}; "
            f"stopped: {stats.stop_reason}\nlog: {out / 'log'} (open with pandas.read_parquet; plot with ohd replay)")
    _emit(args, data, text)
    return 0 if stats.stop_reason == "duration reached" else 1


def _cmd_stop(args: argparse.Namespace) -> int:
    import signal

    pid_file = Path(args.out) / "run.pid"
    try:
        pid = int(pid_file.read_text().strip())
    except (OSError, ValueError):
        raise OrigamiHapticsError(f"no running ohd run writes into {args.out} (no readable {pid_file})") from None
    try:
        os.kill(pid, signal.SIGTERM)
    except ProcessLookupError:
        pid_file.unlink(missing_ok=True)
        raise OrigamiHapticsError(f"the run with process id {pid} is no longer running (stale {pid_file} removed)") from None
    print(f"emergency stop sent to ohd run (process {pid}); it ends at its next tick with zero current")
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    from origami_haptics.device.runlog import LogError, read_log

    try:
        table = read_log(args.log)
    except LogError as exc:
        raise OrigamiHapticsError(str(exc)) from None
    from origami_haptics.experiments.plots import plot_run_log

    cols = {c: table.column(c).to_numpy() for c in table.column_names}
    if "t_s" not in cols:
        raise OrigamiHapticsError(f"{args.log}: not a run log (no t_s column); columns are {table.column_names}")
    t = cols["t_s"]
    fig = plot_run_log(cols)
    png = Path(args.output) if args.output else Path(args.log).with_suffix(".png")
    fig.savefig(png, dpi=110)
    print(f"{table.num_rows} records over {t[-1] - t[0]:.2f} s; wrote {png}")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from origami_haptics.paper import reproduce as report

    model = _load(args)
    from tqdm import tqdm

    from origami_haptics.workspace import analysis as ws

    from origami_haptics.experiments.bandwidth import BandwidthProtocol

    grid = ws.GridSpec.from_steps(2.0, 5.0) if args.quick else ws.GridSpec()
    proto = report.quick_bandwidth_protocol() if args.quick else BandwidthProtocol()
    runs = len(proto.dofs) * proto.sweeps * len(proto.frequencies)
    out = Path(args.out)
    with tqdm(total=grid.size, unit="pose", unit_scale=True, desc="workspace", file=sys.stderr, position=0) as bar, \
            tqdm(total=runs, unit="run", desc="bandwidth", file=sys.stderr, position=1) as bar2:
        rep = report.reproduce(model, quick=args.quick, out_dir=out, progress=bar.update,
                               bandwidth_progress=bar2.update)
    try:
        paths = report.save(rep, Path(args.out))
    except OSError as exc:
        raise OrigamiHapticsError(f"cannot write the report to {args.out}: {exc.strerror or exc}") from None
    print(report.write_text_report(rep))
    print("\nwrote " + ", ".join(str(p) for p in paths))
    return 0


# ---------------------------------------------------------------------------------------------------------- parser


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ohd",
        description="origami-haptics: model, kinematics, statics, workspace, simulated device and control, rendering "
        "and the paper's experiments for the 4-DoF origami fingertip haptic device. Units on the command line: mm, "
        "degrees, N, N·mm. Start with 'ohd reproduce'.",
    )
    from origami_haptics import __version__

    p.add_argument("--version", action="version", version=f"origami-haptics {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def common(sp: argparse.ArgumentParser, json_opt: bool = True) -> None:
        sp.add_argument("--model", metavar="FILE", help="device model TOML (default: the paper's device)")
        if json_opt:
            sp.add_argument("--json", action="store_true", help="machine-readable output")

    pm = sub.add_parser("model", help="show or save the device model")
    msub = pm.add_subparsers(dest="model_command", required=True, metavar="ACTION")
    ps = msub.add_parser("show", help="print every model value with its unit and source")
    common(ps)
    ps.set_defaults(func=_cmd_model_show)
    pv = msub.add_parser("save", help="write the complete model as TOML (edit it to re-dimension the device)")
    pv.add_argument("file", help="output TOML file")
    common(pv, json_opt=False)
    pv.set_defaults(func=_cmd_model_save)

    pi = sub.add_parser("ik", help="inverse kinematics: pose (mm, deg) -> leg and motor angles (deg)")
    pi.add_argument("pose", nargs="*", type=float, metavar="X Y Z THETA", help="pose in mm, mm, mm, degrees")
    pi.add_argument("--input", metavar="CSV", help="poses, one per row: x_mm, y_mm, z_mm, theta_deg (header optional)")
    pi.add_argument("--output", metavar="CSV", help="write leg angles here (with --input)")
    pi.add_argument("--no-limits", action="store_true", help="ignore the leg-angle limits (geometric reach only)")
    common(pi)
    pi.set_defaults(func=_cmd_ik)

    pf = sub.add_parser("fk", help="forward kinematics: leg angles (deg) -> every pose, the device's mode marked")
    pf.add_argument("q", nargs="*", type=float, metavar="Q1 Q2 Q3 Q4", help="leg angles in degrees")
    pf.add_argument("--input", metavar="CSV", help="leg angles, one vector per row (degrees, header optional)")
    pf.add_argument("--output", metavar="CSV", help="write the device-mode pose of each row here (with --input)")
    common(pf)
    pf.set_defaults(func=_cmd_fk)

    pj = sub.add_parser("jacobian", help="Jacobian dp/dq and singularity measures at a pose")
    pj.add_argument("pose", nargs=4, type=float, metavar=("X", "Y", "Z", "THETA"), help="pose in mm, mm, mm, degrees")
    pj.add_argument("--no-limits", action="store_true", help="ignore the leg-angle limits")
    common(pj)
    pj.set_defaults(func=_cmd_jacobian)

    pc = sub.add_parser("forces", help="force and torque capability at a pose, per actuator limit")
    pc.add_argument("pose", nargs="*", type=float, metavar="X Y Z THETA", help="pose in mm, mm, mm, degrees (default: the neutral pose)")
    common(pc)
    pc.set_defaults(func=_cmd_forces)

    pw = sub.add_parser(
        "workspace",
        help="workspace analysis (the paper's Fig. 5): extents, constant-orientation box and cube, force maps",
        description="Sample the pose space on a grid, test every pose against the constraints you choose, and "
        "report extents, the constant-orientation workspace with its largest box and cube, and force maps, next "
        "to the paper's figures. Writes workspace.json and PNG figures into --out. Defaults: the setting closest "
        "to the paper (leg limits 27..87°, four-bar, θ within ±30°, 60° total rotation).",
    )
    pw.add_argument("--step", type=float, default=1.0, metavar="MM", help="position step (default 1 mm)")
    pw.add_argument("--theta-step", type=float, default=2.5, metavar="DEG", help="rotation step (default 2.5°)")
    for a, d in (("x", "-20 20"), ("y", "-20 20"), ("z", "-40 -4")):
        pw.add_argument(f"--{a}", type=float, nargs=2, metavar=("LO", "HI"), help=f"{a} range in mm (default {d})")
    pw.add_argument("--theta", type=float, nargs=2, metavar=("LO", "HI"), help="θ range in degrees (default -45 45)")
    pw.add_argument("--no-leg-limits", action="store_true", help="ignore leg-angle limits")
    pw.add_argument("--leg-range", type=float, nargs=2, metavar=("LO", "HI"), help="leg-angle range in degrees instead of the model's")
    pw.add_argument("--no-fourbar", action="store_true", help="do not require the four-bar to close")
    pw.add_argument("--motor-window", type=float, nargs=2, metavar=("LO", "HI"), help="allowed motor angles ψ in degrees")
    pw.add_argument("--max-condition", type=float, metavar="C", help="reject poses with condition number above C")
    pw.add_argument("--theta-limits", type=float, nargs=2, default=(-30.0, 30.0), metavar=("LO", "HI"),
                    help="rotation range of the travelling plate in degrees (default -30 30)")
    pw.add_argument("--no-theta-limits", action="store_true", help="no rotation range constraint")
    pw.add_argument("--min-force", type=float, metavar="N", help="require this force in every direction [N]")
    pw.add_argument("--min-torque", type=float, metavar="NMM", help="require this torque about z both ways [N·mm]")
    pw.add_argument("--force-limit", default="combined", help="actuator limit for forces (default: combined)")
    pw.add_argument("--rotation", choices=("total", "range"), default="total",
                    help="constant-orientation requirement: a total rotation (default) or a full θ range")
    pw.add_argument("--total-rotation", type=float, default=60.0, metavar="DEG", help="total rotation (default 60°)")
    pw.add_argument("--rotation-range", type=float, nargs=2, default=(-30.0, 30.0), metavar=("LO", "HI"),
                    help="θ range for --rotation range (default -30 30)")
    pw.add_argument("--slice-z", type=float, metavar="MM", help="z of the slice and force-map figures (default: neutral)")
    pw.add_argument("--slice-theta", type=float, default=0.0, metavar="DEG", help="θ of the slice figures (default 0)")
    pw.add_argument("--out", default="ohd-out/workspace", metavar="DIR", help="output folder")
    pw.add_argument("--no-plots", action="store_true", help="skip the figures")
    pw.add_argument("--quiet", action="store_true", help="no progress bar")
    common(pw)
    pw.set_defaults(func=_cmd_workspace)

    pb = sub.add_parser(
        "bandwidth",
        help="the paper's bandwidth experiment (Fig. 4) on the simulated device: Bode plots, -3 dB cut-offs",
        description="Sinusoids of 2 mm (x, y, z) and 14° (θ) about the neutral pose at 0.1, 0.25, 0.5 and 1..15 Hz, "
        "three sweeps, on the simulated device with the PID at the model's loop rate; gain and phase by sine fits. "
        "Writes bandwidth.json and bode.png into --out.",
    )
    pb.add_argument("--dof", nargs="+", choices=("x", "y", "z", "theta"), default=["x", "y", "z", "theta"])
    pb.add_argument("--frequencies", type=float, nargs="+", metavar="HZ", help="frequencies (default: the paper's 18)")
    pb.add_argument("--amplitude", type=float, default=2.0, metavar="MM", help="x, y, z amplitude (default 2 mm)")
    pb.add_argument("--theta-amplitude", type=float, default=14.0, metavar="DEG", help="θ amplitude (default 14°)")
    pb.add_argument("--sweeps", type=int, default=3, help="sweeps averaged (default 3)")
    pb.add_argument("--tracker-rate", type=float, metavar="HZ", help="tracker sample rate (default: every tick)")
    pb.add_argument("--noise", type=float, nargs=2, default=(0.02, 0.1), metavar=("MM", "DEG"),
                    help="tracker noise, standard deviation (default 0.02 mm, 0.1°)")
    pb.add_argument("--out", default="ohd-out/bandwidth", metavar="DIR", help="output folder")
    pb.add_argument("--quiet", action="store_true", help="no progress bar")
    common(pb)
    pb.set_defaults(func=_cmd_bandwidth)

    pd = sub.add_parser("demo", help="the paper's VR demos (Figs. 6 and 7) through the whole stack on the simulated device")
    pd.add_argument("which", choices=("surface", "pick"), help="surface: touch, shear, twist; pick: pick up and release a block")
    pd.add_argument("--feedforward", action="store_true", help="add Jᵀ feed-forward currents to the position control")
    pd.add_argument("--tracker", metavar="CSV", help="recorded fingertip: t, x, y, z [m], qw, qx, qy, qz (surface demo)")
    pd.add_argument("--allow-gaps", action="store_true", help="bridge tracker gaps longer than 50 ms by interpolation")
    pd.add_argument("--out", default="ohd-out/demos", metavar="DIR", help="output folder")
    common(pd)
    pd.set_defaults(func=_cmd_demo)

    pt = sub.add_parser("force-table", help="the paper's Table II from a force/torque sensor log (CSV: time, Fx..Tz)")
    pt.add_argument("log", help="CSV with time, Fx, Fy, Fz [N], Tx, Ty, Tz [N·m] (ATI export names)")
    pt.add_argument("--threshold", type=float, default=0.3, metavar="N", help="force that starts a repetition")
    pt.add_argument("--torque-threshold", type=float, default=1.5, metavar="NMM", help="torque that starts one")
    pt.add_argument("--min-repetitions", type=int, default=2, help="fewer per direction is an error (default 2)")
    common(pt)
    pt.set_defaults(func=_cmd_force_table)

    def hardware_opts(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--backend", choices=("sim", "s826"), default="sim",
                        help="sim: the simulated device (default); s826: the real device on a Sensoray 826 board")
        sp.add_argument("--board", type=int, default=0, help="826 board number (its ID switches; default 0)")
        sp.add_argument("--s826-lib", metavar="PATH", help="the 826 library (default $OHD_S826_LIB, then lib826_64.so)")
        sp.add_argument("--device-id", metavar="ID", help="the physical device's label; must match the calibration")
        sp.add_argument("--yes", action="store_true", help="do not wait for the operator at the fixture steps")

    pc = sub.add_parser("calibrate", help="home the device in its fixture and write a calibration file",
                        description="Seat the tactor in the homing fixture (it holds the fixture pose, by default "
                                    "the model's home pose); the encoders are read with zero current and must not "
                                    "move; the calibration file records the device's identity, the model's "
                                    "fingerprint, the fixture pose, and (for editing) wiring signs and DAC trims.")
    hardware_opts(pc)
    pc.add_argument("--out", default="calibration.toml", metavar="FILE", help="calibration file to write")
    pc.add_argument("--fixture-pose", type=float, nargs=4, metavar=("X", "Y", "Z", "THETA"),
                    help="the fixture's pose in mm and degrees (default: the model's home pose)")
    pc.add_argument("--settle", type=float, default=0.2, metavar="S", help="seconds the device must stay still")
    pc.add_argument("--notes", help="free text kept in the file")
    common(pc)
    pc.set_defaults(func=_cmd_calibrate)

    pn = sub.add_parser("run", help="run the real-time loop on a backend (a scene rendered for a tracked finger), with a log",
                        description="Open the backend, home in the fixture, enable with a soft start, and run the "
                                    "loop at the model's rate under the safety supervisor; the log is Parquet.")
    hardware_opts(pn)
    pn.add_argument("--calibration", metavar="FILE", help="calibration file (required with --backend s826)")
    pn.add_argument("--duration", type=float, default=5.0, metavar="S", help="seconds (default 5)")
    pn.add_argument("--rate", type=float, metavar="HZ", help="loop rate (default: the model's, 1900 Hz)")
    pn.add_argument("--max-missed", type=int, default=20, metavar="N",
                    help="stop safely after N deadlines missed in a row (default 20)")
    pn.add_argument("--soft-start", type=float, default=0.5, metavar="S", help="seconds over which forces ramp in")
    pn.add_argument("--scene", metavar="FILE", help="scene (TOML/JSON) to render; needs --tracker")
    pn.add_argument("--tracker", metavar="CSV|trakstar",
                    help="the finger: a recorded CSV (t, x, y, z [m], qw, qx, qy, qz) replayed, or 'trakstar'")
    pn.add_argument("--frames", metavar="TOML", help="frames calibration: world_from_tracker, sensor_from_fingertip, "
                    "fingertip_from_device (rotation, translation); default identity")
    pn.add_argument("--sensor", type=int, default=0, help="trakSTAR sensor port (default 0)")
    pn.add_argument("--trakstar-lib", metavar="PATH", help="the ATC3DG library (default $OHD_ATC3DG_LIB)")
    pn.add_argument("--hold", type=float, default=0.05, metavar="S",
                    help="tracker dropout: hold the last pose this long, then fade the force out (default 0.05)")
    pn.add_argument("--fade", type=float, default=0.1, metavar="S", help="force fade-out/in time on dropouts")
    pn.add_argument("--out", default="ohd-out/run", metavar="DIR", help="output folder (the log goes in DIR/log)")
    common(pn)
    pn.set_defaults(func=_cmd_run)

    ps_ = sub.add_parser("stop", help="emergency stop of an ohd run from another terminal (zero current)")
    ps_.add_argument("--out", default="ohd-out/run", metavar="DIR", help="the run's output folder (default ohd-out/run)")
    ps_.set_defaults(func=_cmd_stop)

    pl = sub.add_parser("replay", help="plot a run log (pose and currents against time)")
    pl.add_argument("log", help="log folder written by ohd run")
    pl.add_argument("--output", metavar="PNG", help="figure file (default: LOG.png)")
    pl.set_defaults(func=_cmd_replay)

    pr = sub.add_parser(
        "reproduce",
        help="regenerate the paper's results from the model, next to the paper's numbers",
        description="Regenerate the paper's results from the model (simulated device), each number next to the "
        "paper's. Writes results.json and report.txt into --out. Sections not yet implemented are listed, "
        "never filled with placeholder numbers.",
    )
    pr.add_argument("--out", default="ohd-out", metavar="DIR", help="output folder (default: ohd-out)")
    pr.add_argument("--quick", action="store_true", help="coarser grids (for a fast check; used by the tests)")
    common(pr, json_opt=False)
    pr.set_defaults(func=_cmd_reproduce)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ohd``; returns the exit status (0 ok, 1 error in the request, 2 usage error)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "pose", None) and len(args.pose) not in (0, 4):
        parser.error(f"a pose is 4 numbers X Y Z THETA (mm, mm, mm, degrees), got {len(args.pose)}")
    try:
        return int(args.func(args) or 0)
    except (OrigamiHapticsError, ValueError) as exc:
        # the library's ValueErrors name the bad value and its limit: a message, not a traceback (set OHD_DEBUG=1
        # to see where it came from)
        if os.environ.get("OHD_DEBUG"):
            raise
        print(f"ohd: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
