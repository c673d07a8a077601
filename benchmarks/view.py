"""Does a connected browser disturb the haptic loop? The loop at 1900 Hz on the simulated pipeline, with the view
process alive throughout, in many short interleaved blocks: A, headless Chromium on about:blank (no page
connected), B, the same Chromium on the view's page (connected, drawing with software WebGL). The pairs' order is
random, so a drift of the machine's load falls on both arms alike.

    PYTHONPATH=src python benchmarks/view.py [--seconds 3] [--rounds 16] [--fifo] [--pin]

Reported:

- per arm, the pooled overrun % and the p99 jitter; per pair the differences B − A of overrun % (percentage points)
  and of p99 jitter, their mean with a 95 % confidence interval (Student t over the pairs, and a bootstrap of the
  pairs): the goal is a difference of at most 0.05 points;
- the direct cost of the view to the loop's thread, measured in the loop (``InteractiveSession.view_cost``: reading
  the page's target, the statistics, offering the frame): p50 / p99 / p99.9 / max per tick and its share of the
  526 µs period. This bounds the view's interference apart from the scheduler: a tick it can push over its deadline
  is one whose work without the view was within this cost of the period (``near_miss_pct``);
  and, tick by tick, the overruns the view's own time made (``view_made_overrun_pp``: ticks whose work was over the
  period with the view's part and within it without);
- the cost of ``ohd run --view``'s hook on a due tick (``HapticPipeline.snapshot`` and the offer);
- the load average (the machine is shared: the figures say what it gave, not what the code can do).

The finger presses 1.5 mm into the surface demo's block and twists ±20° at 0.5 Hz (contact, torsion, arrows moving),
so every frame has work in it.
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
import timeit
import urllib.request

import numpy as np

_CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
                  "--enable-unsafe-swiftshader", "--disable-background-networking", "--disable-component-update",
                  "--no-first-run", "--window-size=1280,800", "--remote-debugging-port=0"]


def _established(port: int) -> int:
    """TCP connections established to ``port`` on this machine (/proc/net/tcp): the page's WebSocket is one."""
    n = 0
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            with open(table, encoding="ascii") as fh:
                next(fh)
                for line in fh:
                    f = line.split()
                    if f[3] == "01" and int(f[1].rsplit(":", 1)[1], 16) == port:
                        n += 1
        except OSError:
            continue
    return n


class Browser:
    """Headless Chromium driven over the DevTools protocol: :meth:`goto` a URL (the view's page or about:blank)."""

    def __init__(self, exe: str, pin: list[str]) -> None:
        from websockets.sync.client import connect

        self.profile = tempfile.mkdtemp(prefix="ohd-bench-chromium-")
        self.proc = subprocess.Popen([*pin, exe, *_CHROMIUM_ARGS, f"--user-data-dir={self.profile}", "about:blank"],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        port_file = os.path.join(self.profile, "DevToolsActivePort")
        end = time.monotonic() + 30
        while not os.path.exists(port_file) and time.monotonic() < end:
            time.sleep(0.1)
        port = int(open(port_file, encoding="ascii").read().split()[0])
        pages = [p for p in json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=10).read())
                 if p.get("type") == "page"]
        self.ws = connect(pages[0]["webSocketDebuggerUrl"], max_size=2**24, open_timeout=10)
        self._id = 0

    def goto(self, url: str) -> None:
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": "Page.navigate", "params": {"url": url}}))
        while json.loads(self.ws.recv(timeout=30)).get("id") != self._id:
            pass

    def close(self) -> None:
        self.ws.close()
        self.proc.terminate()
        self.proc.wait(10)
        shutil.rmtree(self.profile, ignore_errors=True)


