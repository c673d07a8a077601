"""The start of the README's real-time example as a user runs it: the gaps between the first 200 ticks.

Runs ``ohd run --backend sim --realtime --duration 2 --scene examples/scene.toml --tracker examples/finger.csv --yes``
``--runs`` times (each a fresh process: kernels loaded from the disk cache, as on a user's second run) and reads each
run's log (pipeline time of every tick): the largest gap between consecutive ticks among the first 200, the largest
over the run, and how the run ended. Goal (issue 22): no gap over 1 ms in the first 200 ticks, the run completing.

    PYTHONPATH=src python3 benchmarks/first_ticks.py --runs 5 [--no-realtime]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--no-realtime", action="store_true", help="the same command without --realtime")
    args = ap.parse_args()
    from origami_haptics.device.runlog import read_log

    print(f"machine: {os.cpu_count()} CPUs, Python {sys.version.split()[0]}, load average "
          f"{os.getloadavg()[0]:.2f} at start (other work included)")
    cmd = [sys.executable, "-m", "origami_haptics.cli.main", "run", "--backend", "sim", "--duration", "2",
           "--scene", "examples/scene.toml", "--tracker", "examples/finger.csv", "--yes", "--json"]
    if not args.no_realtime:
        cmd.insert(6, "--realtime")
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
    worst = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.runs):
            out = Path(tmp) / f"run{k}"
            p = subprocess.run(cmd + ["--out", str(out)], cwd=ROOT, env=env, capture_output=True, text=True)
            try:
                data = json.loads(p.stdout)
            except json.JSONDecodeError:
                print(f"run {k}: no JSON (exit {p.returncode}): {p.stderr.strip()[-300:]}")
                continue
            t = np.asarray(read_log(out / "log").column("t_s").to_numpy(), dtype=float)
            gaps = np.diff(t)
            first = float(gaps[:199].max()) if gaps.size else float("nan")
            worst.append(first)
            print(f"run {k}: {data['ticks']} ticks, stop: {data['stop_reason']}; first 200 ticks max gap "
                  f"{first * 1e3:.3f} ms; whole run max gap {float(gaps.max()) * 1e3 if gaps.size else float('nan'):.3f} ms;"
                  f" load {os.getloadavg()[0]:.2f}")
    if worst:
        print(f"first 200 ticks, largest gap over {len(worst)} runs: {max(worst) * 1e3:.3f} ms (goal ≤ 1 ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
