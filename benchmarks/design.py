"""Design-exploration benchmark (issue 17), one command: ``python benchmarks/design.py`` (``--quick`` for a smoke run).

1. designs/s per core at the 1 mm grid: designs of the default space (±45° at the tactor) that evaluate (an
   infeasible design is refused in microseconds) evaluated in one process, warm (kernels compiled before the clock),
   by the reference path (design by design through ``workspace.poses.evaluate_poses``,
   ``evaluate_chunk(batched=False)``) and by the fast path (the coarse level of 8 designs per call, the fine levels
   through the fused kernel of ``mechanism/_batch_ik.py`` stopping at a position's first failing θ, the objectives
   over the box computed exactly only where they can be the worst, issue 24 item 8), in the same run, with a check
   that both give the same rows.
2. the speed-up of 2 Dask workers over 1 in the same run: the same designs swept on a LocalCluster of 1 and of 2
   single-threaded worker processes (clusters started and warmed before the clock starts; at most 8 designs per
   task, the last tasks smaller), three alternated pairs, medians.
3. a sweep of ``--designs`` designs (default 2,000) per requirement (±45° and ±60° at the tactor) on a 2-worker
   LocalCluster at ``--sweep-step`` mm, then the best designs re-evaluated at 1 mm, beside the paper's design (whose
   own box is at ±30°, the rotation it was built for). "Best" = the largest box among the designs that meet the
   thresholds (≥ 1 N shear, ≥ 1.5 N normal, friction-aware, and no slower than the paper's device: its worst tactor
   speed over its own box at the motors' no-load speed); when none does, the largest box overall (said so).

The machine is shared: the wall-clock figures and the speed-up depend on what else runs (the script prints the
load average before and after).
"""

from __future__ import annotations

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from origami_haptics.design import space as ds  # noqa: E402
from origami_haptics.design.evaluate import evaluate_chunk, evaluate_design  # noqa: E402
from origami_haptics.design.results import feasible_mask, load_results  # noqa: E402
from origami_haptics.design.sweep import DesignRunner, ResultStore, SweepSummary  # noqa: E402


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
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def serial_rate(space: ds.DesignSpace, designs: list[dict], *, batched: bool, chunk: int) -> dict:
    """Designs per second (wall-clock and per CPU-second) of one process evaluating ``designs`` in chunks."""
    evaluate_chunk(space, designs[:2], batched=batched)  # warm-up (compiled kernels)
    t0, c0 = time.perf_counter(), time.process_time()
    rows = []
    for k in range(0, len(designs), chunk):
        rows += evaluate_chunk(space, designs[k:k + chunk], batched=batched)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    ok = sum(r["status"] == "ok" for r in rows)
    return {"designs": len(designs), "feasible": ok, "per_s": len(designs) / wall, "per_cpu_s": len(designs) / cpu,
            "s_per_design": wall / len(designs), "batched": batched, "chunk": chunk,
            "rows": [{k: v for k, v in r.items() if k != "seconds"} for r in rows]}


def same_rows(a: list[dict], b: list[dict]) -> bool:
    """Every field of every row equal (NaN = NaN): the fast path's numbers are the reference path's."""
    def eq(x: object, y: object) -> bool:
        return (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y)) or x == y
    return len(a) == len(b) and all(ra.keys() == rb.keys() and all(eq(ra[k], rb[k]) for k in ra) for ra, rb in zip(a, b))


