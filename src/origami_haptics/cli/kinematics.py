"""``ohd ik``, ``ohd fk``, ``ohd jacobian`` and ``ohd forces``.

Heavy modules are imported inside the handlers, so that building the parser (``ohd --help``) stays fast."""

from __future__ import annotations

import argparse
import math
from typing import Any

from origami_haptics.cli._common import BATCH_RULE, PoseArgs, check_out_file, common, emit_batch, number, read_batch
from origami_haptics.cli._common import _MM, _emit, _load, _pose_paper, _pose_si, metre_hint, pose_problem
from origami_haptics.cli._units import angles_problem, metres_hint
from origami_haptics.errors import OrigamiHapticsError

__all__ = ["register"]



_POSE_COLUMNS = (("x_mm", "x"), ("y_mm", "y"), ("z_mm", "z"), ("theta_deg", "theta"))
_Q_COLUMNS = (("q1_deg", "q1"), ("q2_deg", "q2"), ("q3_deg", "q3"), ("q4_deg", "q4"))


def _outside_limits(model: Any, q_deg: Any) -> str:
    """Which legs of ``q_deg`` (degrees, shape (4,)) lie outside the model's leg-angle limits ("" if none)."""
    lo, hi = math.degrees(model.limits.leg_angle_min), math.degrees(model.limits.leg_angle_max)
    bad = [f"leg {k + 1} at {v:g}°" for k, v in enumerate(q_deg) if not lo <= v <= hi]
    return f"{', '.join(bad)} outside the leg-angle limits {lo:g}..{hi:g}°" if bad else ""


