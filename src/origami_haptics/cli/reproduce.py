"""``ohd reproduce``: every result of the paper beside the paper's number.

Heavy modules are imported inside the handlers, so that building the parser (``ohd --help``) stays fast."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from origami_haptics.cli._common import common, hardware_opts  # noqa: F401
from origami_haptics.cli._common import _MM, _emit, _emit_rows, _load, _pose_paper, _pose_si, _read_csv, _write_csv  # noqa: F401
from origami_haptics.errors import OrigamiHapticsError

if TYPE_CHECKING:
    pass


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


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's commands to the ``ohd`` parser."""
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
