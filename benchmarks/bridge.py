"""Bridge benchmark (short): round trip app → haptic loop → app on loopback, and the 1900 Hz loop's overruns idle,
with a 90 Hz client and with a client flooding at 10 kHz, in one run, on the simulated device.

    PYTHONPATH=src python benchmarks/bridge.py [--seconds 5] [--realtime] [--ohd-run] [--json]

The server runs in this process (the loop thread, with the receiver and sender threads that join it to the network
process) and its network process (WebSockets, limits, checks, state stream); every client runs in its own process,
as an application would.

Round trip: a ``ping`` that the network process hands to the loop, the loop sees on its next tick and answers
through the network process (``pong``), timed by the client: what an application waits between sending a command
and knowing the loop has it. Overruns: ticks that ended after the next tick's deadline (the loop then starts late,
it does not catch up); also the ticks per second achieved, the longest gap between tick starts, the tick's own
compute time (wall time from its start to its end, so it includes preemption by other processes) and the CPU use of
the loop's process and of the network process, so that a machine busy with other work can be told from a slow tick.
Every phase renders the same scene: a finger pressing 1 mm into a kinematic box.

The round trip is timed again with the C client of examples/bridge/ (plain sockets, one thread, no Python on the
application's side) and with its C# client (the Unity one, on Mono; where mcs or csc and mono are installed), each
against a fresh server, pinging every 3 ms while it streams a box's pose at 90 Hz: what a native application
(Unity, C++) waits, without the Python client's own threads; with the state messages per second each client got
(all three ask for 90) and the loop's overruns while it ran.

Where the time goes: the server stamps every ping (received by the network process, seen by the loop, pong task
started, pong written) and the client its send and its pong's arrival, all on time.perf_counter (CLOCK_MONOTONIC,
one clock for every process on Linux); the parts are printed. The round trip is also timed first with no scene, when
the loop ticks without stepping a pipeline (~20 µs a tick instead of ~0.3 ms): the difference is what the tick
itself adds (on average half a period of waiting for the next tick, then the tick).

``--realtime``: the loop thread asks for SCHED_FIFO 80 on a CPU of its own (``ohd bridge --realtime``); the
network process, the clients and anything else on the machine stay on the normal scheduler.

``--ohd-run``: also ``ohd run --bridge``'s loop (device.loop.RealTimeLoop driving the run's device with the bridge's
tick hook, no log), with the same 90 Hz application, alternately with RealTimeLoop's default spin (the last 1 ms
before each deadline busy-waited, holding the GIL) and with the loop sleeping to each deadline (what ``ohd run
--bridge`` does), twice each; also the state messages per second the application got (it asks for 90): a loop that
never sleeps starves the sender thread, which builds the states, of the GIL.

Phases: idle = the loop rendering, the network all but silent (a 1 Hz state stream, a heartbeat every 0.67 s);
client_90hz = an application streaming the box's pose at 90 Hz and receiving states at 90 Hz; + flood = and a
second connection sending heartbeats at the flood rate (the rate limit drops most of them unparsed), from a
process at the lowest CPU priority (nice 19), so that the flood reaches the server as it would from another machine
instead of by taking one of the two cores.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import sys
import time

import numpy as np


def _scene(c) -> None:  # noqa: ANN001 - a Client
    c.send_scene([{"id": "ground", "type": "plane"},
                  {"id": "box", "type": "box", "motion": "kinematic", "centre": [0, 0, 0.0],
                   "half_extents": [0.02, 0.02, 0.02], "stiffness": 500.0}])
    c.send_fingers([[0.0, 0.0, 0.04, 1, 0, 0, 0]])
    time.sleep(0.05)
    c.send_fingers([[0.0, 0.0, 0.027, 1, 0, 0, 0]])  # 1 mm into the box


def _pings(c, n: int) -> tuple[list, list]:  # noqa: ANN001 - a Client
    rtt, stamps = [], []
    for _ in range(n):
        pid, t0 = c._next_ping, time.perf_counter()  # the id the next ping gets, and when it leaves
        rtt.append(c.ping())
        stamps.append((pid, t0, t0 + rtt[-1]))
        time.sleep(0.003)
    return rtt, stamps


def _pinger(address: str, pings: int, out) -> None:  # noqa: ANN001
    from origami_haptics.bridge.client import Client

    with Client(address, rate=1.0, heartbeat=2.0) as c:  # no scene: the loop ticks without a pipeline to step
        out.put(_pings(c, pings))


def _bobbing(c):  # noqa: ANN001, ANN202 - a Client; (halt event, thread)
    """The application's frame loop, in a thread: the box bobbing 0.5 mm under the finger, at 90 Hz."""
    import threading

    halt = threading.Event()

    def frames() -> None:
        t0 = time.perf_counter()
        w = 2 * np.pi * 0.5
        while not halt.is_set():
            t = time.perf_counter() - t0
            c.send_pose("box", [0, 0, 0.0005 * np.sin(w * t), 1, 0, 0, 0],
                        velocity=[0, 0, 0.0005 * w * np.cos(w * t), 0, 0, 0], t=t)
            time.sleep(1 / 90)

    th = threading.Thread(target=frames, daemon=True)
    th.start()
    return halt, th


