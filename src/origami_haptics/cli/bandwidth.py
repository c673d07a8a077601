"""``ohd bandwidth``: the paper's bandwidth experiment (Fig. 4) on the simulated device.

Heavy modules are imported inside the handlers, so that building the parser (``ohd --help``) stays fast."""

from __future__ import annotations

import argparse
import json
import math

from origami_haptics.cli._common import Progress, check_out_dir, common, count, number
from origami_haptics.cli._common import _MM, _load
from origami_haptics.errors import OrigamiHapticsError

__all__ = ["register"]



def _protocol(args: argparse.Namespace):  # noqa: ANN202 - experiments.BandwidthProtocol
    """The protocol the options ask for: by default the paper's 18 frequencies and 6 more up to 50 Hz, so that
    x, y and θ, whose cut-offs lie just above the paper's 15 Hz, get a measured cut-off rather than "> 15 Hz"
    (with ``--tracker-rate``, only those below the tracker's Nyquist rate)."""
    from origami_haptics.experiments.bandwidth import EXTENDED_FREQUENCIES, BandwidthProtocol

    D = math.pi / 180
    freqs = tuple(args.frequencies) if args.frequencies else EXTENDED_FREQUENCIES
    if not args.frequencies and args.tracker_rate:
        # a sampled tracker cannot carry a sinusoid at or above its Nyquist rate: the default list stops below it
        freqs = tuple(f for f in freqs if f < 0.5 * args.tracker_rate) or freqs
    return BandwidthProtocol(
        frequencies=freqs,
        amplitudes=(args.amplitude / _MM,) * 3 + (args.theta_amplitude * D,),
        dofs=tuple("xyz".index(d) if d in "xyz" else 3 for d in args.dof),
        sweeps=args.sweeps,
        tracker_rate=args.tracker_rate,
        tracker_noise=(args.noise[0] / _MM, args.noise[1] * D),
    )


def _cmd_bandwidth(args: argparse.Namespace) -> int:
    out = check_out_dir(args.out)  # before any work
    from origami_haptics.experiments.bandwidth import run_bandwidth
    from origami_haptics.paper.numbers import BANDWIDTH

    model = _load(args)
    try:
        proto = _protocol(args)
        total = len(proto.dofs) * proto.sweeps * len(proto.frequencies)
        with Progress(enabled=not args.quiet) as progress:
            res = run_bandwidth(model, proto, progress=progress.stage("bandwidth", total, "run"))
    except ValueError as exc:
        raise OrigamiHapticsError(str(exc)) from None
    paper = {"overall_cutoff_hz": BANDWIDTH["overall_cutoff_hz"], "limiting_dof": BANDWIDTH["limiting_dof"]}
    data = {**res.to_dict(), "paper": paper}
    (out / "bandwidth.json").write_text(json.dumps(data, indent=2), encoding="utf-8")
    fig = res.plot(paper["overall_cutoff_hz"])
    fig.savefig(out / "bode.png", dpi=110)
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    lines = [f"bandwidth of '{model.name}' (simulated, PID at {model.controller.rate:g} Hz, {proto.sweeps} sweeps)",
             f"{'DoF':<6}{'-3 dB cut-off':>16}   (paper: overall {paper['overall_cutoff_hz']:g} Hz, limited by {paper['limiting_dof']})"]
    for name, cut in zip(("x", "y", "z", "theta"), res.cutoff_hz):
        text = "not measured" if math.isnan(cut) else (f"> {res.frequencies[-1]:g} Hz" if math.isinf(cut) else f"{cut:.2f} Hz")
        lines.append(f"{name:<6}{text:>16}")
    oc = res.overall_cutoff_hz
    lines.append(f"overall: {oc:.2f} Hz ({res.limiting_dof})" if math.isfinite(oc) else f"overall: > {res.frequencies[-1]:g} Hz")
    lines += [f"note: {n}" for n in res.notes]
    lines.append(f"wrote {out / 'bandwidth.json'}, {out / 'bode.png'}")
    print("\n".join(lines))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's commands to the ``ohd`` parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``ohd`` parser's subcommands.
    """
    pb = sub.add_parser(
        "bandwidth",
        help="the paper's bandwidth experiment (Fig. 4) on the simulated device: Bode plots, -3 dB cut-offs",
        description="Sinusoids of 2 mm (x, y, z) and 14° (θ) about the neutral pose at the paper's 0.1, 0.25, 0.5 "
        "and 1..15 Hz and past them at 17.5, 20, 25, 30, 40 and 50 Hz (so that every DoF gets a measured cut-off), "
        "three sweeps, on the simulated device with the PID at the model's loop rate; gain and phase by sine fits. "
        "Writes bandwidth.json and bode.png into --out.",
    )
    pb.add_argument("--dof", nargs="+", choices=("x", "y", "z", "theta"), default=["x", "y", "z", "theta"])
    pb.add_argument("--frequencies", type=number, nargs="+", metavar="HZ", help="frequencies (default: the paper's 18 and 6 more up to 50 Hz, below the tracker's Nyquist rate)")
    pb.add_argument("--amplitude", type=number, default=2.0, metavar="MM", help="x, y, z amplitude (default 2 mm)")
    pb.add_argument("--theta-amplitude", type=number, default=14.0, metavar="DEG", help="θ amplitude (default 14°)")
    pb.add_argument("--sweeps", type=count, default=3, help="sweeps averaged (default 3)")
    pb.add_argument("--tracker-rate", type=number, metavar="HZ", help="tracker sample rate (default: every tick)")
    pb.add_argument("--noise", type=number, nargs=2, default=(0.02, 0.1), metavar=("MM", "DEG"),
                    help="tracker noise, standard deviation (default 0.02 mm, 0.1°)")
    pb.add_argument("--out", default="ohd-out/bandwidth", metavar="DIR", help="output folder")
    pb.add_argument("--quiet", action="store_true", help="no progress bar")
    common(pb)
    pb.set_defaults(func=_cmd_bandwidth)