def _cmd_ik(args: argparse.Namespace) -> int:
    from origami_haptics.mechanism import kinematics as kin
    import numpy as np

    if args.input and args.pose:
        raise OrigamiHapticsError("give either a pose X Y Z THETA or --input FILE, not both")
    if args.output:
        check_out_file(args.output)
    model = _load(args)
    if args.input:
        data = read_batch(args.input, _POSE_COLUMNS)
        # implausible rows are refused here, in the file's units (mm, degrees), not by the library in m and rad
        whys = [pose_problem(row) for row in data.tolist()]
        poses = np.column_stack([data[:, :3] / _MM, np.radians(data[:, 3])])
        n, lim = poses.shape[0], not args.no_limits
        good_rows = [i for i in range(n) if not whys[i]]
        rows: list = [(None, 0, whys[i]) for i in range(n)]
        try:
            if good_rows:
                whole = kin.solve_ik(model, poses[good_rows], limits=lim)
                for j, i in enumerate(good_rows):
                    rows[i] = (whole, j, "")
        except ValueError:
            # the batch as a whole was refused: solve row by row so that only the offending rows fail
            for i in good_rows:
                try:
                    rows[i] = (kin.solve_ik(model, poses[i:i + 1], limits=lim), 0, "")
                except ValueError as exc:
                    rows[i] = (None, 0, str(exc))
        out, ok = [], []
        for (sol, k, err), typed in zip(rows, data.tolist()):
            good = sol is not None and bool(sol.reachable[k])
            why = "" if good else (err or sol.explain((k,)))
            if not good and not err and metres_hint(typed):
                why += f"; {metres_hint(typed)}"
            out.append([float(v) for v in np.degrees(sol.q[k])] + [1, ""] if good
                       else [None, None, None, None, 0, why])
            ok.append(good)
        header = ["q1_deg", "q2_deg", "q3_deg", "q4_deg", "ok", "reason"]
        return emit_batch(args, header, out, ok, "poses")
    if args.output:
        raise OrigamiHapticsError("--output writes a batch: use it with --input FILE")
    if args.pose is None:
        raise OrigamiHapticsError("give a pose X Y Z THETA (mm, mm, mm, degrees) or --input FILE")
    pose = _pose_si(*args.pose)
    with metre_hint(args.pose):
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
    from origami_haptics.mechanism import kinematics as kin
    import numpy as np

    if args.input and args.q:
        raise OrigamiHapticsError("give either leg angles Q1 Q2 Q3 Q4 or --input FILE, not both")
    if args.output:
        check_out_file(args.output)
    model = _load(args)
    if args.input:
        data = read_batch(args.input, _Q_COLUMNS)
        q = np.radians(data)
        whys = [angles_problem(row) or ("" if args.no_limits else _outside_limits(model, row)) for row in data.tolist()]
        # only rows inside the limits go to the solver: one bad row must not fail the batch
        inside = np.array([not w for w in whys])
        counts: list[int | None] = [None] * q.shape[0]  # not solved: empty
        if inside.any():
            try:
                for i, c in zip(np.flatnonzero(inside), kin.fk_all_batch(model, q[inside]).count):
                    counts[i] = int(c)
            except ValueError:  # refused as a whole: row by row, so that only the offending rows fail
                for i in np.flatnonzero(inside):
                    try:
                        counts[i] = int(kin.fk_all_batch(model, q[i:i + 1]).count[0])
                    except ValueError as exc:
                        whys[i] = str(exc)
        out, ok = [], []
        for i in range(q.shape[0]):
            n, why = counts[i], whys[i]
            if not why:
                try:
                    p = kin.fk(model, q[i])
                    out.append(_pose_paper(p) + [n, 1, ""])
                    ok.append(True)
                    continue
                except ValueError as exc:  # OrigamiHapticsError's kinematic errors are ValueErrors too
                    why = str(exc)
            out.append([None, None, None, None, n, 0, why])
            ok.append(False)
        header = ["x_mm", "y_mm", "z_mm", "theta_deg", "n_solutions", "ok", "reason"]
        return emit_batch(args, header, out, ok, "leg-angle vectors")
    if args.output:
        raise OrigamiHapticsError("--output writes a batch: use it with --input FILE")
    if args.q is None:
        raise OrigamiHapticsError("give leg angles Q1 Q2 Q3 Q4 (degrees) or --input FILE")
    if angles_problem(args.q):
        raise OrigamiHapticsError(f"leg angles: {angles_problem(args.q)}")
    outside = _outside_limits(model, args.q)
    if outside and not args.no_limits:
        raise OrigamiHapticsError(f"leg angles ({', '.join(f'{v:g}' for v in args.q)})°: {outside}; the device "
                                  "cannot be there (pass --no-limits to solve the geometry anyway)")
    q = np.radians(args.q)
    sols = kin.fk_all(model, q)
    device = None
    if sols.shape[0]:
        try:
            device = kin.fk(model, q)
        except OrigamiHapticsError:
            device = None  # every solution is in the other assembly mode
    entries = []
    lines = [f"leg angles q = ({', '.join(f'{v:g}' for v in args.q)})°: {sols.shape[0]} real solution(s)"]
    if outside:
        lines.append(f"note: {outside} (solved anyway: --no-limits)")
    lines.append(f"  {'':2} {'x [mm]':>12} {'y [mm]':>12} {'z [mm]':>12} {'θ [deg]':>12}")
    for s_ in sols:
        is_dev = device is not None and np.allclose(s_, device, atol=1e-12)
        entries.append({"pose_mm_deg": _pose_paper(s_), "device_mode": bool(is_dev)})
        mark = "*" if is_dev else " "
        lines.append(f"  {mark:2} " + " ".join(f"{v:12.6f}" for v in _pose_paper(s_)))
    lines.append("  * = the device's assembly mode (sign of det A as at the home pose)" if device is not None
                 else "  none of them is in the device's assembly mode")
    _emit(args, {"q_deg": list(args.q), "solutions": entries, "outside_limits": outside}, "\n".join(lines))
    return 0


