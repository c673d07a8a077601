"""The ``ohd`` command line. It speaks the paper's units (mm, degrees, N, N·mm) and labels them; ``--json`` gives
machine-readable output in the same units (keys say the unit).

One module per command group (``cli/model.py``, ``cli/kinematics.py``, ...), each with ``register(subparsers)``.
Nothing heavy is imported to build the parser: ``ohd --help`` and the emergency ``ohd stop`` answer at once.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Sequence

from origami_haptics.cli import bandwidth, bridge, characterise, demo, device, kinematics, model, reproduce, workspace
from origami_haptics.errors import OrigamiHapticsError

__all__ = ["main", "build_parser"]

_GROUPS = (model, kinematics, workspace, bandwidth, demo, characterise, device, reproduce, bridge)


def build_parser() -> argparse.ArgumentParser:
    """The ``ohd`` parser with every command group's subcommands."""
    p = argparse.ArgumentParser(
        prog="ohd",
        description="origami-haptics: model, kinematics, statics, workspace, simulated device and control, rendering "
        "and the paper's experiments for the 4-DoF origami fingertip haptic device. Units on the command line: mm, "
        "degrees, N, N·mm. Start with 'ohd reproduce'.",
    )
    from origami_haptics import __version__

    p.add_argument("--version", action="version", version=f"origami-haptics {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in _GROUPS:
        group.register(sub)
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
