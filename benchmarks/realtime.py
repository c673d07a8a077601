"""Real-time figures of the one haptic pipeline in the loop, idle and with two CPU hogs, with and without SCHED_FIFO.

Each run: the whole haptic tick (a plane rendered for a replayed finger, the pipeline with every safety rule, the
simulated device, the Parquet log) under RealTimeLoop for ``--seconds`` of wall time, at 1900 Hz and 4 kHz. With the
default wall-clock gap rule (5 ms) a starved loop trips into zero current instead of running on at half rate; the
figures say which happened. FIFO runs sleep to absolute deadlines; the others sleep and spin the last 1 ms.

    PYTHONPATH=src python benchmarks/realtime.py --seconds 5
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def one_run(model, seconds: float, fifo: bool, tmp: Path, label: str, writer: str = "process") -> str:
    from origami_haptics.control.safety import SafetyLimits
    from origami_haptics.device.device import Device
    from origami_haptics.device.loop import RealTimeLoop, realtime
    from origami_haptics.device.runlog import RunLogger
    from origami_haptics.device.runlog_process import ProcessRunLogger
    from origami_haptics.device.trackers import ReplayTracker, TrackedFinger
    from origami_haptics.haptics.bodies import World
    from origami_haptics.haptics.rendering import Material, Plane
    from origami_haptics.sim.backend import SimulatedBackend

    neutral = np.array(model.limits.neutral_pose)
    tt = np.arange(0.0, seconds + 1.0, 0.01)
    zf = 0.012 - 0.005 * np.minimum(tt, 1.0) + 0.001 * np.sin(2 * np.pi * tt)
    csv = tmp / "finger.csv"
    csv.write_text("\n".join(f"{a:.4f},{0.002 * np.sin(a):.6f},0,{b:.6f},1,0,0,0" for a, b in zip(tt, zf)))
    world = World([Plane(material=Material(stiffness=300.0))])
    be = SimulatedBackend(model, start_pose=neutral, fingerpad_rest=neutral)
    dev = Device(model, be, world=world, safety=SafetyLimits(max_gap=5e-3)).open()
    dev.home(neutral)
    dev.enable()
    src = TrackedFinger(ReplayTracker(csv))
    dev.step(src(dev, 0.0), 0.0)  # warm-up outside the clock
    aff = os.sched_getaffinity(0)
    Logger = ProcessRunLogger if writer == "process" else RunLogger
    log = Logger(tmp / f"log-{label.replace(' ', '_').replace(',', '')}", RealTimeLoop.LOG_COLUMNS)  # before FIFO
    rt = realtime(80 if fifo else None, -1 if fifo else None, lock_memory=fifo)
    try:
        with log:
            st = RealTimeLoop(dev, src, logger=log, fifo=rt.fifo, max_missed=10**9).run(seconds)
    finally:
        if fifo:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            os.sched_setaffinity(0, aff)
    dev.close()
    on_time = 1.0 - st.overruns / max(st.ticks, 1)
    got = ("FIFO 80" if rt.fifo else "normal") + (f", cpu {rt.cpu}" if rt.cpu is not None else "") + \
        (", mlocked" if rt.memory_locked else "") + (f" [{'; '.join(rt.notes)}]" if rt.notes else "")
    return (f"{label:<30} {st.rate:7.1f} Hz  on time {on_time:8.3%}  overruns {st.overruns:5d}/{st.ticks:<6d} "
            f"max gap {st.max_gap * 1e3:6.2f} ms  jitter p99 {st.jitter_p99 * 1e6:6.0f} µs  "
            f"compute max {st.max_compute * 1e6:5.0f} µs  [{got}]  stop: {st.stop_reason[:60]}")


def main() -> int:
    import origami_haptics as oh

    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--rates", type=float, nargs="+", default=[1900.0, 4000.0])
    ap.add_argument("--writer", choices=("process", "thread"), default="process", help="log writer")
    args = ap.parse_args()
    print(f"log writer: {args.writer}; machine: {os.cpu_count()} CPUs, Python {sys.version.split()[0]}, load average "
          f"{os.getloadavg()[0]:.2f} at start (other users' work included)")
    with tempfile.TemporaryDirectory() as tmp:
        for load in ("idle", "2 CPU hogs"):
            hogs = []
            if load != "idle":
                hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
            try:
                for rate in args.rates:
                    m = oh.model_from_dict({"controller": {"rate": rate}}) if rate != 1900.0 else oh.default_model()
                    for fifo in (False, True):
                        label = f"{load}, {rate:.0f} Hz, {'FIFO' if fifo else 'no FIFO'}"
                        print(one_run(m, args.seconds, fifo, Path(tmp), label, args.writer), flush=True)
            finally:
                for h in hogs:
                    h.kill()
                    h.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
