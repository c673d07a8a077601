"""``ohd reproduce``: every result of the paper beside the paper's number.

Heavy modules are imported inside the handlers, so that building the parser (``ohd --help``) stays fast."""

from __future__ import annotations

import argparse
from pathlib import Path

from origami_haptics.cli._common import Progress, check_out_dir, common
from origami_haptics.cli._common import _load

__all__ = ["register"]


def _files(folder: Path) -> dict[Path, int]:
    """Every file below ``folder`` with its modification time [ns]."""
    return {f: f.stat().st_mtime_ns for f in folder.rglob("*") if f.is_file()}


def _cmd_reproduce(args: argparse.Namespace) -> int:
    out = check_out_dir(args.out).resolve()  # before any work: a bad --out costs nothing
    model = _load(args)
    from origami_haptics.paper import reproduce as report

    grid = report.workspace_grid(args.quick)
    runs = report.bandwidth_runs(args.quick)  # the protocol and the sensitivity study: one bar that ends at 100 %
    before = _files(out)
    with Progress(enabled=not args.quiet) as progress:  # one bar at a time; plain lines when not a terminal
        rep = report.reproduce(model, quick=args.quick, out_dir=out,
                               progress=progress.stage("workspace", grid.size, "pose"),
                               bandwidth_progress=progress.stage("bandwidth", runs, "run"),
                               demo_progress=progress.stage("VR demos (surface, pick)", 2, "demo"))
    report.save(rep, out)
    written = sorted(f for f, t in _files(out).items() if before.get(f) != t)
    print(report.write_text_report(rep))
    print(f"\nwrote {len(written)} files into {out}:")
    print("\n".join(f"  {f}" for f in written))
    if getattr(rep, "failed", None):  # what finished is written above; the exit status says that something did not
        import sys

        print(f"ohd: error: {len(rep.failed)} section(s) failed: " + "; ".join(f"{k}: {v}" for k, v in rep.failed.items()),
              file=sys.stderr)
        return 1
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's commands to the ``ohd`` parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``ohd`` parser's subcommands.
    """
    pr = sub.add_parser(
        "reproduce",
        help="regenerate the paper's results from the model, next to the paper's numbers",
        description="Regenerate the paper's results from the model (simulated device), each number next to the "
        "paper's. Writes results.json, report.txt, report.html and the figures and CSV logs into --out, and lists "
        "every file it wrote with its absolute path. Sections not yet implemented are listed, "
        "never filled with placeholder numbers.",
    )
    pr.add_argument("--out", default="ohd-out", metavar="DIR", help="output folder (default: ohd-out)")
    pr.add_argument("--quick", action="store_true", help="coarser grids (for a fast check; used by the tests)")
    pr.add_argument("--quiet", action="store_true", help="no progress display")
    common(pr, json_opt=False)
    pr.set_defaults(func=_cmd_reproduce)
