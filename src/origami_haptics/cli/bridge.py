"""``ohd bridge``: serve the bridge on the simulated device (a VR application owns the world, this renders the touch),
and ``ohd bridge selftest ADDRESS``: the conformance test of a bridge server (docs/bridge.md).

Heavy modules are imported inside the handlers, so that building the parser (``ohd --help``) stays fast."""

from __future__ import annotations

import argparse
import os
import sys

from origami_haptics.cli._common import _emit, _load, common
from origami_haptics.errors import OrigamiHapticsError

__all__ = ["register"]

_LOOPBACK = ("127.0.0.1", "::1", "localhost")


def _host_port(text: str, default_port: int = 8765) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = text, str(default_port)
    host = host.strip("[]")
    try:
        p = int(port)
    except ValueError:
        raise OrigamiHapticsError(f"--listen wants HOST:PORT, got {text!r}") from None
    if not 0 <= p <= 65535:
        raise OrigamiHapticsError(f"port must be in [0, 65535], got {p}")
    return host, p


def bridge_token(value: str | None, path: str | None) -> str | None:
    """The bridge's shared token: ``--token`` (visible in ``ps``: prefer the others), else the first line of
    ``--token-file``, else ``$OHD_BRIDGE_TOKEN``; None when none is given.

    Parameters
    ----------
    value : str or None
        ``--token``.
    path : str or None
        ``--token-file``.

    Returns
    -------
    str or None
    """
    if value:
        return value
    if path:
        try:
            with open(path, encoding="utf-8") as fh:
                line = fh.readline().strip()
        except OSError as exc:
            raise OrigamiHapticsError(f"--token-file {path}: {exc.strerror}") from None
        if not line:
            raise OrigamiHapticsError(f"--token-file {path}: the first line is empty")
        return line
    return os.environ.get("OHD_BRIDGE_TOKEN") or None


def _cmd_serve(args: argparse.Namespace) -> int:
    from origami_haptics.bridge.schema import Limits
    from origami_haptics.bridge.simulated import serve_simulated

    host, port = _host_port(args.listen) if args.listen else ("127.0.0.1", args.port)
    token = bridge_token(args.token, args.token_file)
    if host not in _LOOPBACK and not token:
        raise OrigamiHapticsError(f"--listen {host} serves on a network: give a shared token in $OHD_BRIDGE_TOKEN or "
                                  "--token-file (at least 16 characters)")
    limits = Limits(max_message_bytes=args.max_message_kib * 1024, max_rate=args.max_rate)
    if args.lsl:
        try:
            import pylsl  # noqa: F401
        except (ImportError, RuntimeError) as exc:
            raise OrigamiHapticsError(f"--lsl needs pylsl with its liblsl (pip install 'origami-haptics[lab]'): "
                                      f"{exc}") from None
    setup = None
    if args.realtime:
        from origami_haptics.device.loop import realtime

        def setup() -> object:  # in the loop thread: SCHED_FIFO and the CPU are that thread's alone
            return realtime(args.priority, args.cpu)

    print("ohd bridge: preparing the simulated device (compiling its kernels takes up to a minute on a first run)",
          file=sys.stderr, flush=True)
    server = serve_simulated(_load(args), host=host, port=port, token=token, limits=limits,
                             n_fingers=args.fingers, lsl=args.lsl, allow_origins=tuple(args.allow_origin or ()),
                             loop_setup=setup)
    rt = server.loop_report
    rt_text = "" if rt is None else (
        f"; loop thread: {'SCHED_FIFO ' + str(rt.priority) if rt.fifo else 'normal scheduler'}"
        f"{f', CPU {rt.cpu}' if rt.cpu is not None else ''}{''.join('; ' + n for n in rt.notes)}")
    print(f"ohd bridge: serving the simulated device on {server.address} (loop {server.core.rate:g} Hz"
          f"{', token required' if token else ''}{', LSL outlets on' if args.lsl else ''}{rt_text}); Ctrl-C to stop",
          file=sys.stderr, flush=True)
    import signal

    # SIGTERM (a service manager, `kill`) stops like Ctrl-C: through stop(), which ends at zero current
    signal.signal(signal.SIGTERM, lambda *_: server.request_stop())
    try:
        server.serve_forever()
    finally:
        server.stop()
        st = server.core.stats.to_dict()
        print(f"ohd bridge: stopped at zero current after {st['ticks']} ticks, {st['overruns']} overruns; refused "
              f"messages {dict(server.counts) or 'none'}", file=sys.stderr)
    return 0


