"""The haptic loop at 1900 Hz on the simulated pipeline, without the view, with the view process serving nobody,
and with a headless Chromium connected (software WebGL), in one run: overruns and p99 jitter of each phase.

    PYTHONPATH=src python benchmarks/view.py [--seconds 4] [--rounds 3] [--fifo] [--pin]

The finger presses 1.5 mm into the surface demo's block and twists (contact, torsion, the arrows moving), so the
view has work to do in every frame.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import tempfile
import time

import numpy as np


def _phase(session, seconds: float) -> dict:  # noqa: ANN001
    from origami_haptics.view.session import LoopClock

    session.clock = LoopClock(session.clock.rate)
    r = session.spec.finger_radius
    t0 = time.perf_counter()

    def circle(_rec: object) -> None:  # the finger twists back and forth (±20° at 0.5 Hz), 1.5 mm deep
        a = math.radians(20) * math.sin(2 * math.pi * 0.5 * (time.perf_counter() - t0))
        session.fingers[0] = (0.0, 0.0, r - 0.0015, math.cos(a / 2), 0.0, 0.0, math.sin(a / 2))

    view = session.view
    st = session.run(seconds, on_tick=circle)
    rec = session.records[-1] if session.records else None
    return {"fault": getattr(rec, "fault", None), "ticks": st.ticks, "overruns": st.overruns, "overrun_pct": 100.0 * st.overruns / max(st.ticks, 1),
            "jitter_p99_us": float(np.percentile(session.clock.jitter[:min(st.ticks, session.clock.jitter.size)], 99)) * 1e6,
            "work_mean_us": st.compute_mean * 1e6,
            "frames_sent": None if view is None else view.frames.sent}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=4.0, help="seconds per phase (default 4)")
    ap.add_argument("--rounds", type=int, default=3, help="rounds of the three phases, interleaved (default 3)")
    ap.add_argument("--fifo", action="store_true",
                    help="run the loop's thread SCHED_FIFO (needs root or CAP_SYS_NICE; children do not inherit it), "
                         "as a real-time deployment would: measures the view's own effect, not the machine's load")
    ap.add_argument("--pin", action="store_true", help="loop on CPU 0, the headless browser on CPU 1 (taskset)")
    args = ap.parse_args()
    if args.fifo:
        os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(10))
    if args.pin:
        os.sched_setaffinity(0, {0})  # the loop's thread on CPU 0; the browser is started on CPU 1
    import origami_haptics as oh
    from origami_haptics.sim import simulated_pipeline
    from origami_haptics.view.process import ViewProcess
    from origami_haptics.view.session import InteractiveSession, surface_spec, surface_world

    model = oh.default_model()
    world = surface_world()
    spec = surface_spec(world)
    pipe = simulated_pipeline(model, world)
    session = InteractiveSession(pipe, spec, None, rate=pipe.rate, keep=10)
    for _ in range(200):
        pipe.step(session.fingers)  # compile and settle before the clock starts
    out = {"rate_hz": pipe.rate, "seconds_per_phase": args.seconds, "rounds": args.rounds, "fifo": args.fifo,
           "pinned": args.pin, "load_average_1min_at_start": os.getloadavg()[0]}
    view = ViewProcess(spec, port=0)
    # the benchmark moves the finger itself: a view whose page input the loop does not read
    with_view = type("V", (), {"frames": view.frames, "inputs": type("I", (), {"latest": staticmethod(lambda: None)})()})()
    browser = shutil.which("chromium")
    phases: dict[str, list] = {"no_view": [], "view_no_browser": [], "view_with_browser": []}
    # interleaved rounds: the machine's load from other work drifts, so each round measures all three
    for _ in range(args.rounds):
        session.view = None
        phases["no_view"].append(_phase(session, args.seconds))
        session.view = with_view
        phases["view_no_browser"].append(_phase(session, args.seconds))
        if browser:
            prof = tempfile.mkdtemp(prefix="ohd-bench-chromium-")
            pin = ["taskset", "-c", "1"] if args.pin and shutil.which("taskset") else []
            proc = subprocess.Popen([*pin, browser, "--headless", "--no-sandbox", "--disable-gpu",
                                     "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                                     "--disable-background-networking", "--disable-component-update", "--no-first-run",
                                     f"--user-data-dir={prof}", "--window-size=1280,800", view.url],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            time.sleep(6.0)  # page loaded, connected, drawing
            try:
                phases["view_with_browser"].append(_phase(session, args.seconds))
            finally:
                proc.terminate()
                proc.wait(10)
                shutil.rmtree(prof, ignore_errors=True)
    out["phases"] = phases
    view.close()
    print(json.dumps(out, indent=2))
    for k, runs in phases.items():
        if not runs:
            print(f"{k:18s} skipped: no chromium")
            continue
        tk = sum(v["ticks"] for v in runs)
        ov = sum(v["overruns"] for v in runs)
        print(f"{k:18s} ticks {tk:6d}  overruns {ov:5d} ({100 * ov / tk:.2f} %; per round "
              + ", ".join(f"{v['overrun_pct']:.2f}" for v in runs) + ")  p99 jitter per round "
              + ", ".join(f"{v['jitter_p99_us']:.0f}" for v in runs) + " µs  work "
              + f"{np.mean([v['work_mean_us'] for v in runs]):.0f} µs/tick")


if __name__ == "__main__":
    main()
