"""The ``ohd`` command line. It speaks the paper's units (mm, degrees, N, N·mm) and labels them; ``--json`` gives
machine-readable output in the same units (keys say the unit).

One module per command group (``cli/model.py``, ``cli/kinematics.py``, ...), each with ``register(subparsers)``.
Nothing heavy is imported to build the parser: ``ohd --help`` and the emergency ``ohd stop`` answer at once.
"""

from __future__ import annotations

import argparse  # noqa: F401 - the parser's class derives from it
import os
import sys
from typing import Sequence

from origami_haptics.cli import (
    bandwidth, bridge, characterise, demo, design, device, kinematics, model, reproduce, study, workspace,
)
from origami_haptics.cli._common import Parser
from origami_haptics.errors import OrigamiHapticsError

__all__ = ["main", "build_parser"]

_GROUPS = (model, kinematics, workspace, bandwidth, demo, characterise, device, reproduce, design, bridge, study)


def build_parser() -> argparse.ArgumentParser:
    """The ``ohd`` parser with every command group's subcommands.

    Returns
    -------
    argparse.ArgumentParser
        The parser (a :class:`~origami_haptics.cli._common.Parser`).
    """
    p = Parser(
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


def _oserror_text(exc: OSError) -> str:
    """One line for an OSError (a LogError, a full disk, a vanished folder): what failed and where."""
    if exc.strerror and exc.filename:
        return f"{exc.strerror}: {exc.filename}"
    if exc.strerror:
        return exc.strerror
    return str(exc) or type(exc).__name__


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ohd``; returns the exit status (0 ok, 1 error in the request or a failed batch row, 2 usage
    error, 130 interrupted). Errors of the package, ValueErrors (they name the bad value and its limit) and
    OSErrors (files, folders, logs) are one line on standard error, not a traceback (set OHD_DEBUG=1 to see
    where one came from).

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: ``sys.argv[1:]``); numbers in the CLI units (mm, degrees, N, N·mm).

    Returns
    -------
    int
        The exit status.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:
        # the reader went away (ohd ... | head): stop quietly, as Unix tools do; silence the final flush too
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):  # stdout without a file descriptor (captured in tests)
            pass
        return 1
    except (OrigamiHapticsError, ValueError, OSError) as exc:
        if os.environ.get("OHD_DEBUG", "").strip().lower() not in ("", "0", "false", "no", "off"):  # "0" is off
            raise
        text = _oserror_text(exc) if isinstance(exc, OSError) else str(exc)
        print(f"ohd: error: {text}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("ohd: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