def _block(session, seconds: float) -> dict:  # noqa: ANN001
    """One block of ``seconds`` of the loop; its overruns, jitter, work and the view's cost per tick."""
    n = int(session.rate * seconds) + 16  # the paced loop keeps every period of a finite run
    session.view_cost = np.zeros(n)
    r = session.spec.finger_radius
    t0 = time.perf_counter()

    def twist(_rec: object) -> None:  # ±20° at 0.5 Hz, 1.5 mm deep
        a = math.radians(20) * math.sin(2 * math.pi * 0.5 * (time.perf_counter() - t0))
        session.fingers[0] = (0.0, 0.0, r - 0.0015, math.cos(a / 2), 0.0, 0.0, math.sin(a / 2))

    st = session.run(seconds, on_tick=twist)
    k = min(st.ticks, n)
    rec = session.records[-1] if session.records else None
    return {"fault": getattr(rec, "fault", None), "ticks": st.ticks, "overruns": st.overruns,
            "overrun_pct": 100.0 * st.overruns / max(st.ticks, 1),
            "jitter_p99_us": float(np.percentile(session.meter.jitter(), 99)) * 1e6,
            "work": session.meter.compute_times()[:k], "cost": session.view_cost[:k].copy()}


def _mean_ci(d: np.ndarray, rng: np.random.Generator) -> dict:
    """Mean of the paired differences with 95 % intervals: Student t, and a percentile bootstrap of the pairs."""
    from scipy import stats

    n = d.size
    out = {"n_pairs": int(n), "mean": float(d.mean()), "t95": None, "bootstrap95": None}
    if n >= 2:
        half = stats.t.ppf(0.975, n - 1) * d.std(ddof=1) / math.sqrt(n)
        out["t95"] = [float(d.mean() - half), float(d.mean() + half)]
        boot = rng.choice(d, size=(10000, n)).mean(axis=1)
        out["bootstrap95"] = [float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))]
    return out


def _hook_cost(pipe, view, fingers) -> float:  # noqa: ANN001
    """Seconds per due tick of ``ohd run --view``'s hook: a snapshot of the pipeline and the offer into the channel."""
    ch = view.frames
    q = fingers[:, 3:7]
    ch.period = 0.0  # every offer due: this times the frame path alone
    n = 2000
    try:
        return min(timeit.repeat(lambda: ch.offer(pipe.snapshot(), q), number=n, repeat=5)) / n
    finally:
        ch.period = 1.0 / 60.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="seconds per block (default 3)")
    ap.add_argument("--rounds", type=int, default=16, help="A/B pairs of blocks (default 16)")
    ap.add_argument("--fifo", action="store_true",
                    help="run the loop's thread SCHED_FIFO (needs root or CAP_SYS_NICE; children do not inherit it), "
                         "as a real-time deployment would: measures the view's own effect, not the machine's load")
    ap.add_argument("--pin", action="store_true", help="loop on CPU 0, the view and the browser on CPU 1")
    args = ap.parse_args()
    if args.fifo:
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
    browser_exe = shutil.which("chromium") or shutil.which("chromium-browser")
    pin = ["taskset", "-c", "1"] if args.pin and shutil.which("taskset") else []
    view = ViewProcess(spec, port=0)
    if args.pin:
        os.sched_setaffinity(view._proc.pid, {1})  # noqa: SLF001 - the view's process beside the browser
        os.sched_setaffinity(0, {0})
    session.view = view
    out = {"rate_hz": pipe.rate, "period_us": 1e6 / pipe.rate, "seconds_per_block": args.seconds,
           "pairs": args.rounds, "fifo": args.fifo, "pinned": args.pin, "load_average_at_start": os.getloadavg()}
    out["run_view_hook_due_tick_us"] = _hook_cost(pipe, view, session.fingers) * 1e6
    if browser_exe is None:
        print("no chromium: only the view's direct cost is measured")
    rng = np.random.default_rng(0)
    arms: dict[str, list] = {"A_no_page": [], "B_page_connected": []}
    browser = Browser(browser_exe, pin) if browser_exe else None
    page = view.url.replace("localhost", "127.0.0.1")
    connected = []
    try:
        for _ in range(args.rounds if browser else 1):
            order = ["A_no_page", "B_page_connected"] if browser is None or rng.random() < 0.5 else \
                ["B_page_connected", "A_no_page"]
            for arm in order if browser else ["A_no_page"]:
                if browser is not None:
                    browser.goto(page if arm.startswith("B") else "about:blank")
                    want = arm.startswith("B")
                    end = time.monotonic() + 30
                    while (_established(view.port) > 0) != want and time.monotonic() < end:
                        time.sleep(0.1)
                    time.sleep(3.0 if want else 1.0)  # the page drawing steadily / the socket gone
                    connected.append((arm, _established(view.port)))
                arms[arm].append(_block(session, args.seconds))
    finally:
        if browser is not None:
            browser.close()
        view.close()
    _report(out, arms, connected, rng)


