"""``ohd demo``: the paper's VR demos (Figs. 6 and 7).

Heavy modules are imported inside the handlers, so that building the parser (``ohd --help``) stays fast."""

from __future__ import annotations

import argparse
import json

from origami_haptics.cli._common import check_out_dir, common
from origami_haptics.cli._common import _emit, _load
from origami_haptics.errors import OrigamiHapticsError

__all__ = ["register"]


def _load_tracker(path: str, rate: float, allow_gaps: bool):  # noqa: ANN202
    """The recorded finger of ``--tracker``; a gap error names the flag (``--allow-gaps``). The reader itself
    refuses positions implausible in metres (a file in millimetres)."""
    from origami_haptics.experiments.demos import load_finger_trajectory

    try:
        return load_finger_trajectory(path, rate, allow_gaps=allow_gaps)
    except ValueError as exc:
        raise OrigamiHapticsError(str(exc).replace("pass allow_gaps", "pass --allow-gaps")) from None


def _cmd_demo(args: argparse.Namespace) -> int:
    model = _load(args)
    if args.interactive:
        from origami_haptics.cli.view import run_interactive_demo

        return run_interactive_demo(args, model)
    out = check_out_dir(args.out)  # before any work
    if args.tracker and args.which != "surface":
        raise OrigamiHapticsError("--tracker drives the surface demo (the pick demo needs two fingers)")
    traj = _load_tracker(args.tracker, model.controller.rate, args.allow_gaps) if args.tracker else None

    from origami_haptics.experiments.demos import run_pick_demo, run_surface_demo, write_log

    if traj is not None:
        res = run_surface_demo(model, feedforward=args.feedforward, trajectory=traj)
    else:
        run = {"surface": run_surface_demo, "pick": run_pick_demo}[args.which]
        res = run(model, feedforward=args.feedforward)
    figs = res.save_figures(out)
    log = write_log(res, out / f"demo_{res.name}.csv")
    data = {**res.to_dict(), "files": [str(p) for p in (*figs, log)]}
    (out / f"demo_{res.name}.json").write_text(json.dumps(data, indent=2), encoding="utf-8")
    pd_, pa = data["peak_desired"], data["peak_achieved"]
    text = [f"demo '{res.name}': {res.t[-1]:.1f} s at {model.controller.rate:g} Hz through rendering, control and the simulated device",
            "peak |desired| / |achieved|: " + ", ".join(f"{k.replace('_Nmm', ' N·mm').replace('_N', ' N')} "
                                                     f"{pd_[k]:.2f}/{pa[k]:.2f}" for k in pd_),
            f"rendering: {data['render_us_per_tick']:.0f} µs per tick",
            "wrote " + ", ".join(data["files"])]
    _emit(args, data, "\n".join(text))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's commands to the ``ohd`` parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``ohd`` parser's subcommands.
    """
    pd = sub.add_parser("demo", help="the paper's VR demos (Figs. 6 and 7) through the whole stack on the simulated device")
    pd.add_argument("which", choices=("surface", "pick"), help="surface: touch, shear, twist; pick: pick up and release a block")
    pd.add_argument("--feedforward", action=argparse.BooleanOptionalAction, default=True,
                    help="add Jᵀ feed-forward currents to the position control (default on; --no-feedforward: the "
                         "authors' position control only)")
    pd.add_argument("--tracker", metavar="CSV", help="recorded fingertip: t, x, y, z [m], qw, qx, qy, qz (surface demo)")
    pd.add_argument("--allow-gaps", action="store_true", help="bridge tracker gaps longer than 50 ms by interpolation")
    pd.add_argument("--out", default="ohd-out/demos", metavar="DIR", help="output folder")
    pd.add_argument("--interactive", action="store_true",
                    help="move the finger yourself in a live browser view (runs until Ctrl-C)")
    from origami_haptics.cli.view import view_opts

    view_opts(pd)
    common(pd)
    pd.set_defaults(func=_cmd_demo)
