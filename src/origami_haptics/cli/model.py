"""``ohd model show`` and ``ohd model save``.

Heavy modules are imported inside the handlers, so that building the parser (``ohd --help``) stays fast."""

from __future__ import annotations

import argparse
import json

from origami_haptics.cli._common import check_out_file, common
from origami_haptics.cli._common import _load

__all__ = ["register"]


def _cmd_model_show(args: argparse.Namespace) -> int:
    from origami_haptics.mechanism import kinematics as kin
    from origami_haptics.model import describe

    model = _load(args)
    rows = describe(model)
    if args.model:
        # a value the file changed does not come from the paper's device's source: say where it comes from
        from origami_haptics.model.params import default_model

        paper = {(r[0], r[1]): r[2] for r in describe(default_model())}
        rows = [(sec, name, value, unit, source if paper.get((sec, name)) == value else
                 f"set in {args.model} (the paper's device: {paper.get((sec, name), '-')} {unit})")
                for sec, name, value, unit, source in rows]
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
    from origami_haptics.model import save_model

    check_out_file(args.file, "model save")
    model = _load(args)
    save_model(model, args.file)
    print(f"wrote the complete model '{model.name}' to {args.file}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's commands to the ``ohd`` parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``ohd`` parser's subcommands.
    """
    pm = sub.add_parser("model", help="show or save the device model")
    msub = pm.add_subparsers(dest="model_command", required=True, metavar="ACTION")
    ps = msub.add_parser("show", help="print every model value with its unit and source")
    common(ps)
    ps.set_defaults(func=_cmd_model_show)
    pv = msub.add_parser("save", help="write the complete model as TOML (edit it to re-dimension the device)")
    pv.add_argument("file", help="output TOML file")
    common(pv, json_opt=False)
    pv.set_defaults(func=_cmd_model_save)