def _report(out: dict, arms: dict, connected: list, rng: np.random.Generator) -> None:
    period = out["period_us"] * 1e-6
    cost = np.concatenate([b["cost"] for runs in arms.values() for b in runs])
    work = np.concatenate([b["work"] for runs in arms.values() for b in runs])
    c = np.percentile(cost, [50, 99, 99.9]) if cost.size else np.zeros(3)
    out["view_cost_us"] = {"p50": c[0] * 1e6, "p99": c[1] * 1e6, "p99.9": c[2] * 1e6,
                           "max": float(cost.max()) * 1e6 if cost.size else 0.0,
                           "mean": float(cost.mean()) * 1e6 if cost.size else 0.0,
                           "p99_share_of_period_pct": 100 * c[1] / period,
                           "mean_share_of_period_pct": 100 * float(cost.mean()) / period if cost.size else 0.0}
    # ticks within the view's p99.9 cost of the deadline: the most its direct cost could have pushed over
    out["near_miss_pct"] = 100 * float(np.mean((work > period - c[2]) & (work <= period))) if work.size else 0.0
    # overruns the view's own time made, tick by tick: over the period with it, within it without it
    out["view_made_overrun_pp"] = 100 * float(np.mean((work > period) & (work - cost <= period))) if work.size else 0.0
    for arm, runs in arms.items():
        tk = sum(b["ticks"] for b in runs)
        out[arm] = {"blocks": len(runs), "ticks": tk, "overrun_pct": 100 * sum(b["overruns"] for b in runs) / max(tk, 1),
                    "overrun_pct_per_block": [round(b["overrun_pct"], 3) for b in runs],
                    "jitter_p99_us_per_block": [round(b["jitter_p99_us"], 1) for b in runs],
                    "faults": [b["fault"] for b in runs if b["fault"]]}
    a, b = arms["A_no_page"], arms["B_page_connected"]
    if b:
        out["connections_seen"] = sorted(set(connected))
        out["diff_overrun_pp"] = _mean_ci(np.array([y["overrun_pct"] - x["overrun_pct"] for x, y in zip(a, b)]), rng)
        out["diff_jitter_p99_us"] = _mean_ci(np.array([y["jitter_p99_us"] - x["jitter_p99_us"]
                                                        for x, y in zip(a, b)]), rng)
    out["load_average_at_end"] = os.getloadavg()
    print(json.dumps(out, indent=2))
    vc = out["view_cost_us"]
    print(f"\nview's cost to the loop thread per tick: p50 {vc['p50']:.2f} µs, p99 {vc['p99']:.2f} µs, p99.9 "
          f"{vc['p99.9']:.1f} µs, max {vc['max']:.0f} µs ({vc['p99_share_of_period_pct']:.2f} % of the "
          f"{out['period_us']:.0f} µs period at p99, {vc['mean_share_of_period_pct']:.3f} % on average); ticks "
          f"within its p99.9 of the deadline: {out['near_miss_pct']:.3f} %; overruns the view's own time made "
          f"(work over the period with it, within without): {out['view_made_overrun_pp']:.4f} pp")
    print(f"ohd run --view hook on a due tick (snapshot + offer): {out['run_view_hook_due_tick_us']:.1f} µs")
    for arm in arms:
        r = out[arm]
        print(f"{arm:17s} {r['blocks']:3d} blocks, {r['ticks']:7d} ticks, overruns {r['overrun_pct']:.3f} %")
    if b:
        for key, unit in (("diff_overrun_pp", "pp"), ("diff_jitter_p99_us", "µs")):
            d = out[key]
            ci = "n/a (one pair)" if d["t95"] is None else \
                f"95 % CI t [{d['t95'][0]:+.3f}, {d['t95'][1]:+.3f}], bootstrap [{d['bootstrap95'][0]:+.3f}, " \
                f"{d['bootstrap95'][1]:+.3f}]"
            print(f"B − A {key[5:]:14s} mean {d['mean']:+.3f} {unit} over {d['n_pairs']} pairs, {ci}")
    print(f"load average at start {out['load_average_at_start'][0]:.2f}, at end {out['load_average_at_end'][0]:.2f}")


if __name__ == "__main__":
    main()