def _quiet_app(address: str, stop, ready) -> None:  # noqa: ANN001 - multiprocessing events
    from origami_haptics.bridge.client import Client

    with Client(address, rate=1.0, heartbeat=2.0) as c:
        _scene(c)
        ready.set()
        stop.wait(600)


def _app_90hz(address: str, stop, ready, pings: int, out) -> None:  # noqa: ANN001
    from origami_haptics.bridge.client import Client

    with Client(address, rate=90.0, heartbeat=0.25) as c:
        _scene(c)
        halt, th = _bobbing(c)
        time.sleep(0.7)
        ready.set()
        seq0, t0 = c.state()["seq"], time.perf_counter()  # the connection's state count: states it was sent
        rtt, stamps = _pings(c, pings)
        out.put(("rtt", rtt))
        out.put(("stamps", stamps))
        out.put(("states_per_s", (c.state()["seq"] - seq0) / (time.perf_counter() - t0)))
        stop.wait(600)
        rtt = []
        for _ in range(min(pings, 200)):  # again, while the flood runs
            try:
                rtt.append(c.ping(timeout=1.0))
            except Exception:  # noqa: BLE001 - a lost pong: counted by its absence
                pass
            time.sleep(0.003)
        out.put(("rtt_flood", rtt))
        halt.set()
        th.join(1.0)


def _flooder(address: str, stop, rate: float, out) -> None:  # noqa: ANN001
    from origami_haptics.bridge.client import Client

    # lowest CPU priority: the flood should reach the server as from another machine, not by taking its cores
    os.nice(19)

    c = Client(address, rate=1.0, auto_heartbeat=False).connect()
    frame = json.dumps({"type": "heartbeat"})
    sent, t0 = 0, time.perf_counter()
    nxt = t0
    while not stop.is_set():
        try:
            c.send_raw(frame)
        except Exception:  # noqa: BLE001 - dropped by the server: stop flooding
            break
        sent += 1
        nxt += 1.0 / rate
        d = nxt - time.perf_counter()
        if d > 0:
            time.sleep(d)
    out.put(("flood", sent / (time.perf_counter() - t0)))
    c.close()