def cluster_rate(space: ds.DesignSpace, designs: list[dict], workers: int, chunk: int) -> tuple[float, dict]:
    """Designs/s of a LocalCluster of ``workers`` on ``designs[1:]``, and where the wall-clock went (from Dask's
    task stream): the workers' busy fraction, the wait before the first task starts and the idle tail at the end."""
    from distributed import get_task_stream

    with tempfile.TemporaryDirectory() as tmp:
        store = ResultStore(Path(tmp) / "r", space)
        with DesignRunner(space, store, n_workers=workers, chunk_size=chunk, progress=False) as run:
            client = run.client
            client.wait_for_workers(workers)
            # warm every worker (numba cache load) on a design that is not timed
            client.run(evaluate_design, space, designs[0])
            with get_task_stream(client) as ts:
                t0, w0 = time.perf_counter(), time.time()
                _, s = run.evaluate(designs[1:])
                dt, w1 = time.perf_counter() - t0, time.time()
    spans: dict[str, list[tuple[float, float]]] = {}
    for task in ts.data:
        for ss in task.get("startstops", ()):
            if ss["action"] == "compute":
                spans.setdefault(task["worker"], []).append((ss["start"], ss["stop"]))
    busy = sum(b - a for v in spans.values() for a, b in v)
    first = min((a for v in spans.values() for a, _ in v), default=w0) - w0
    ends = sorted(max(b for _, b in v) for v in spans.values())
    diag = {"busy_fraction": busy / (workers * (w1 - w0)), "first_task_s": first,
            "tail_s": (ends[-1] - ends[0]) if len(ends) > 1 else 0.0, "after_last_task_s": w1 - max(ends, default=w1),
            "tasks": sum(len(v) for v in spans.values())}
    return s.evaluated / dt, diag


def best_of(space: ds.DesignSpace, out: Path) -> dict:
    """The designs worth showing: the largest box that meets every threshold (forces and speed); the largest that
    meets the force thresholds with the speed left free (what the speed requirement costs); and, when no design meets
    every threshold, the one closest to the force thresholds among those fast enough (largest least ratio of
    min shear / threshold and min normal / threshold)."""
    res = load_results(out)
    df = res.table
    req = space.requirement
    ok = (df["status"] == "ok").to_numpy()
    vol = df["box_volume"].to_numpy(dtype=float)
    feas = feasible_mask(df, req)
    forces_only = feasible_mask(df, dataclasses.replace(req, min_speed_mm_s=0.0))
    fast = ok & (df["min_speed"].to_numpy(dtype=float) * 1e3 >= req.min_speed_mm_s)
    picks = []
    for label, mask in (("meets every threshold (forces and speed)", feas),
                        ("meets the force thresholds, speed left free", forces_only)):
        if mask.any():
            picks.append((label, int(np.flatnonzero(mask)[np.argmax(vol[mask])])))
    if not feas.any() and fast.any():
        frac = np.minimum(df["min_shear"].to_numpy(dtype=float) / max(req.min_shear_N, 1e-12),
                          df["min_normal"].to_numpy(dtype=float) / max(req.min_normal_N, 1e-12))
        i = int(np.flatnonzero(fast)[np.argmax(frac[fast])])
        picks.append((f"closest to the force thresholds at ≥ {req.min_speed_mm_s:g} mm/s ({frac[i]:.0%} of them)", i))
    return {"counts": res.summary(), "feasible": int(feas.sum()), "feasible_forces_only": int(forces_only.sum()),
            "picks": [(label, df.iloc[i].to_dict()) for label, i in picks]}


