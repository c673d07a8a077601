"""``ohd design``: design-space exploration (issues 17, 24): ``sweep``, ``optimise``, ``show``, ``export``, ``compare``
and ``template``.

Heavy modules (numpy, dask, pymoo) are imported inside the handlers, so that building the parser stays fast."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from origami_haptics.cli._common import count
from origami_haptics.errors import OrigamiHapticsError

__all__ = ["register"]

#: Sweeps larger than this many designs ask for confirmation (--yes) after their estimate.
CONFIRM_DESIGNS = 5000
#: Seconds per design per core at the 1 mm grid over the default bounds (benchmarks/design.py, README), for the
#: estimate before a run; scaled by (1 mm / step)² (the box search refines near the boundary, a surface).
_SECONDS_PER_DESIGN_1MM = 0.5


def _levels(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        return count(text)  # raises its "is not a whole number"
    if v < 2:
        raise argparse.ArgumentTypeError(f"must be at least 2 (values per free parameter), got {v}")
    return v


def _scheduler(text: str) -> str:
    from origami_haptics.design.sweep import check_scheduler

    try:
        return check_scheduler(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _estimate(space, n: int, workers: int | None) -> str:  # noqa: ANN001 - a DesignSpace
    import os

    w = workers or os.cpu_count() or 1
    per = _SECONDS_PER_DESIGN_1MM / space.requirement.step_mm ** 2
    t = n * per / w
    when = f"{t / 3600:.1f} h" if t > 5400 else f"{t / 60:.0f} min" if t > 90 else f"{t:.0f} s"
    return (f"{n:,} designs × about {per:.2g} s per design per core ({space.requirement.step_mm:g} mm grid; measured "
            f"{_SECONDS_PER_DESIGN_1MM:g} s at 1 mm, benchmarks/design.py) on {w} workers: about {when} (designs "
            "that fail early cost far less)")


def _space(arg: str):  # noqa: ANN202 - a DesignSpace
    from origami_haptics.design.space import DesignSpace, load_space

    if arg == "default":
        return DesignSpace.default()
    if not __import__("os").path.exists(arg):  # the newcomer's first try: say how to get a space file
        raise OrigamiHapticsError(f"no design space {arg}: write the default one with 'ohd design template --output {arg}' "
                                  "and edit it, or pass 'default'")
    try:
        return load_space(arg)
    except ValueError as exc:
        raise OrigamiHapticsError(str(exc)) from None


def _runner_kw(args: argparse.Namespace) -> dict:
    return {"scheduler": args.scheduler, "n_workers": args.workers, "processes": not args.threads,
            "chunk_seconds": args.chunk_seconds, "progress": not args.quiet,
            "connect_timeout": args.scheduler_timeout}


_RESUME = "re-run the same command to resume (finished designs are kept and skipped)"


def _workers_text(d: dict) -> str:
    end = d.get("workers_at_end")
    lost = f", {d['workers'] - end} lost: {end} at the end" if end is not None and 0 < end < d["workers"] else ""
    return f"{d['workers']} workers{lost}"


def _cmd_sweep(args: argparse.Namespace) -> int:
    import dataclasses
    import sys

    from origami_haptics.design.space import Sampling
    from origami_haptics.design.sweep import run_sweep

    space = _space(args.space)
    s = space.sampling
    try:  # an option given is used as given (0 is refused by name), an option left out keeps the space's value
        sampling = Sampling(method=args.method or s.method, n=s.n if args.n is None else args.n,
                            levels=s.levels if args.levels is None else args.levels,
                            seed=s.seed if args.seed is None else args.seed)
        space = dataclasses.replace(space, sampling=sampling)
        designs = space.sample()
    except ValueError as exc:
        raise OrigamiHapticsError(str(exc)) from None
    est = _estimate(space, len(designs), args.workers)
    if not args.quiet:
        print(f"sweep of '{space.name}': {est}", file=sys.stderr)
    if len(designs) > CONFIRM_DESIGNS and not args.yes:
        if not sys.stdin.isatty():
            raise OrigamiHapticsError(f"{len(designs):,} designs is more than {CONFIRM_DESIGNS:,}: {est}; pass --yes to "
                                      "run it (or fewer: --n, --levels)")
        if input(f"run {len(designs):,} designs? [y/N] ").strip().lower() not in ("y", "yes"):
            print("not started", file=sys.stderr)
            return 1
    try:
        summary = run_sweep(space, args.out, designs=designs, **_runner_kw(args))
    except KeyboardInterrupt:
        print(f"ohd: interrupted: what finished is stored in {args.out}; {_RESUME}", file=sys.stderr)
        return 130
    except ValueError as exc:
        raise OrigamiHapticsError(str(exc)) from None
    d = summary.to_dict()
    if args.json:
        print(json.dumps(d, indent=2))
    else:
        print(f"sweep of '{space.name}' into {args.out}: {d['requested']:,} designs, {d['skipped']:,} already done, "
              f"{d['evaluated']:,} evaluated in {d['seconds']:.1f} s ({d['designs_per_second']:.2f} designs/s on "
              f"{_workers_text(d)}, {d['chunk_size']} designs per task)")
    return 0


def _cmd_optimise(args: argparse.Namespace) -> int:
    from origami_haptics.design.optimise import run_optimise

    space = _space(args.space)
    try:
        summary = run_optimise(space, args.out, generations=args.generations, population=args.population,
                               seed=args.seed, **_runner_kw(args))
    except KeyboardInterrupt:
        import sys

        print(f"ohd: interrupted: what finished is stored in {args.out}; {_RESUME} (same --seed)", file=sys.stderr)
        return 130
    except ValueError as exc:
        raise OrigamiHapticsError(str(exc)) from None
    d = summary.to_dict()
    if args.json:
        print(json.dumps(d, indent=2))
    else:
        print(f"NSGA-II on '{space.name}' into {args.out}: {d['generations']} generations, {d['evaluated']:,} designs "
              f"evaluated, {d['skipped']:,} read back, {d['seconds']:.1f} s; final front {d['front_size']} designs")
    return 0


def _fmt(row: dict, name: str) -> str:
    from origami_haptics.design.objectives import DISPLAY as _SHOW

    v = row.get(name, math.nan)
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v * _SHOW[name][0]:.4g}"


#: ``show`` options → requirement thresholds (a view over the stored numbers: nothing is evaluated again).
_THRESHOLDS = {"min_shear": "min_shear_N", "min_normal": "min_normal_N", "min_torque": "min_torque_Nmm",
               "min_speed": "min_speed_mm_s", "min_box_side": "min_box_side_mm", "max_base": "max_base_mm",
               "max_height": "max_height_mm"}


def _results(args: argparse.Namespace):  # noqa: ANN202 - a Results
    from origami_haptics.design.results import load_results

    th = {v: getattr(args, k) for k, v in _THRESHOLDS.items() if getattr(args, k, None) is not None}
    objectives = tuple(o.strip() for o in args.objectives.split(",")) if getattr(args, "objectives", None) else None
    try:
        return load_results(args.results, thresholds=th, objectives=objectives)
    except ValueError as exc:
        raise OrigamiHapticsError(str(exc)) from None


def _cmd_show(args: argparse.Namespace) -> int:
    from origami_haptics.design.results import write_best_models

    res = _results(args)
    axes = tuple(a.strip() for a in args.axes.split(",")) if args.axes else ("base_size", "box_volume")
    from origami_haptics.design.objectives import DISPLAY

    if len(axes) != 2 or any(a not in DISPLAY for a in axes):
        raise OrigamiHapticsError(f"--axes must be two objectives X,Y of {sorted(DISPLAY)}, got {args.axes!r}")
    out = Path(args.out or Path(args.results) / "show")
    models = write_best_models(res, out / "models", args.top)
    figures = []
    paper = res.paper_row()
    ref, ref_label = None, ""
    if paper is not None and paper["status"] != "ok":
        # the paper's design cannot meet this space's requirement: show it at the rotation it was built for
        import dataclasses

        from origami_haptics.design.evaluate import evaluate_design
        from origami_haptics.paper.numbers import WORKSPACE

        own = WORKSPACE["rotation_total_deg"] / 2
        sp = dataclasses.replace(res.space, requirement=dataclasses.replace(res.space.requirement, rotation_deg=own))
        ref = evaluate_design(sp, sp.paper_values())
        ref_label = f"paper's design at its own ±{own:g}°"
    if not args.no_plots:
        figures = res.save_figures(out, args.top, workspaces=not args.no_workspaces, reference=ref,
                                   reference_label=ref_label, axes=axes)
    shown = ["box_volume", "box_x", "box_y", "box_z", "min_shear", "min_normal", "min_torque", "min_speed",
             "worst_condition", "base_size", "height", "reflected_mass"]
    best = res.best(args.top)
    data = {**res.summary(), "best": best, "paper": paper, "paper_own_rotation": ref, "models": [str(p) for p in models],
            "figures": [str(p) for p in figures]}
    if args.json:
        print(json.dumps(data, indent=2, default=str))
        return 0
    from origami_haptics.design.objectives import DISPLAY as _SHOW

    s = res.summary()
    r = res.space.requirement
    lines = [f"results of '{res.space.name}' ({args.results}): {s['designs']:,} designs; "
             + ", ".join(f"{k} {v:,}" for k, v in s["status"].items()),
             f"requirement: ±{r.rotation_deg:g}° at the tactor, ≥ {r.min_shear_N:g} N shear, ≥ {r.min_normal_N:g} N "
             f"normal, ≥ {r.min_torque_Nmm:g} N·mm, ≥ {r.min_speed_mm_s:g} mm/s, "
             f"{'friction-aware' if r.friction else 'frictionless'} forces" + _size_text(r)
             + f"; feasible {s['feasible']:,}, Pareto front {s['pareto_front']:,} "
             f"(objectives {', '.join(res.space.objectives)})"]
    if s["partial"]:
        lines.append(f"PARTIAL results: {s['designs']:,} of the {s['asked']:,} designs the sweep asked for are stored; "
                     "re-run the sweep command to finish them")
    if not s["feasible"] and best:
        lines.append("no design meets the thresholds: the designs below miss them least (shortfall = largest relative "
                     "miss); change them with --min-shear ... (nothing is evaluated again)")
    lines.append("")
    head = f"{'design':<18}{'amp r':>7}" + "".join(f"{n + ' [' + _SHOW[n][1] + ']':>20}" for n in shown)
    lines.append(head)
    rows = [("paper", paper)] + ([(ref_label.replace("paper's design at its own", "paper, own"), ref)] if ref else [])
    for label, row in rows + [(b["design_id"], b) for b in best]:
        if row is None:
            continue
        amp = _amplification(res.space, row)
        lines.append(f"{label:<18}{amp:>7.3g}" + "".join(f"{_fmt(row, n):>20}" for n in shown)
                     + (f"   ({row['status']}: {row['reason']})" if row["status"] != "ok" else "")
                     + (f"   (shortfall {row['shortfall']:.0%})" if row.get("shortfall") else ""))
    lines.append("")
    lines += [f"model: {p}  (ohd run --model {p})" for p in models]
    if figures:
        lines.append("figures: " + ", ".join(str(p) for p in figures))
    print("\n".join(lines))
    return 0


def _amplification(space, row: dict) -> float:  # noqa: ANN001 - a DesignSpace
    """r of a result row: its own column when r is free, else the space's fixed value or the base model's."""
    from origami_haptics.design.space import apply_design

    v = row.get("p:transmission.rotation_amplification")
    if v is not None and not (isinstance(v, float) and math.isnan(v)):
        return float(v)
    values = {k[2:]: float(x) for k, x in row.items() if k.startswith("p:") and not (isinstance(x, float) and math.isnan(x))}
    try:
        return apply_design(space, values)[1]["transmission.rotation_amplification"]
    except ValueError:  # an invalid design (its row says why)
        return math.nan


def _size_text(r) -> str:  # noqa: ANN001 - a Requirement
    import math

    parts = ([f"box sides ≥ {r.min_box_side_mm:g} mm"] if r.min_box_side_mm > 0 else []) + \
        ([f"footprint ≤ {r.max_base_mm:g} mm"] if math.isfinite(r.max_base_mm) else []) + \
        ([f"height ≤ {r.max_height_mm:g} mm"] if math.isfinite(r.max_height_mm) else [])
    return (", " + ", ".join(parts)) if parts else ""


def _picked(args: argparse.Namespace):  # noqa: ANN202 - (Results, list of result rows)
    from origami_haptics.design.export import find_rows

    res = _results(args)
    try:
        return res, find_rows(res, args.ids)
    except ValueError as exc:
        raise OrigamiHapticsError(str(exc)) from None


def _cmd_export(args: argparse.Namespace) -> int:
    from origami_haptics.design.export import PRECISION, export_design

    res, rows = _picked(args)
    out = Path(args.out or Path(args.results) / "export")
    for row in rows:
        if row["status"] != "ok":
            raise OrigamiHapticsError(f"design {row['design_id']} did not evaluate ({row['status']}: {row['reason']}): "
                                      "nothing to export")
    paths = [export_design(res, row, out) for row in rows]
    print("rounded to " + ", ".join(f"{u}: {w}" for u, (_, w) in PRECISION.items()) + "; provenance 'design sweep "
          f"<id>, {res.space.source or res.space.name}'; the rounded design's own objectives are in <id>.design.json")
    for p in paths:
        print(f"model: {p}  (ohd run --model {p}; ohd reproduce --model {p})")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from origami_haptics.design.objectives import DISPLAY

    res, rows = _picked(args)
    names = [f"p:{p.name}" for p in res.space.free] + list(DISPLAY)
    feas = dict(zip(res.table["design_id"], res.feasible))
    if args.json:
        print(json.dumps([{**r, "feasible": bool(feas.get(r["design_id"]))} for r in rows], indent=2, default=str))
        return 0
    width = 20
    lines = [f"{'':<34}" + "".join(f"{r['design_id'][:16]:>{width}}" for r in rows)]
    for n in names:
        if n.startswith("p:"):
            from origami_haptics.design.space import parameter_unit

            unit = parameter_unit(n[2:], res.space.base)
            scale, shown = {"m": (1e3, "mm"), "rad": (180 / math.pi, "°")}.get(unit, (1.0, unit))
            cells = [f"{r.get(n, math.nan) * scale:.4g}" for r in rows]
            label = f"{n[2:].split('.', 1)[1]} [{shown}]"
        else:
            cells = [_fmt(r, n) for r in rows]
            label = f"{n} [{DISPLAY[n][1]}]"
        lines.append(f"{label:<34}" + "".join(f"{c:>{width}}" for c in cells))
    lines.append(f"{'status':<34}" + "".join(f"{r['status']:>{width}}" for r in rows))
    lines.append(f"{'meets the thresholds':<34}" + "".join(f"{'yes' if feas.get(r['design_id']) else 'no':>{width}}"
                                                          for r in rows))
    print("\n".join(lines))
    if not args.no_workspaces:
        from origami_haptics.design.plots import best_workspace_result

        out = Path(args.out or Path(args.results) / "compare")
        for r in rows:
            if r["status"] == "ok":
                figs = best_workspace_result(res, r).save_figures(out / f"design-{r['design_id']}")
                print(f"workspace of {r['design_id']}: " + ", ".join(str(f) for f in figs))
    return 0


def _cmd_refine(args: argparse.Namespace) -> int:
    import dataclasses
    import math as m

    from origami_haptics.design.evaluate import evaluate_chunk
    from origami_haptics.design.store import ResultStore

    res, rows = _picked(args)
    try:
        req = res.space.requirement
        k = max(0, round(m.log2(max(req.coarse_step_mm / args.step, 1.0))))  # the same coarse level where it can
        fine = dataclasses.replace(req, step_mm=args.step, coarse_step_mm=args.step * 2 ** k)
        space = dataclasses.replace(res.space, requirement=fine)
        out = Path(args.out or f"{args.results}-refined-{args.step:g}mm")
        store = ResultStore(out, space)
    except ValueError as exc:
        raise OrigamiHapticsError(str(exc)) from None
    values = [{k2[2:]: float(v) for k2, v in r.items() if k2.startswith("p:") and not (isinstance(v, float) and m.isnan(v))}
              for r in rows]
    new = evaluate_chunk(space, values)  # a few designs: on this process, no cluster
    store.write(new)
    store.note(asked=len(new))
    print(f"refined {len(new)} designs at {args.step:g} mm (searched from {fine.coarse_step_mm:g} mm) into {out} "
          f"(ohd design show|export {out} ...)")
    for old, r in zip(rows, new):
        print(f"  {old['design_id']}: box {_fmt(old, 'box_volume')} → {_fmt(r, 'box_volume')} cm³, min shear "
              f"{_fmt(old, 'min_shear')} → {_fmt(r, 'min_shear')} N, status {r['status']}"
              + (f" ({r['reason']})" if r["status"] != "ok" else ""))
    return 0


def _picked_opts(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("results", metavar="RESULTS", help="results folder of a sweep or optimisation")
    sp.add_argument("ids", nargs="+", metavar="ID", help="design ids (4 or more of the 16 digits; 'paper')")


def _threshold_opts(sp: argparse.ArgumentParser) -> None:
    from origami_haptics.cli._common import number

    g = sp.add_argument_group("thresholds (a view over the stored numbers: nothing is evaluated again)")
    for opt, unit in (("min-shear", "N"), ("min-normal", "N"), ("min-torque", "N·mm"), ("min-speed", "mm/s"),
                      ("min-box-side", "mm"), ("max-base", "mm"), ("max-height", "mm")):
        g.add_argument(f"--{opt}", type=number, metavar=unit, help=f"instead of the folder's ({unit})")
    g.add_argument("--objectives", metavar="A,B,..", help="objectives of the Pareto front, a leading - maximises "
                   "(e.g. -box_volume,base_size)")


def _cmd_template(args: argparse.Namespace) -> int:
    from origami_haptics.design.space import DesignSpace, space_toml

    text = space_toml(DesignSpace.default())
    if args.output:
        Path(args.output).write_text(text, encoding="utf-8")
        print(f"wrote {args.output}")
    else:
        print(text, end="")
    return 0


def _cluster_opts(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("--out", default="ohd-out/design", metavar="DIR",
                    help="results folder (Parquet parts; re-running resumes, skipping done designs)")
    sp.add_argument("--scheduler", metavar="ADDRESS", type=_scheduler,
                    help="a running Dask scheduler, [tcp://]HOST:PORT (default: a LocalCluster here)")
    sp.add_argument("--scheduler-timeout", type=float, default=30.0, metavar="S",
                    help="how long to try to reach --scheduler before giving up (default 30 s)")
    sp.add_argument("--workers", type=count, metavar="N", help="LocalCluster workers, >= 1 (default: every core)")
    sp.add_argument("--threads", action="store_true", help="LocalCluster workers as threads, not processes")
    sp.add_argument("--chunk-seconds", type=float, default=3.0, metavar="S", help="target duration of a task (3 s)")
    sp.add_argument("--quiet", action="store_true", help="no progress bar")
    sp.add_argument("--json", action="store_true", help="machine-readable output")


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's commands to the ``ohd`` parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``ohd`` parser's subcommands.
    """
    pd = sub.add_parser("design", help="design-space exploration: sweep, optimise (NSGA-II), show the Pareto front",
                        description="Explore re-dimensioned devices: a design space (TOML: parameters with bounds, "
                        "a required tactor rotation, force thresholds) is swept or optimised on Dask; results "
                        "stream to Parquet; 'show' draws the Pareto front (thresholds re-applied to the stored numbers) "
                        "and writes the best designs as model TOML files; 'export', 'compare' and 'refine' act on picked "
                        "designs. SPACE may be 'default'; 'ohd design template' prints an editable space.")
    dsub = pd.add_subparsers(dest="design_command", required=True, metavar="ACTION")
    sw = dsub.add_parser("sweep", help="evaluate a grid or Latin hypercube of designs (the paper's design first)")
    sw.add_argument("space", metavar="SPACE", help="design space TOML, or 'default'")
    sw.add_argument("--method", choices=("sobol", "lhs", "grid"),
                    help="sampling (default: the space's; sobol, scrambled, nests: a larger --n re-uses what is done)")
    sw.add_argument("--n", type=count, metavar="N", help="Sobol or Latin-hypercube designs, >= 1 (default: the space's)")
    sw.add_argument("--levels", type=_levels, metavar="K",
                    help="grid levels per free parameter, >= 2: K^d designs (default: the space's)")
    sw.add_argument("--yes", action="store_true", help=f"run a sweep of more than {CONFIRM_DESIGNS:,} designs without asking")
    sw.add_argument("--seed", type=int, help="sampling seed (default: the space's)")
    _cluster_opts(sw)
    sw.set_defaults(func=_cmd_sweep)
    op = dsub.add_parser("optimise", help="multi-objective optimisation (pymoo NSGA-II)")
    op.add_argument("space", metavar="SPACE", help="design space TOML, or 'default'")
    op.add_argument("--generations", type=int, default=20, metavar="G", help="generations (default 20)")
    op.add_argument("--population", type=int, default=40, metavar="P", help="population size (default 40)")
    op.add_argument("--seed", type=int, default=0, help="random seed (default 0; keep it to resume)")
    _cluster_opts(op)
    op.set_defaults(func=_cmd_optimise)
    sh = dsub.add_parser("show", help="Pareto front, parallel coordinates, best designs' workspaces and model files")
    sh.add_argument("results", metavar="RESULTS", help="results folder of a sweep or optimisation")
    sh.add_argument("--top", type=int, default=3, metavar="K", help="best designs to write and plot (default 3)")
    sh.add_argument("--out", metavar="DIR", help="output folder (default RESULTS/show)")
    sh.add_argument("--no-plots", action="store_true", help="no figures")
    sh.add_argument("--no-workspaces", action="store_true", help="no workspace analysis of the best designs")
    sh.add_argument("--axes", metavar="X,Y", help="objectives of the Pareto plot's axes (default base_size,box_volume)")
    sh.add_argument("--json", action="store_true", help="machine-readable output")
    _threshold_opts(sh)
    sh.set_defaults(func=_cmd_show)
    ex = dsub.add_parser("export", help="write designs as rounded model TOMLs (ohd run/reproduce --model)")
    _picked_opts(ex)
    ex.add_argument("--out", metavar="DIR", help="output folder (default RESULTS/export)")
    ex.set_defaults(func=_cmd_export)
    cp = dsub.add_parser("compare", help="designs side by side: parameters, objectives and their workspaces")
    _picked_opts(cp)
    cp.add_argument("--out", metavar="DIR", help="folder of the workspace figures (default RESULTS/compare)")
    cp.add_argument("--no-workspaces", action="store_true", help="the table only")
    cp.add_argument("--json", action="store_true", help="machine-readable output")
    _threshold_opts(cp)
    cp.set_defaults(func=_cmd_compare)
    rf = dsub.add_parser("refine", help="evaluate picked designs again on a finer grid (into a new results folder)")
    _picked_opts(rf)
    rf.add_argument("--step", type=float, default=1.0, metavar="MM", help="finest grid step [mm] (default 1)")
    rf.add_argument("--out", metavar="DIR", help="new results folder (default RESULTS-refined-<step>mm)")
    rf.set_defaults(func=_cmd_refine)
    tp = dsub.add_parser("template", help="print (or write) the default design space as an editable TOML")
    tp.add_argument("--output", metavar="FILE", help="write to FILE instead of standard output")
    tp.set_defaults(func=_cmd_template)