def _run_app(address: str, q, seconds: float) -> None:  # noqa: ANN001
    """A 90 Hz application against ``ohd run --bridge``'s loop: the bobbing box, then pings for ``seconds``."""
    from origami_haptics.bridge.client import Client

    with Client(address, rate=90.0, heartbeat=0.25) as c:
        _scene(c)
        halt, th = _bobbing(c)
        time.sleep(0.5)
        rtt, end = [], time.perf_counter() + seconds
        seq0, t0 = c.state()["seq"], time.perf_counter()
        while time.perf_counter() < end:
            try:
                rtt.append(c.ping())
            except Exception:  # noqa: BLE001 - a lost pong: counted by its absence
                pass
            time.sleep(0.003)
        states_per_s = (c.state()["seq"] - seq0) / (time.perf_counter() - t0)
        halt.set()
        q.put((rtt, states_per_s))


def _ohd_run(ctx, spin: float, seconds: float) -> dict:  # noqa: ANN001
    """``ohd run --bridge``'s loop (device.loop.RealTimeLoop + bridge.run.RunBridge on the simulated device, as the
    command wires them, without the log) with a 90 Hz application, its last ``spin`` seconds before each deadline
    spun (RealTimeLoop's default 1 ms) or slept (0: what ohd run --bridge uses)."""
    import math

    from origami_haptics.bridge.run import RunBridge
    from origami_haptics.control.safety import SafetyLimits
    from origami_haptics.device.device import Device, make_backend
    from origami_haptics.device.loop import RealTimeLoop
    from origami_haptics.haptics.rendering import Scene
    from origami_haptics.model.params import default_model

    m = default_model()
    n = np.array(m.limits.neutral_pose)
    dev = Device(m, make_backend("sim", m, fingerpad_rest=n, start_pose=n), world=Scene(()),
                 safety=SafetyLimits(max_gap=math.inf))  # a loaded desktop would trip the 5 ms gap rule
    q = ctx.Queue()
    with dev:
        dev.home(n)
        dev.enable()
        br = RunBridge(dev, port=0)
        br.start()
        try:
            app = ctx.Process(target=_run_app, args=(br.address, q, seconds), daemon=True)
            app.start()
            st = RealTimeLoop(dev, br.wrap(None), spin=spin, max_missed=10 ** 9).run(seconds + 3.0)
            rtt, states_per_s = q.get(timeout=600)
            app.join(10)
        finally:
            br.close()
    return {"spin_ms": spin * 1e3, "ticks_per_s": st.rate, "overruns": st.overruns,
            "overrun_percent": 100.0 * st.overruns / max(st.ticks, 1), "max_gap_ms": st.max_gap * 1e3,
            "round_trip_ms": _pcts(rtt), "states_per_s": states_per_s}


def _phase(server, seconds: float) -> dict:  # noqa: ANN001
    st = server.core.stats
    t0, o0 = st.ticks, st.overruns
    st.max_gap = 0.0
    st.reset_compute()
    start, cpu0, net0 = time.perf_counter(), time.process_time(), _cpu_seconds(server.network_pid)
    time.sleep(seconds)
    dt = time.perf_counter() - start
    cpu = (time.process_time() - cpu0) / dt
    net = (_cpu_seconds(server.network_pid) - net0) / dt
    ticks, over = st.ticks - t0, st.overruns - o0
    c = st.compute_percentiles()
    return {"seconds": dt, "ticks_per_s": ticks / dt, "overruns": over, "overrun_percent": 100.0 * over / max(ticks, 1),
            "max_gap_ms": st.max_gap * 1e3, "tick_compute_p50_us": c[0] * 1e6, "tick_compute_p99_us": c[1] * 1e6,
            "server_cpu_percent": 100.0 * cpu, "network_cpu_percent": 100.0 * net}