def fmt(row: dict) -> str:
    if row.get("status") != "ok":
        return f"{row.get('status')}: {row.get('reason')}"
    p = {k[2:].split(".")[-1]: v for k, v in row.items() if k.startswith("p:")}
    return (f"box {row['box_x'] * 1e3:.1f}×{row['box_y'] * 1e3:.1f}×{row['box_z'] * 1e3:.1f} mm "
            f"({row['box_volume'] * 1e6:.3f} cm³), min shear {row['min_shear']:.2f} N, min normal "
            f"{row['min_normal']:.2f} N, min torque {row['min_torque'] * 1e3:.2f} N·mm, worst cond "
            f"{row['worst_condition']:.1f}, base {row['base_size'] * 1e3:.1f} mm, height {row['height'] * 1e3:.1f} mm, "
            f"min speed {row['min_speed'] * 1e3:.0f} mm/s, reflected mass {row['reflected_mass'] * 1e3:.0f} g; "
            + ", ".join(f"{k} {v * 1e3:.2f} mm" if k not in ("rotation_amplification", "ratio") else f"{k} {v:.3g}"
                        for k, v in p.items()))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="a smoke run (few designs)")
    ap.add_argument("--designs", type=int, default=2000, help="designs per requirement in part 3 (default 2000)")
    ap.add_argument("--sweep-step", type=float, default=2.0, help="grid step of the part-3 sweeps [mm] (default 2)")
    ap.add_argument("--out", default="ohd-out/design-bench", help="results folders of part 3")
    ap.add_argument("--skip-sweeps", action="store_true", help="parts 1 and 2 only")
    ap.add_argument("--skip-rates", action="store_true", help="part 3 only")
    ap.add_argument("--rotations", default="45,60", help="tactor rotations of part 3 [deg] (default 45,60)")
    ap.add_argument("--sweep-seconds", type=float, default=600.0,
                    help="time budget of each part-3 sweep [s] (default 600; re-running resumes; 0: only report "
                         "what the results folders hold)")
    args = ap.parse_args()
    print(f"machine: {machine()}; load average {load()}")
    space = ds.DesignSpace.default()
    summary: dict = {"machine": machine()}
    if not args.skip_rates:
        n_rate = 8 if args.quick else 48
        # designs that evaluate (the paper's design is infeasible at ±45°): an LHS of the default space, infeasible
        # ones (refused in microseconds) left out so that the rates are those of real evaluations
        sample = space.sample(ds.Sampling(n=n_rate * 2, seed=7), include_paper=False)
        feas_designs = [d for d in sample if evaluate_design(space, d)["status"] == "ok"][:n_rate]
        chunk = 8
        before = serial_rate(space, feas_designs, batched=False, chunk=1)
        after = serial_rate(space, feas_designs, batched=True, chunk=chunk)
        print(f"1. one process, 1 mm grid (searched from 4 mm), ±45°, {len(feas_designs)} designs that evaluate (load "
              f"average {load()}):\n   reference path (design by design through evaluate_poses): {before['per_s']:.2f} "
              f"designs/s wall-clock, {before['per_cpu_s']:.2f} per CPU-second ({before['s_per_design']:.3f} s each)\n"
              f"   fast path (batched coarse level over {chunk} designs per call, fused reach kernel stopping at a "
              f"position's first failing θ, objectives exact only where they can be the worst): {after['per_s']:.2f} "
              f"designs/s wall-clock, {after['per_cpu_s']:.2f} per CPU-second ({after['s_per_design']:.3f} s each): "
              f"{after['per_cpu_s'] / before['per_cpu_s']:.2f}× per CPU-second; the same rows: "
              f"{'yes' if same_rows(before['rows'], after['rows']) else 'NO'}")
        ser = {k: {kk: vv for kk, vv in v.items() if kk != "rows"} for k, v in (("before", before), ("after", after))}
        # alternate 1 and 2 workers so that a change of the machine's load hits both alike; median of the pairs
        pairs = []
        for _ in range(1 if args.quick else 3):
            a, da = cluster_rate(space, feas_designs, 1, chunk)
            b, db = cluster_rate(space, feas_designs, 2, chunk)
            pairs.append((a, b))
            print(f"   1 worker {a:.2f} designs/s, 2 workers {b:.2f} designs/s: {b / a:.2f}× (load average {load()})")
            for n, d in ((1, da), (2, db)):
                print(f"     {n} worker(s): busy {d['busy_fraction']:.1%} of worker-time over {d['tasks']} tasks, first task "
                      f"after {d['first_task_s']:.2f} s, workers end {d['tail_s']:.2f} s apart, "
                      f"{d['after_last_task_s']:.2f} s from the last task's end to the rows read back")
        r1 = float(np.median([p[0] for p in pairs]))
        r2 = float(np.median([p[1] for p in pairs]))
        sp_med = float(np.median([p[1] / p[0] for p in pairs]))
        print(f"2. LocalCluster, {len(feas_designs) - 1} evaluating designs, at most {chunk} per task (guided, shrinking "
              f"at the end): 1 worker {r1:.2f} designs/s, 2 workers {r2:.2f} designs/s (medians), speed-up {sp_med:.2f}× "
              f"(median of {len(pairs)} alternated pairs)")
        summary.update({"serial": ser, "one_worker_per_s": r1, "two_workers_per_s": r2, "speedup": sp_med, "pairs": pairs})
    if not args.skip_sweeps:
        n = 40 if args.quick else args.designs
        out = Path(args.out)
        ref = dataclasses.replace(space, requirement=dataclasses.replace(space.requirement, rotation_deg=30.0))
        pr = evaluate_design(ref, ref.paper_values())
        # the gear ratio buys force with speed: a best design must be no slower than the paper's device (its worst
        # speed over its own ±30° box at 1 mm), else the largest box would come with the largest ratio for free
        speed_mm_s = math.floor(pr["min_speed"] * 1e3)
        for rot in (float(r) for r in args.rotations.split(",")):
            req = dataclasses.replace(space.requirement, rotation_deg=rot, step_mm=args.sweep_step,
                                      coarse_step_mm=max(4.0, args.sweep_step), min_speed_mm_s=speed_mm_s)
            lo_amp = rot / 30.0  # the smallest amplification that reaches ±rot with the plate's ±30°
            params = tuple(dataclasses.replace(p, low=lo_amp, high=lo_amp + 1.0)
                           if p.name == "transmission.rotation_amplification" else p for p in space.parameters)
            sp = dataclasses.replace(space, name=f"pm{rot:g}", requirement=req, parameters=params,
                                     sampling=ds.Sampling(n=n, seed=11))
            t0 = time.perf_counter()
            store = ResultStore(out / sp.name, sp)
            if args.sweep_seconds > 0:
                with DesignRunner(sp, store, n_workers=2, progress=sys.stderr.isatty()) as run:
                    _, s = run.evaluate(sp.sample(), desc=f"±{rot:g}°", max_seconds=args.sweep_seconds)
            else:  # report what the store holds
                done = store.done_ids()
                left = sum(ds.design_id(v) not in done for v in sp.sample())
                s = SweepSummary(requested=n + 1, skipped=n + 1 - left, evaluated=0, seconds=0.0, workers=0,
                                 chunk_size=0, unfinished=left)
            b = best_of(sp, out / sp.name)
            print(f"3. ±{rot:g}°: {s.requested:,} designs at {args.sweep_step:g} mm in {time.perf_counter() - t0:.0f} s "
                  f"({s.evaluated:,} evaluated now, {s.designs_per_second:.2f} designs/s, {s.unfinished:,} left unevaluated "
                  f"by the {args.sweep_seconds:g} s budget; load average {load()}); status {b['counts']['status']}")
            paper = load_results(out / sp.name).paper_row()
            print(f"   paper's design: {fmt(paper)}")
            print(f"   {b['feasible']:,} designs meet every threshold (≥ {req.min_shear_N:g} N shear, ≥ {req.min_normal_N:g} N "
                  f"normal over the box, friction-aware, ≥ {req.min_speed_mm_s:g} mm/s); {b['feasible_forces_only']:,} meet "
                  "the force thresholds with the speed left free")
            fine = dataclasses.replace(sp, requirement=dataclasses.replace(req, step_mm=1.0, coarse_step_mm=4.0))
            for label, row in b["picks"]:
                values = {k[2:]: v for k, v in row.items() if k.startswith("p:")}
                r = evaluate_design(fine, values)
                print(f"   {label}, at {args.sweep_step:g} mm: {fmt(row)}\n     the same design at 1 mm: {fmt(r)}")
                summary.setdefault(f"pm{rot:g}", []).append({"label": label, "sweep_row": row, "at_1mm": r})
        print(f"   paper's design at its own ±30°, 1 mm: {fmt(pr)}")
        summary["paper_pm30_1mm"] = pr
    print(f"load average at the end {load()}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    name = "benchmark" + ("-rates" if args.skip_sweeps else "") + ("-sweeps" if args.skip_rates else "") + ".json"
    (out / name).write_text(json.dumps(summary, indent=2, default=float), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
