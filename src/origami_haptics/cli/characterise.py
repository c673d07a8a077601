"""``ohd force-table``: the paper's Table II from a force/torque sensor log.

Heavy modules are imported inside the handlers, so that building the parser (``ohd --help``) stays fast."""

from __future__ import annotations

import argparse

from origami_haptics.cli._common import common, count, number
from origami_haptics.cli._common import _MM, _emit, _load
from origami_haptics.errors import OrigamiHapticsError

__all__ = ["register"]



def _cmd_force_table(args: argparse.Namespace) -> int:
    import numpy as np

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


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's commands to the ``ohd`` parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``ohd`` parser's subcommands.
    """
    pt = sub.add_parser("force-table", help="the paper's Table II from a force/torque sensor log (CSV: time, Fx..Tz)")
    pt.add_argument("log", help="CSV with time, Fx, Fy, Fz [N], Tx, Ty, Tz [N·m] (ATI export names)")
    pt.add_argument("--threshold", type=number, default=0.3, metavar="N", help="force that starts a repetition")
    pt.add_argument("--torque-threshold", type=number, default=1.5, metavar="NMM", help="torque that starts one")
    pt.add_argument("--min-repetitions", type=count, default=2, help="fewer per direction is an error (default 2)")
    common(pt)
    pt.set_defaults(func=_cmd_force_table)
