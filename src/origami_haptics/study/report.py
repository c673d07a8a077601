"""The report of a study analysis: ``results.json`` (SI units), ``report.txt`` (the report's units) and the figures
as PNG, like ``ohd reproduce``'s."""

from __future__ import annotations

import json
from pathlib import Path

from origami_haptics._util.figures import save

__all__ = ["report_text", "write_report"]


def _g(v: object) -> str:
    """A number to 3 significant digits; "n/a" where the test had none (NaN, no variation)."""
    return "n/a" if v is None else f"{v:.3g}"


def _anova_lines(t: object) -> list[str]:
    out = [f"  repeated-measures ANOVA of {t.dv} over conditions, {t.n_participants} participants "
           f"(design assumed: {t.design})"]
    for r in t.anova:
        if r.get("Source") == "condition":
            gg = r.get("p_GG_corr")
            out.append(f"    F({r['DF']}, {r['DF'] * (t.n_participants - 1)}) = {_g(r.get('F'))}, p = {_g(r.get('p_unc'))}"
                       + (f", Greenhouse-Geisser p = {gg:.3g} (ε = {_g(r.get('eps'))})" if gg is not None else "")
                       + (f", sphericity W = {r['W_spher']:.3g} (p = {_g(r.get('p_spher'))})"
                          if r.get("W_spher") is not None else "")
                       + (f", generalised η² = {r['ng2']:.3g}" if r.get("ng2") is not None else ""))
    for r in t.pairwise:
        out.append(f"    {r['A']} vs {r['B']}: T = {_g(r.get('T'))}, p(Holm) = {_g(r.get('p_corr', r.get('p_unc')))}")
    return out


def report_text(a: object) -> str:
    """The report as text (units: N, N·mm, s, deg).

    Parameters
    ----------
    a : study.analysis.StudyAnalysis

    Returns
    -------
    str
        The report, lines ending in a newline.
    """
    from origami_haptics.study.manipulation import MANIPULATION_METRICS
    from origami_haptics.study.spec import cue_unit

    lines = [f"study {a.study!r} ({a.kind}), {len(a.folders)} sessions", ""]
    if a.kind == "discrimination":
        unit, k = cue_unit(a.cue)
        lines.append(f"psychometric fits (psignifit, 'norm' sigmoid, 2AFC; {a.cue} cue as commanded, in {unit}):")
        lines.append(f"  {'participant':<12}{'condition':<16}{'threshold':>10}{'95 % interval':>22}{'width':>9}"
                     f"{'lapse':>7}{'n':>5}{'delivered/commanded':>21}")
        for f in a.fits:
            lines.append(f"  {f.participant:<12}{f.condition:<16}{f.threshold * k:>10.3f}"
                         f"{f'{f.ci[0] * k:.3f} .. {f.ci[1] * k:.3f}':>22}{f.width * k:>9.3f}{f.lapse:>7.3f}"
                         f"{f.n_trials:>5}{f.transmission:>21.2f}" + ("  beyond the levels" if f.censored else ""))
    else:
        lines.append("manipulation metrics, mean over participants (participant means per condition):")
        for col, label, k in MANIPULATION_METRICS:
            vals = []
            for c in a.conditions:
                v = [r[col] * k for r in a.metrics if r["condition"] == c and r[col] is not None]
                vals.append(f"{c} {sum(v) / len(v):.3g}" if v else f"{c} n/a")
            lines.append(f"  {label}: " + ", ".join(vals))
    lines.append("")
    if not a.tests:
        lines.append("group statistics: not computed (fewer than two complete participants, or no variation left once participant "
                     "and condition are accounted for)")
    for t in a.tests:
        lines += _anova_lines(t)
    return "\n".join(lines) + "\n"


def write_report(a: object, out: Path) -> list[Path]:
    """Write results.json, report.txt and the figures into ``out``.

    Parameters
    ----------
    a : study.analysis.StudyAnalysis
    out : pathlib.Path
        The report's folder (made if missing).

    Returns
    -------
    list of pathlib.Path
        The files written (absolute): results.json, report.txt, then one PNG per figure.
    """
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "results.json", out / "report.txt"]
    paths[0].write_text(json.dumps(a.to_dict(), indent=1, default=float), encoding="utf-8")
    paths[1].write_text(report_text(a), encoding="utf-8")
    for name, fig in a.plot():
        paths.append(save(fig, out / f"{name}.png"))
    return [p.resolve() for p in paths]
