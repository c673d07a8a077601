"""``ohd workspace``: the workspace analysis (the paper's Fig. 5).

Heavy modules are imported inside the handlers, so that building the parser (``ohd --help``) stays fast."""

from __future__ import annotations

import argparse
import json
import math

from origami_haptics.cli._common import Progress, check_out_dir, common, number
from origami_haptics.cli._common import _MM, _load
from origami_haptics.errors import OrigamiHapticsError

__all__ = ["register"]



def _cmd_workspace(args: argparse.Namespace) -> int:
    out = check_out_dir(args.out)  # before any work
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
    with Progress(enabled=not args.quiet) as progress:
        try:
            result = ws.analyse_workspace(model, grid, cons, rot, progress=progress.stage("workspace", grid.size, "pose"))
        except ValueError as exc:
            raise OrigamiHapticsError(str(exc)) from None
    summary = result.summary()
    from origami_haptics.paper.workspace_compare import paper_comparison

    summary["paper_comparison"] = paper_comparison(result)
    extra = []
    if args.converge or args.box_step is not None:
        from origami_haptics.workspace import convergence as cv

        lo_xyz = tuple((getattr(grid, a)[0], getattr(grid, a)[1]) for a in ("x", "y", "z"))
        kw = dict(theta_step=grid.step("theta"), bounds=lo_xyz, constraints=cons, rotation=rot)
        try:
            if args.converge:
                study = cv.convergence_study(model, start_step=grid.step("x"), tolerance=args.tolerance / 100,
                                             min_step=args.min_step / _MM, **kw)
                summary["convergence"] = study.to_dict()
                extra = ["", f"grid convergence of the largest box (step halved until the volume changes < "
                         f"{args.tolerance:g} %):"] + study.lines()
            else:
                levels = list(cv.coarse_to_fine(model, args.box_step / _MM, coarse_step=grid.step("x"),
                                                verify_all=False, **kw))
                summary["fine_box"] = {"coarse_to_fine": [lv.to_dict() for lv in levels]}
                b = levels[-1].box
                extra = ["", f"largest box at {levels[-1].step * _MM:g} mm (coarse-to-fine from {args.step:g} mm, "
                         f"{sum(lv.poses_evaluated for lv in levels):,} poses instead of {levels[-1].grid_poses:,}): "
                         + ("none" if b is None else
                            "×".join(f"{v * _MM:.2f}" for v in b.dims) + f" mm, {b.volume * 1e6:.4f} cm³")]
        except ValueError as exc:
            raise OrigamiHapticsError(str(exc)) from None
    (out / "workspace.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    figures = []
    if not args.no_plots:
        figures = result.save_figures(out, None if args.slice_z is None else args.slice_z / _MM, args.slice_theta * D)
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
    lines += extra
    lines += [f"note: {n}" for n in summary["notes"]]
    lines.append(f"wrote {out / 'workspace.json'}" + "".join(f", {p}" for p in figures))
    print("\n".join(lines))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's commands to the ``ohd`` parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``ohd`` parser's subcommands.
    """
    pw = sub.add_parser(
        "workspace",
        help="workspace analysis (the paper's Fig. 5): extents, constant-orientation box and cube, force maps",
        description="Sample the pose space on a grid, test every pose against the constraints you choose, and "
        "report extents, the constant-orientation workspace with its largest box and cube, and force maps, next "
        "to the paper's figures. Writes workspace.json and PNG figures into --out. Defaults: the setting closest "
        "to the paper (leg limits 27..87°, four-bar, θ within ±30°, 60° total rotation).",
    )
    pw.add_argument("--step", type=number, default=1.0, metavar="MM", help="position step (default 1 mm)")
    pw.add_argument("--theta-step", type=number, default=2.5, metavar="DEG", help="rotation step (default 2.5°)")
    for a, d in (("x", "-20 20"), ("y", "-20 20"), ("z", "-40 -4")):
        pw.add_argument(f"--{a}", type=number, nargs=2, metavar=("LO", "HI"), help=f"{a} range in mm (default {d})")
    pw.add_argument("--theta", type=number, nargs=2, metavar=("LO", "HI"), help="θ range in degrees (default -45 45)")
    pw.add_argument("--no-leg-limits", action="store_true", help="ignore leg-angle limits")
    pw.add_argument("--leg-range", type=number, nargs=2, metavar=("LO", "HI"), help="leg-angle range in degrees instead of the model's")
    pw.add_argument("--no-fourbar", action="store_true", help="do not require the four-bar to close")
    pw.add_argument("--motor-window", type=number, nargs=2, metavar=("LO", "HI"), help="allowed motor angles ψ in degrees")
    pw.add_argument("--max-condition", type=number, metavar="C", help="reject poses with condition number above C")
    pw.add_argument("--theta-limits", type=number, nargs=2, default=(-30.0, 30.0), metavar=("LO", "HI"),
                    help="rotation range of the travelling plate in degrees (default -30 30)")
    pw.add_argument("--no-theta-limits", action="store_true", help="no rotation range constraint")
    pw.add_argument("--min-force", type=number, metavar="N", help="require this force in every direction [N]")
    pw.add_argument("--min-torque", type=number, metavar="NMM", help="require this torque about z both ways [N·mm]")
    pw.add_argument("--force-limit", default="combined", help="actuator limit for forces (default: combined)")
    pw.add_argument("--rotation", choices=("total", "range"), default="total",
                    help="constant-orientation requirement: a total rotation (default) or a full θ range")
    pw.add_argument("--total-rotation", type=number, default=60.0, metavar="DEG", help="total rotation (default 60°)")
    pw.add_argument("--rotation-range", type=number, nargs=2, default=(-30.0, 30.0), metavar=("LO", "HI"),
                    help="θ range for --rotation range (default -30 30)")
    pw.add_argument("--slice-z", type=number, metavar="MM", help="z of the slice and force-map figures (default: neutral)")
    pw.add_argument("--slice-theta", type=number, default=0.0, metavar="DEG", help="θ of the slice figures (default 0)")
    pw.add_argument("--converge", action="store_true",
                    help="grid-convergence study of the largest box: halve the step from --step (coarse-to-fine "
                    "search) until the volume changes less than --tolerance; report the box with its uncertainty")
    pw.add_argument("--tolerance", type=number, default=2.0, metavar="PCT", help="convergence tolerance (default 2 %%)")
    pw.add_argument("--min-step", type=number, default=0.125, metavar="MM",
                    help="finest step of the convergence study (default 0.125 mm)")
    pw.add_argument("--box-step", type=number, metavar="MM",
                    help="also find the largest box at this finer step (--step / 2^k) by a coarse-to-fine search")
    pw.add_argument("--out", default="ohd-out/workspace", metavar="DIR", help="output folder")
    pw.add_argument("--no-plots", action="store_true", help="skip the figures")
    pw.add_argument("--quiet", action="store_true", help="no progress bar")
    common(pw)
    pw.set_defaults(func=_cmd_workspace)
