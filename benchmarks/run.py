"""Run every benchmark and print its figures: ``python benchmarks/run.py`` (add ``--quick`` for a short run).

Single thread, as the issue's goals are stated: the BLAS/OpenMP thread counts are pinned to 1 before numpy loads.
Each figure is the median of several repeats of a timed loop; the machine is printed first.
"""

from __future__ import annotations

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402
import timeit  # noqa: E402

import numpy as np  # noqa: E402

import origami_haptics as oh  # noqa: E402


def machine() -> str:
    cpu = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, Python {platform.python_version()}, "
        f"numpy {np.__version__}"
    )


def per_call(fn, number: int, repeat: int) -> float:
    """Median seconds per call."""
    fn()  # warm up (caches, compiled kernels)
    return statistics.median(t / number for t in timeit.repeat(fn, number=number, repeat=repeat))


def kinematics(m, rep: int, quick: bool) -> None:
    """The kinematics figures (µs per call, batched rates); motor_currents is compared with 2 × jacobian, the
    bound of issue 11 (internal code passes q and J instead of re-solving)."""
    rng = np.random.default_rng(0)
    pose = np.array([0.002, -0.0015, -0.021, np.radians(10)])
    q = oh.ik(m, pose)
    wrench = np.array([0.1, -0.2, 1.0, 0.001])
    prev = pose + np.array([1e-5, -1e-5, 1e-5, 1e-4])  # a 1900 Hz step away
    n_batch = 20000 if quick else 200000
    poses = np.column_stack(
        [rng.uniform(-3e-3, 3e-3, n_batch), rng.uniform(-4e-3, 4e-3, n_batch), rng.uniform(-0.028, -0.016, n_batch),
         rng.uniform(-0.3, 0.3, n_batch)]
    )
    qs, ok = oh.ik(m, poses, return_mask=True)
    qs = qs[ok]
    n_fk = 2000 if quick else 20000
    tracker = oh.FKTracker(m, pose)
    q_home = oh.ik(m, np.array(m.limits.home_pose))  # q1 = q2 = q3 = q4: double roots
    from origami_haptics.mechanism import EncoderPose, MotorTargets

    neutral = np.array(m.limits.neutral_pose)
    half = np.array([0.0035, 0.0045, 0.0035, np.radians(30)])
    targets = MotorTargets(m, neutral - half, neutral + half)
    zero = oh.motor_angles(m, q)
    encoder = EncoderPose(m, zero, np.zeros(4), pose)
    counts = (oh.motor_angles(m, oh.ik(m, prev)) - zero) / (2 * np.pi / (m.encoder.counts_per_turn * m.gearhead.ratio))
    t_jac = per_call(lambda: oh.jacobian(m, pose), 1000, rep)
    t_cur = per_call(lambda: oh.motor_currents(m, pose, wrench), 1000, rep)
    rows = [
        ("ik, one pose", per_call(lambda: oh.ik(m, pose), 2000, rep), "µs", 10.0, "≤"),
        ("fk_track (Newton), one q", per_call(lambda: oh.fk_track(m, q, prev), 1000, rep), "µs", 30.0, "≤"),
        ("FKTracker.update, one q", per_call(lambda: tracker.update(q), 1000, rep), "µs", None, ""),
        ("fk_all, one q", per_call(lambda: oh.fk_all(m, q), 2000, rep), "µs", 3.0, "≤"),  # issue 22
        ("fk_all, symmetric home pose", per_call(lambda: oh.fk_all(m, q_home), 500, rep), "µs", None, ""),
        ("fk (device mode), one q", per_call(lambda: oh.fk(m, q), 200, rep), "µs", None, ""),
        ("jacobian, one pose", t_jac, "µs", None, ""),
        ("motor_currents, one pose", t_cur, "µs", 2e6 * t_jac, "≤ 2 × jacobian ="),
        ("motor_angles, one q", per_call(lambda: oh.motor_angles(m, q), 1000, rep), "µs", None, ""),
        ("force_capability, one pose", per_call(lambda: oh.force_capability(m, pose), 100, rep), "µs", None, ""),
        ("MotorTargets (command), one pose", per_call(lambda: targets(pose), 2000, rep), "µs", None, ""),
        ("EncoderPose.update, one reading", per_call(lambda: encoder.update(counts), 2000, rep), "µs", None, ""),
    ]
    t_ik = per_call(lambda: oh.ik(m, poses, return_mask=True), 1, rep)
    t_fk = per_call(lambda: oh.fk_all_batch(m, qs[:n_fk]), 1, max(2, rep // 2))
    print(f"machine: {machine()}")
    print(f"load average (1, 5, 15 min): {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"interpreter speed: {speed_reference():.1f} µs for sum(range(1000)) (best of 5; compare machines by it)")
    print(f"{'benchmark':<34}{'measured':>16}   goal")
    for name, t, unit, goal, rel in rows:
        g = f"{rel} {goal:.3g} {unit}" if goal else ""
        print(f"{name:<34}{t * 1e6:>13.2f} {unit}   {g}")
    print(f"{'ik batched (' + str(n_batch) + ' poses)':<34}{n_batch / t_ik:>13.3g} /s    ≥ 2e+06 /s")
    print(f"{'fk_all batched (' + str(n_fk) + ' q)':<34}{n_fk / t_fk:>13.3g} /s    ≥ 5e+04 /s")
    print(f"{'fk_all_batch, per q':<34}{t_fk / n_fk * 1e6:>13.2f} µs   ≤ 2 µs")  # issue 22


def speed_reference() -> float:
    """The interpreter's speed on this machine [µs]: ``sum(range(1000))``, best of 5 (the virtual CPUs this
    project's figures come from differ by 2-3× between machines of one kind: a figure is comparable with one taken
    on another machine only beside this number)."""
    return min(timeit.repeat("sum(range(1000))", number=2000, repeat=5)) / 2000 * 1e6


def scene_ticks(m, n: int) -> None:
    """The whole rendering tick with a scene, as the real-time loop runs it: one ``HapticPipeline.step`` (sense,
    render a plane and a kinematic box the finger presses 1 mm into, clip, command, PID, safety, write, the simulated
    device), the box at rest, then streamed at 90 Hz (an update every 21st tick, extrapolated between: the bridge's
    case), then given a new pose every tick (the worst case). Each tick timed alone, the update included: median and
    99th percentile."""
    import time

    from origami_haptics.haptics.bodies import World
    from origami_haptics.haptics.rendering import Box, Material, Plane
    from origami_haptics.sim import simulated_pipeline

    box = Box((0.0, 0.0, 0.0), (0.02, 0.02, 0.02), material=Material(stiffness=500.0))
    pipe = simulated_pipeline(m, World([Plane(), box]))
    finger = np.array([[0.0, 0.0, 0.04, 1.0, 0.0, 0.0, 0.0]])
    pose = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    pipe.set_object_pose(1, pose, None)
    for z in np.linspace(0.04, 0.027, 200):  # down to 1 mm into the box (fingertip radius 8 mm), then settle
        finger[0, 2] = z
        pipe.step(finger)
    for _ in range(1500):
        pipe.step(finger)
    # the simulated plant's own step timed inside each tick, so the tick is also reported without it (on the
    # device the plant is the hardware: the goal is for the tick without it)
    plant_tick, spent = pipe.backend.tick, [0.0]

    def timed_plant():
        a = time.perf_counter()
        plant_tick()
        spent[0] = time.perf_counter() - a

    pipe.backend.tick = timed_plant
    # the bridge's case is a 90 Hz pose stream (an update every 21st tick, the track extrapolating between); an
    # update on every tick is the worst case
    for label, every in (("static box", 0), ("box streamed at 90 Hz", 21), ("box moved each tick", 1)):
        ts, plant = np.empty(n), np.empty(n)
        for i in range(n):
            moving = every and i % every == 0
            if moving:
                pose[2] = 0.0005 * np.sin(2 * np.pi * 0.5 * pipe.t)
            a = time.perf_counter()
            if moving:
                pipe.set_object_pose(1, pose, None)
            pipe.step(finger, record=False)  # as the real-time loop steps (device/loop.py); a record: below
            ts[i] = time.perf_counter() - a
            plant[i] = spent[0]
        assert pipe.fault is None, pipe.fault
        p50, p99 = np.percentile(ts, [50, 99]) * 1e6
        q50, q99 = np.percentile(ts - plant, [50, 99]) * 1e6
        print(f"{'pipeline tick, scene, ' + label:<48}{p50:>8.1f} µs   p99 {p99:.1f} µs (the period is "
              f"{1e6 / pipe.rate:.0f} µs)")
        print(f"{'  the same without the simulated plant':<48}{q50:>8.1f} µs   p99 {q99:.1f} µs (goal p99 ≤ 40 µs)")
    # the record a hook takes now and then (the view at 30-60 Hz, the bridge's state stream at its rate)
    ts = np.empty(2000)
    for i in range(ts.size):
        a = time.perf_counter()
        pipe.snapshot()
        ts[i] = time.perf_counter() - a
    print(f"{'  a record of the tick (snapshot), when taken':<48}{np.median(ts) * 1e6:>8.1f} µs   p99 "
          f"{np.percentile(ts, 99) * 1e6:.1f} µs")
    pipe.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer repeats (for a smoke run)")
    ap.add_argument("--kinematics", action="store_true", help="only the kinematics figures")
    ap.add_argument("--all", action="store_true",
                    help="then every other benchmark of this folder, in turn: rendering, real-time loop (idle and "
                         "with two CPU hogs), the README's real-time example's first 200 ticks, live view, bridge, "
                         "design exploration")
    args = ap.parse_args()
    rep = 3 if args.quick else 7
    m = oh.default_model()
    kinematics(m, rep, args.quick)
    if args.kinematics:
        return 0
    from origami_haptics.workspace import analysis as ws

    from origami_haptics.paper.reproduce import workspace_grid

    grid = workspace_grid(args.quick)
    ws.analyse_workspace(m, ws.GridSpec.from_steps(4.0, 10.0))  # compile
    t_ws = statistics.median(timeit.repeat(lambda: ws.analyse_workspace(m, grid), number=1, repeat=1 if args.quick else 3))
    print(f"{'workspace analysis (' + format(grid.size, ',') + ' poses)':<34}{t_ws:>13.2f} s     ≤ 30 s (≥ 1e6 poses, with forces)")
    from origami_haptics.control.pipeline import PoseCommander
    from origami_haptics.sim.closed_loop import closed_loop
    from origami_haptics.experiments.bandwidth import BandwidthProtocol, run_bandwidth
    from origami_haptics.sim.plant import SimulatedPlant

    neutral = np.array(m.limits.neutral_pose)
    psi = PoseCommander(m).motor_targets(neutral)
    seconds = 2.0 if args.quick else 10.0
    ticks = np.tile(psi, (int(seconds * m.controller.rate), 1))
    closed_loop(m, SimulatedPlant(m, neutral), ticks[:10])  # compile
    t_sim = statistics.median(timeit.repeat(lambda: closed_loop(m, SimulatedPlant(m, neutral), ticks), number=1, repeat=3))
    print(f"{'simulation, PID at 1900 Hz':<34}{seconds / t_sim:>13.1f} × real time   ≥ 20 ×")
    proto = BandwidthProtocol(sweeps=1) if args.quick else BandwidthProtocol()
    t_bw = timeit.timeit(lambda: run_bandwidth(m, proto), number=1)
    runs = len(proto.dofs) * proto.sweeps * len(proto.frequencies)
    print(f"{'bandwidth protocol (' + str(runs) + ' runs)':<34}{t_bw:>13.1f} s     ≤ 60 s (4 DoF × 18 f × 3 sweeps)")
    from origami_haptics.experiments.demos import run_surface_demo

    from origami_haptics.experiments.demos import run_pick_demo

    run_surface_demo(m)
    res = run_surface_demo(m)
    print(f"{'rendering tick, surface demo':<34}{res.render_seconds / res.t.size * 1e6:>13.1f} µs    ≤ 100 µs "
          "(one finger, friction, torsion, frames)")
    run_pick_demo(m)
    res = run_pick_demo(m)
    print(f"{'rendering tick, pick demo':<34}{res.render_seconds / res.t.size * 1e6:>13.1f} µs    ≤ 100 µs "
          "(two fingers + the dynamic block, frames)")
    scene_ticks(m, 2000 if args.quick else 10000)
    import trimesh

    from origami_haptics.haptics.rendering import FingerContact, Material, Mesh, Scene

    tm = trimesh.creation.box(extents=(0.12, 0.12, 0.04))
    tm.apply_translation((0, 0, -0.02))
    fc = FingerContact(Scene((Mesh(tm.vertices, tm.faces, Material()),)), [0.0, 0.0, 0.03])
    p_in, R_f = np.array([0.001, 0.002, 0.006]), np.eye(3)
    fc.update(p_in, R_f)
    print(f"{'rendering tick, 12-triangle mesh':<34}{per_call(lambda: fc.update(p_in, R_f), 2000, rep) * 1e6:>13.1f} µs")
    from origami_haptics.device.device import Device, SimulatedBackend
    from origami_haptics.device.loop import RealTimeLoop

    def loop_figures(model, seconds, label):
        from origami_haptics.control.safety import SafetyLimits

        # the wall-clock gap rule off: this measures the rate the normal scheduler gives (it would trip otherwise)
        dev = Device(model, SimulatedBackend(model), safety=SafetyLimits(max_gap=float("inf"))).open()
        dev.home()
        dev.enable()
        neutral_m = np.array(model.limits.neutral_pose)
        dev.command_pose(neutral_m)  # warm up (first calls compile) before the clock starts
        dev.step()
        stats = RealTimeLoop(dev, lambda d, t: d.command_pose(neutral_m), max_missed=10**9).run(seconds)
        dev.close()
        print(f"{label:<34}{stats.rate:>13.1f} Hz    {model.controller.rate:.0f} Hz; overruns "
              f"{stats.overruns / stats.ticks:.2%} (≤ 0.1 %), jitter p50 {stats.jitter_p50 * 1e6:.0f} µs, "
              f"p99 {stats.jitter_p99 * 1e6:.0f} µs (≤ 100 µs), max {stats.jitter_max * 1e6:.0f} µs, "
              f"tick compute max {stats.max_compute * 1e6:.0f} µs")

    loop_figures(m, 2.0 if args.quick else 10.0, "real-time loop, sim backend")
    loop_figures(oh.model_from_dict({"controller": {"rate": 4000.0}}), 2.0 if args.quick else 10.0,
                 "real-time loop at 4 kHz (stretch)")

    # the whole haptic tick in the loop, through the one pipeline: a scene rendered for a replayed finger, the
    # pipeline (clip, skin model, rate limit, projection, IK, PID, safety), the simulated device, the log
    import tempfile

    from origami_haptics.control.safety import SafetyLimits
    from origami_haptics.device.runlog_process import ProcessRunLogger
    from origami_haptics.device.trackers import ReplayTracker, TrackedFinger
    from origami_haptics.haptics.bodies import World
    from origami_haptics.haptics.rendering import Plane

    secs = 2.0 if args.quick else 10.0
    with tempfile.TemporaryDirectory() as tmp:
        tt = np.arange(0.0, secs + 0.5, 0.01)
        zf = 0.012 - 0.006 * np.minimum(tt, 1.0) + 0.001 * np.sin(2 * np.pi * tt)
        csv_path = Path(tmp) / "finger.csv"
        csv_path.write_text("\n".join(f"{a:.4f},{0.003 * np.sin(a):.6f},0,{b:.6f},1,0,0,0" for a, b in zip(tt, zf)))
        src = TrackedFinger(ReplayTracker(csv_path))
        dev = Device(m, SimulatedBackend(m, start_pose=neutral, fingerpad_rest=neutral), world=World([Plane()]),
                     safety=SafetyLimits(max_gap=float("inf"))).open()
        dev.home(neutral)
        dev.enable()
        dev.step(src(dev, 0.0), 0.0)
        with ProcessRunLogger(Path(tmp) / "log", RealTimeLoop.LOG_COLUMNS) as log:
            st = RealTimeLoop(dev, src, logger=log, max_missed=10**9).run(secs)
        dev.close()
    print(f"{'loop with rendering + log, 1900 Hz':<34}{st.rate:>13.1f} Hz    overruns {st.overruns / st.ticks:.2%} "
          f"(≤ 0.1 %), jitter p99 {st.jitter_p99 * 1e6:.0f} µs, max gap {st.max_gap * 1e3:.2f} ms, "
          f"tick compute max {st.max_compute * 1e6:.0f} µs (normal scheduler; SCHED_FIFO: benchmarks/realtime.py)")

    # per-tick compute, part by part (median of many calls)
    dev = Device(m, SimulatedBackend(m)).open()
    dev.home()
    dev.enable()
    n = 2000 if args.quick else 20000
    meas = dev.motor_angles_measured()
    dev.command_pose(neutral)
    parts = {
        "pipeline tick (sense, command, PID, safety, write)": lambda: dev.step(record=False),
        "command (rate limit, projection, IK, four-bar, PID)": lambda: dev._command(0.0),
        "control (PID)": lambda: dev.pid.update(dev._motor_target, meas, dev._ff),
        "encoders → pose (four-bar⁻¹ + FK)": dev.read_pose,
        "simulated plant, one tick": lambda: dev.backend.tick(),
    }
    for name, fn in parts.items():
        print(f"{'  tick: ' + name:<48}{per_call(fn, n, rep) * 1e6:>8.1f} µs")
    dev.close()
    try:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
        from tests.standins import build

        from origami_haptics.device.s826 import S826Backend

        with tempfile.TemporaryDirectory() as tmp:
            lib = build(Path(tmp))["s826"]
            be = S826Backend(m, library=lib)
            be.open()
            cur = np.array([0.01, -0.02, 0.03, 0.0])
            io = per_call(lambda: (be.write_currents(cur), be.read_counts(), be.feed_watchdog(), be.tick()), n, rep)
            be.close()
        print(f"{'  tick: 826 driver I/O (stand-in library)':<48}{io * 1e6:>8.1f} µs   (ctypes overhead; "
              "the board's own PCIe access time comes on top)")
    except (RuntimeError, OSError, ImportError) as exc:
        print(f"  826 driver I/O: not measured ({exc})")
    if args.all:
        return run_others(args.quick)
    return 0


#: The other benchmark scripts and their arguments (quick, full): each prints its own figures and machine.
OTHERS = {
    "rendering.py": (["--quick"], []),
    "realtime.py": (["--seconds", "2"], ["--seconds", "5"]),
    "first_ticks.py": (["--runs", "2"], ["--runs", "5"]),
    "view.py": (["--seconds", "2", "--rounds", "1", "--fifo"], ["--fifo"]),
    "bridge.py": (["--quick"], []),
    "design.py": (["--quick"], []),
}


def run_others(quick: bool) -> int:
    """Run every other benchmark script of this folder in its own process (they start clusters, servers and
    real-time threads of their own); return the number of scripts that failed."""
    import subprocess

    here = Path(__file__).resolve().parent
    failed = 0
    for name, (q, full) in OTHERS.items():
        if not (here / name).exists():
            continue
        print(f"\n=== benchmarks/{name} {' '.join(q if quick else full)}", flush=True)
        r = subprocess.run([sys.executable, str(here / name), *(q if quick else full)])
        failed += r.returncode != 0
    return failed


if __name__ == "__main__":
    sys.exit(main())