def _cmd_selftest(args: argparse.Namespace) -> int:
    from origami_haptics.bridge.selftest import selftest

    address = args.address if "://" in args.address else f"ws://{args.address}"
    res = selftest(address, token=bridge_token(args.token, args.token_file), timeout=args.timeout)
    lines = [f"{'SKIP' if c.skipped else 'PASS' if c.passed else 'FAIL'}  {c.name}: {c.detail}" for c in res.checks]
    lines.append(f"{sum(c.passed for c in res.checks)} passed, "
                 f"{sum(not c.passed and not c.skipped for c in res.checks)} failed, "
                 f"{sum(c.skipped for c in res.checks)} skipped against {res.address}")
    _emit(args, res.to_dict(), "\n".join(lines))
    return 0 if res.passed else 1


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's commands to the ``ohd`` parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``ohd`` parser's subcommands.
    """
    pb = sub.add_parser("bridge", help="serve the bridge for VR applications on the simulated device "
                                       "(WebSocket + JSON; docs/bridge.md), or test a bridge: 'ohd bridge selftest'")
    pb.add_argument("--port", type=int, default=8765, help="loopback port (default 8765)")
    pb.add_argument("--listen", metavar="HOST:PORT", help="serve on a network address instead (needs --token)")
    pb.add_argument("--token", metavar="SECRET", help="shared token the application's hello must carry (visible to "
                                                      "every user in ps: prefer $OHD_BRIDGE_TOKEN or --token-file)")
    pb.add_argument("--token-file", metavar="PATH", help="read the shared token from the first line of PATH")
    pb.add_argument("--fingers", type=int, default=1, help="fingers the application reports (finger 0 wears the device)")
    pb.add_argument("--max-message-kib", type=int, default=1024, help="largest message [KiB] (default 1024)")
    pb.add_argument("--max-rate", type=float, default=1000.0,
                    help="messages per second per client (default 1000; a 90 Hz application sends a few hundred)")
    pb.add_argument("--allow-origin", action="append", metavar="ORIGIN",
                    help="a web origin whose pages may connect (browsers send one; default: none may)")
    pb.add_argument("--lsl", action="store_true", help="Lab Streaming Layer outlets (needs the [lab] extra)")
    pb.add_argument("--realtime", action="store_true",
                    help="ask for SCHED_FIFO and a CPU of its own for the haptic loop's thread, and lock memory "
                         "(reports what was granted; the network process stays on the normal scheduler)")
    pb.add_argument("--priority", type=int, default=80, help="SCHED_FIFO priority with --realtime (default 80)")
    pb.add_argument("--cpu", type=int, default=-1, help="CPU for the loop thread with --realtime (default the last)")
    common(pb, json_opt=False)
    pb.set_defaults(func=_cmd_serve)
    bsub = pb.add_subparsers(dest="bridge_command", metavar="SUBCOMMAND")
    ps = bsub.add_parser("selftest", help="conformance test of the bridge at ADDRESS")
    ps.add_argument("address", metavar="ADDRESS", help="ws://host:port (or host:port)")
    ps.add_argument("--token", metavar="SECRET", help="shared token (default $OHD_BRIDGE_TOKEN)")
    ps.add_argument("--token-file", metavar="PATH", help="read the shared token from the first line of PATH")
    ps.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for each answer")
    ps.add_argument("--json", action="store_true", help="machine-readable output")
    ps.set_defaults(func=_cmd_selftest)
