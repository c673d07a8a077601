"""``ohd design``: design-space exploration (issue 17): ``sweep``, ``optimise``, ``show`` and ``template``.

Heavy modules (numpy, dask, pymoo) are imported inside the handlers, so that building the parser stays fast."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from origami_haptics.errors import OrigamiHapticsError

__all__ = ["register"]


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
            "chunk_seconds": args.chunk_seconds, "progress": not args.quiet}


def _cmd_sweep(args: argparse.Namespace) -> int:
    import dataclasses

    from origami_haptics.design.space import Sampling
    from origami_haptics.design.sweep import run_sweep

    space = _space(args.space)
    s = space.sampling
    try:
        sampling = Sampling(method=args.method or s.method, n=args.n or s.n, levels=args.levels or s.levels,
                            seed=s.seed if args.seed is None else args.seed)
        space = dataclasses.replace(space, sampling=sampling)
        summary = run_sweep(space, args.out, **_runner_kw(args))
    except ValueError as exc:
        raise OrigamiHapticsError(str(exc)) from None
    d = summary.to_dict()
    if args.json:
        print(json.dumps(d, indent=2))
    else:
        print(f"sweep of '{space.name}' into {args.out}: {d['requested']:,} designs, {d['skipped']:,} already done, "
              f"{d['evaluated']:,} evaluated in {d['seconds']:.1f} s ({d['designs_per_second']:.2f} designs/s on "
              f"{d['workers']} workers, {d['chunk_size']} designs per task)")
    return 0


def _cmd_optimise(args: argparse.Namespace) -> int:
    from origami_haptics.design.optimise import run_optimise

    space = _space(args.space)
    try:
        summary = run_optimise(space, args.out, generations=args.generations, population=args.population,
                               seed=args.seed, **_runner_kw(args))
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


def _cmd_show(args: argparse.Namespace) -> int:
    from origami_haptics.design.results import load_results, write_best_models

    try:
        res = load_results(args.results)
    except ValueError as exc:
        raise OrigamiHapticsError(str(exc)) from None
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
                                   reference_label=ref_label)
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
             f"{'friction-aware' if r.friction else 'frictionless'} forces; feasible {s['feasible']:,}, Pareto front {s['pareto_front']:,} "
             f"(objectives {', '.join(res.space.objectives)})", ""]
    head = f"{'design':<18}{'amp r':>7}" + "".join(f"{n + ' [' + _SHOW[n][1] + ']':>20}" for n in shown)
    lines.append(head)
    rows = [("paper", paper)] + ([(ref_label.replace("paper's design at its own", "paper, own"), ref)] if ref else [])
    for label, row in rows + [(b["design_id"], b) for b in best]:
        if row is None:
            continue
        amp = row.get("p:transmission.rotation_amplification", 1.0)
        amp = 1.0 if amp is None or (isinstance(amp, float) and math.isnan(amp)) else amp
        lines.append(f"{label:<18}{amp:>7.3g}" + "".join(f"{_fmt(row, n):>20}" for n in shown)
                     + (f"   ({row['status']}: {row['reason']})" if row["status"] != "ok" else ""))
    lines.append("")
    lines += [f"model: {p}  (ohd run --model {p})" for p in models]
    if figures:
        lines.append("figures: " + ", ".join(str(p) for p in figures))
    print("\n".join(lines))
    return 0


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
    sp.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler (default: a LocalCluster here)")
    sp.add_argument("--workers", type=int, metavar="N", help="LocalCluster workers (default: every core)")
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
                        "stream to Parquet; 'show' draws the Pareto front and writes the best designs as model "
                        "TOML files. SPACE may be 'default'; 'ohd design template' prints an editable space.")
    dsub = pd.add_subparsers(dest="design_command", required=True, metavar="ACTION")
    sw = dsub.add_parser("sweep", help="evaluate a grid or Latin hypercube of designs (the paper's design first)")
    sw.add_argument("space", metavar="SPACE", help="design space TOML, or 'default'")
    sw.add_argument("--method", choices=("lhs", "grid"), help="sampling (default: the space's)")
    sw.add_argument("--n", type=int, metavar="N", help="Latin-hypercube designs (default: the space's)")
    sw.add_argument("--levels", type=int, metavar="K", help="grid levels per free parameter (default: the space's)")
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
    sh.add_argument("--json", action="store_true", help="machine-readable output")
    sh.set_defaults(func=_cmd_show)
    tp = dsub.add_parser("template", help="print (or write) the default design space as an editable TOML")
    tp.add_argument("--output", metavar="FILE", help="write to FILE instead of standard output")
    tp.set_defaults(func=_cmd_template)