def _cmd_jacobian(args: argparse.Namespace) -> int:
    from origami_haptics.mechanism import kinematics as kin
    import numpy as np

    model = _load(args)
    pose = _pose_si(*args.pose)
    with metre_hint(args.pose):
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
    from origami_haptics.mechanism.statics import DIRECTIONS, force_capability, friction_output_torque
    import numpy as np

    from origami_haptics.paper.reproduce import force_table

    model = _load(args)
    pose = _pose_si(*args.pose) if args.pose else np.array(model.limits.neutral_pose)
    with metre_hint(args.pose):
        caps = {False: force_capability(model, pose), True: force_capability(model, pose, friction=True)}
    data: dict[str, Any] = {"pose_mm_deg": _pose_paper(pose), "limits": {}, "limits_friction_aware": {},
                            "friction_output_torque_mNm": friction_output_torque(model) * 1e3}
    head = f"{'limit':<30}" + "".join(f"{'F' + d + ' [N]':>10}" for d in DIRECTIONS) + f"{'Mz+ [N·mm]':>12}{'Mz- [N·mm]':>12}{'any dir [N]':>12}{'peak [N]':>10}"
    where = "" if args.pose else " (the model's neutral pose)"
    lines = [f"force capability at pose ({', '.join(f'{v:g}' for v in _pose_paper(pose))}) (mm, deg){where}"]
    titles = {False: "frictionless (an upper bound):",
              True: f"friction-aware (each limit less the plant's dry friction, {data['friction_output_torque_mNm']:.2f} "
                    "mN·m at each gearhead output; what ohd reproduce compares with Table II):"}
    for friction, cap in caps.items():
        key = "limits_friction_aware" if friction else "limits"
        lines += ["", titles[friction], head]
        for k, n in enumerate(cap.limit_names):
            r = cap.row(n)
            data[key][n] = {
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
    table = force_table(model, pose, friction=True)
    data["paper_table_II"] = table
    data["paper_table_II_frictionless"] = force_table(model, pose)
    lines += ["", "paper Table II (measured, ATI Nano-17) next to the model (combined limits, friction-aware):",
              f"  {'direction':<10}{'model':>10}{'paper':>16}{'diff':>10}"]
    for k, v in table.items():
        lines.append(f"  {k:<10}{v['model']:>10.3f}{v['paper_mean']:>9.2f} ± {v['paper_std']:<4.2f}{v['difference']:>+10.3f} {v['unit']}")
    _emit(args, data, "\n".join(lines))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's commands to the ``ohd`` parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``ohd`` parser's subcommands.
    """
    pi = sub.add_parser("ik", help="inverse kinematics: pose (mm, deg) -> leg and motor angles (deg)",
                        description="Leg and motor angles for a pose, or for every row of --input. " + BATCH_RULE,
                        epilog="Input columns (header optional; with a header, by name in any order): "
                        "x_mm, y_mm, z_mm, theta_deg (or x, y, z, theta).")
    pi.add_argument("pose", nargs="*", type=number, action=PoseArgs, help="pose in mm, mm, mm, degrees")
    pi.add_argument("--input", metavar="CSV", help="poses, one per row: x_mm, y_mm, z_mm, theta_deg (header optional)")
    pi.add_argument("--output", metavar="CSV", help="write leg angles here (with --input)")
    pi.add_argument("--no-limits", action="store_true", help="ignore the leg-angle limits (geometric reach only)")
    common(pi)
    pi.set_defaults(func=_cmd_ik)

    pf = sub.add_parser("fk", help="forward kinematics: leg angles (deg) -> every pose, the device's mode marked",
                        description="Every real pose for leg angles, the device's assembly mode marked; leg angles "
                        "outside the model's limits are refused, naming the legs (--no-limits solves anyway). "
                        + BATCH_RULE,
                        epilog="Input columns (header optional; with a header, by name in any order): "
                        "q1_deg, q2_deg, q3_deg, q4_deg (or q1..q4).")
    pf.add_argument("q", nargs="*", type=number, action=PoseArgs, names="Q1 Q2 Q3 Q4", units="degrees",
                    help="leg angles in degrees")
    pf.add_argument("--input", metavar="CSV", help="leg angles, one vector per row (degrees, header optional)")
    pf.add_argument("--output", metavar="CSV", help="write the device-mode pose of each row here (with --input)")
    pf.add_argument("--no-limits", action="store_true", help="solve leg angles outside the limits too")
    common(pf)
    pf.set_defaults(func=_cmd_fk)

    pj = sub.add_parser("jacobian", help="Jacobian dp/dq and singularity measures at a pose")
    pj.add_argument("pose", nargs="*", type=number, action=PoseArgs, counts=(4,), help="pose in mm, mm, mm, degrees")
    pj.add_argument("--no-limits", action="store_true", help="ignore the leg-angle limits")
    common(pj)
    pj.set_defaults(func=_cmd_jacobian)

    pc = sub.add_parser("forces", help="force and torque capability at a pose, per actuator limit")
    pc.add_argument("pose", nargs="*", type=number, action=PoseArgs,
                    help="pose in mm, mm, mm, degrees (default: the neutral pose)")
    common(pc)
    pc.set_defaults(func=_cmd_forces)
