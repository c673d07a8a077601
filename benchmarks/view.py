"""The haptic loop at 1900 Hz on the simulated pipeline, without the view, with the view process serving nobody,
and with a headless Chromium connected (software WebGL), in one run: overruns and p99 jitter of each phase.

    PYTHONPATH=src python benchmarks/view.py [--seconds 8]

The finger presses 1.5 mm into the surface demo's block and twists (contact, torsion, the arrows moving), so the
view has work to do in every frame.
"""

from __future__ import annotations

import argparse
import json
import math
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
    session.view = None if view is None else view
    st = session.run(seconds, on_tick=circle)
    rec = session.records[-1] if session.records else None
    return {"fault": getattr(rec, "fault", None), "ticks": st.ticks, "overruns": st.overruns, "overrun_pct": 100.0 * st.overruns / max(st.ticks, 1),
            "jitter_p99_us": float(np.percentile(session.clock.jitter[:min(st.ticks, session.clock.jitter.size)], 99)) * 1e6,
            "work_mean_us": st.compute_mean * 1e6,
            "frames_sent": None if view is None else view.frames.sent}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--fifo", action="store_true",
                    help="run the loop's thread SCHED_FIFO (needs root or CAP_SYS_NICE; children do not inherit it), "
                         "as a real-time deployment would: measures the view's own effect, not the machine's load")
    args = ap.parse_args()
    if args.fifo:
        import os

        os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(10))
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
    import os

    out = {"rate_hz": pipe.rate, "seconds_per_phase": args.seconds, "fifo": args.fifo,
           "load_average_1min": os.getloadavg()[0]}
    out["no_view"] = _phase(session, args.seconds)
    view = ViewProcess(spec, port=0)
    # the loop must not take page input in this benchmark (it moves the finger itself): a view without inputs
    session.view = type("V", (), {"frames": view.frames, "inputs": type("I", (), {"latest": staticmethod(lambda: None)})()})()
    out["view_no_browser"] = _phase(session, args.seconds)
    browser = shutil.which("chromium")
    if browser:
        prof = tempfile.mkdtemp(prefix="ohd-bench-chromium-")
        proc = subprocess.Popen([browser, "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
                                 "--enable-unsafe-swiftshader", "--disable-background-networking",
                                 "--disable-component-update", "--no-first-run", f"--user-data-dir={prof}",
                                 "--window-size=1280,800", view.url], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        time.sleep(6.0)  # page loaded and connected
        try:
            out["view_with_browser"] = _phase(session, args.seconds)
        finally:
            proc.terminate()
            proc.wait(10)
            shutil.rmtree(prof, ignore_errors=True)
    else:
        out["view_with_browser"] = "skipped: no chromium"
    view.close()
    print(json.dumps(out, indent=2))
    for k in ("no_view", "view_no_browser", "view_with_browser"):
        v = out[k]
        if isinstance(v, dict):
            print(f"{k:18s} ticks {v['ticks']:6d}  overruns {v['overruns']:5d} ({v['overrun_pct']:.2f} %)  "
                  f"p99 jitter {v['jitter_p99_us']:6.0f} µs  work {v['work_mean_us']:5.0f} µs/tick")


if __name__ == "__main__":
    main()