def _example_client_round_trip(lang: str, pings: int) -> dict:
    """The round trip as a native application sees it: an example client of examples/bridge/ against a fresh
    server, pinging every 3 ms while it streams a box's pose at 90 Hz; {} without its compiler.

    ``lang`` "c": bridge_client.c (plain sockets, one thread, TCP_NODELAY), built with cc. "csharp":
    OrigamiBridgeClient.cs (the Unity client; WebSocket.CreateFromStream on a TCP_NODELAY socket, async receive
    loop on the thread pool), built with mcs (or csc) and run on Mono. Also the state messages per second the
    client got while it streamed (it asks for 90) and the loop's overruns during the client's run."""
    import re
    import shutil
    import subprocess
    import tempfile
    from pathlib import Path

    from origami_haptics.bridge.simulated import serve_simulated

    src = Path(__file__).resolve().parent.parent / "examples" / "bridge"
    with tempfile.TemporaryDirectory() as d:
        if lang == "c":
            cc = shutil.which("cc") or shutil.which("gcc")
            if cc is None:
                return {}
            exe = str(Path(d) / "bridge_client")
            build = [cc, "-std=c99", "-O2", "-o", exe, str(src / "bridge_client.c")]
        else:
            csc, mono = shutil.which("mcs") or shutil.which("csc"), shutil.which("mono")
            if csc is None or mono is None:
                return {}
            exe = str(Path(d) / "OrigamiBridgeClient.exe")
            build = [csc, "-optimize+", f"-out:{exe}", str(src / "OrigamiBridgeClient.cs")]
        subprocess.run(build, check=True, capture_output=True)
        server = serve_simulated(port=0)
        try:
            host, port = server.address.removeprefix("ws://").rsplit(":", 1)
            cmd = [exe, host, port, str(pings)] if lang == "c" else [mono, exe, server.address, str(pings)]
            st = server.core.stats
            t0, o0 = st.ticks, st.overruns
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
            ticks, over = st.ticks - t0, st.overruns - o0
        finally:
            server.stop()
    m = re.search(r"round trip: n (\d+) p50 ([\d.]+) ms p99 ([\d.]+) ms max ([\d.]+) ms", r.stdout)
    if m is None:
        return {"error": (r.stdout + r.stderr)[-400:]}
    out = {"n": int(m.group(1)), "p50": float(m.group(2)), "p99": float(m.group(3)), "max": float(m.group(4)),
           "overruns": over, "overrun_percent": 100.0 * over / max(ticks, 1)}
    s = re.search(r"states: \d+ in [\d.]+ s: ([\d.]+)/s \(asked for (\d+)\)", r.stdout)
    if s is not None:
        out["states_per_s"], out["states_asked"] = float(s.group(1)), int(s.group(2))
    return out


def _cpu_seconds(pid: int | None) -> float:
    """CPU time (user + system) of a process so far [s], from /proc (Linux); NaN elsewhere."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, TypeError):
        return float("nan")


def _pcts(v: list) -> dict:
    a = np.array(v) * 1e3
    return {"n": int(a.size), "p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max())} if a.size else {"n": 0}


def _parts(stamps: list, trace: list) -> dict:
    """Where a round trip's time goes: client stamps (id, sent, pong received) against the server's trace (id,
    received, seen by the loop, pong task started, pong written); time.perf_counter is CLOCK_MONOTONIC, one clock
    for every process on Linux."""
    srv = {row[0]: row[1:] for row in trace}
    parts: dict = {k: [] for k in ("client_to_server", "waiting_for_the_loop", "loop_to_network_process",
                                   "writing_the_pong", "server_to_client")}
    for pid, sent, back in stamps:
        if pid not in srv:
            continue
        recv, seen, started, written = srv[pid]
        for k, v in zip(parts, (recv - sent, seen - recv, started - seen, written - started, back - written)):
            parts[k].append(v)
    return {k: _pcts(v) for k, v in parts.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="length of each phase [s]")
    ap.add_argument("--pings", type=int, default=500, help="round trips to time")
    ap.add_argument("--flood-rate", type=float, default=10_000.0, help="messages/s of the flooding client")
    ap.add_argument("--ohd-run", action="store_true",
                    help="also ohd run --bridge's loop with a 90 Hz client, spinning (1 ms) vs sleeping to deadlines")
    ap.add_argument("--realtime", action="store_true",
                    help="the loop thread on SCHED_FIFO 80 with a CPU of its own (ohd bridge --realtime)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    from origami_haptics.bridge.simulated import serve_simulated

    ctx = mp.get_context("spawn")  # no fork of a process whose threads hold locks
    setup = None
    if args.realtime:
        from origami_haptics.device.loop import realtime

        def setup() -> object:
            return realtime(80, -1)

    server = serve_simulated(port=0, loop_setup=setup)
    out: dict = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
                 "loop_rate_hz": server.core.rate,
                 "loop_thread": server.loop_report.to_dict() if server.loop_report is not None else "normal scheduler"}
    q = ctx.Queue()
    procs = []
    try:
        # first, before any scene: the loop ticks without stepping a pipeline (~20 µs a tick instead of ~0.3 ms):
        # the round trip's difference to the one below is what the loop's tick adds to it
        server.trace(True)
        p = ctx.Process(target=_pinger, args=(server.address, args.pings, q), daemon=True)
        p.start()
        rtt0, stamps0 = q.get(timeout=600)
        p.join(10)
        out["round_trip_no_pipeline_ms"] = _pcts(rtt0)
        out["round_trip_no_pipeline_parts_ms"] = _parts(stamps0, server.trace(False))
        time.sleep(0.3)

        stop, ready = ctx.Event(), ctx.Event()
        p = ctx.Process(target=_quiet_app, args=(server.address, stop, ready), daemon=True)
        p.start()
        ready.wait(120)
        time.sleep(0.7)  # past the soft start
        out["idle"] = _phase(server, args.seconds)
        stop.set()
        p.join(10)
        time.sleep(0.3)

        stop, ready = ctx.Event(), ctx.Event()
        app = ctx.Process(target=_app_90hz, args=(server.address, stop, ready, args.pings, q), daemon=True)
        app.start()
        procs.append(app)
        server.trace(True)  # stamps of every ping through the server (perf_counter: one clock for all processes)
        ready.wait(120)
        out["client_90hz"] = _phase(server, args.seconds)
        kind, rtt = q.get(timeout=600)
        out["round_trip_ms"] = _pcts(rtt)
        kind, stamps = q.get(timeout=600)
        out["round_trip_parts_ms"] = _parts(stamps, server.trace(False))
        kind, out["client_90hz"]["states_per_s"] = q.get(timeout=600)

        fstop = ctx.Event()
        fl = ctx.Process(target=_flooder, args=(server.address, fstop, args.flood_rate, q), daemon=True)
        fl.start()
        procs.append(fl)
        n_lim = server.counts["rate_limited"]
        time.sleep(0.5)
        out["client_90hz_plus_flood"] = _phase(server, args.seconds)
        stop.set()  # the app pings again while the flood goes on
        res = dict([q.get(timeout=600)])
        fstop.set()
        res.update(dict([q.get(timeout=600)]))
        out["round_trip_during_flood_ms"] = _pcts(res.get("rtt_flood", []))
        out["client_90hz_plus_flood"]["flood_sent_per_s"] = res.get("flood", float("nan"))
        out["client_90hz_plus_flood"]["flood_dropped"] = server.counts["rate_limited"] - n_lim
    finally:
        for p in procs:
            p.join(10)
        server.stop()
    out["round_trip_c_client_ms"] = _example_client_round_trip("c", args.pings)
    out["round_trip_csharp_client_ms"] = _example_client_round_trip("csharp", args.pings)
    if args.ohd_run:
        from origami_haptics.bridge.simulated import simulated_core, warm_up

        warm_up(simulated_core())
        out["ohd_run_bridge"] = [_ohd_run(ctx, spin, args.seconds) for spin in (1e-3, 0.0, 1e-3, 0.0)]
    out["load_average_1min"] = os.getloadavg()[0]
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    rt, rf, r0 = out["round_trip_ms"], out["round_trip_during_flood_ms"], out["round_trip_no_pipeline_ms"]
    print(f"machine: {out['machine']}; load average {out['load_average_1min']:.1f} (1 min); loop thread: "
          f"{out['loop_thread']}")
    print(f"round trip app → loop → app on loopback ({rt['n']} pings): p50 {rt['p50']:.2f} ms, p99 {rt['p99']:.2f} ms, "
          f"max {rt['max']:.2f} ms; states {out['client_90hz']['states_per_s']:.0f}/s (asked for 90)")
    if rf["n"]:
        print(f"  during the flood ({rf['n']} pongs): p50 {rf['p50']:.2f} ms, p99 {rf['p99']:.2f} ms")
    for key, name in (("round_trip_c_client_ms", "the C client (examples/bridge/bridge_client.c"),
                      ("round_trip_csharp_client_ms", "the C# client (examples/bridge/OrigamiBridgeClient.cs, Mono")):
        rc = out[key]
        if rc.get("n"):
            print(f"  with {name}, {rc['n']} pings): p50 {rc['p50']:.2f} ms, p99 {rc['p99']:.2f} ms, "
                  f"max {rc['max']:.2f} ms; states {rc.get('states_per_s', float('nan')):.0f}/s (asked for "
                  f"{rc.get('states_asked', 90)}); overruns {rc['overrun_percent']:.2f} % during its run")
        elif rc:
            print(f"  with {name}): failed: {rc.get('error')}")
    for k, v in out["round_trip_parts_ms"].items():
        if v["n"]:
            print(f"  {k.replace('_', ' '):<26} p50 {v['p50']:.3f} ms, p99 {v['p99']:.3f} ms, max {v['max']:.3f} ms")
    print(f"the same with the loop not stepping a pipeline (no scene yet; {r0['n']} pings): p50 {r0['p50']:.2f} ms, "
          f"p99 {r0['p99']:.2f} ms, max {r0['max']:.2f} ms")
    for k, v in out["round_trip_no_pipeline_parts_ms"].items():
        if v["n"]:
            print(f"  {k.replace('_', ' '):<26} p50 {v['p50']:.3f} ms, p99 {v['p99']:.3f} ms, max {v['max']:.3f} ms")
    print(f"{'phase':<24}{'ticks/s':>9}{'overruns':>10}{'%':>7}{'max gap ms':>12}{'tick p50 µs':>13}{'p99 µs':>9}"
          f"{'loop proc CPU %':>17}{'net proc CPU %':>16}")
    for k in ("idle", "client_90hz", "client_90hz_plus_flood"):
        p = out[k]
        print(f"{k:<24}{p['ticks_per_s']:>9.0f}{p['overruns']:>10d}{p['overrun_percent']:>7.2f}{p['max_gap_ms']:>12.2f}"
              f"{p['tick_compute_p50_us']:>13.0f}{p['tick_compute_p99_us']:>9.0f}{p['server_cpu_percent']:>17.0f}"
              f"{p['network_cpu_percent']:>16.0f}")
    f = out["client_90hz_plus_flood"]
    print(f"flood: {f['flood_sent_per_s']:.0f} messages/s sent, {f['flood_dropped']} dropped unparsed by the rate limit")
    for r in out.get("ohd_run_bridge", []):
        rt = r["round_trip_ms"]
        print(f"ohd run --bridge, 90 Hz client, spin {r['spin_ms']:.0f} ms: {r['ticks_per_s']:.0f} ticks/s, "
              f"{r['overrun_percent']:.1f} % overruns, max gap {r['max_gap_ms']:.1f} ms; round trip p50 "
              f"{rt.get('p50', float('nan')):.2f} ms, p99 {rt.get('p99', float('nan')):.2f} ms ({rt['n']} pings); "
              f"states {r['states_per_s']:.0f}/s (asked for 90)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
