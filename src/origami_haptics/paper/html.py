"""The offline HTML report of ``ohd reproduce``: one self-contained file, figures embedded as PNG data URIs."""

from __future__ import annotations

import base64
import html
from pathlib import Path
from typing import Any

__all__ = ["write_html"]

_STYLE = """
body { font-family: sans-serif; max-width: 1100px; margin: 2em auto; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 3px 8px; text-align: right; }
th { background: #f0f0f0; } td.l { text-align: left; }
img { max-width: 100%; border: 1px solid #ddd; margin: 0.5em 0; }
img.wide { width: 100%; }
.why { color: #555; font-size: 0.85em; text-align: left; }
"""


def _img(path: str, wide: bool = False) -> str:
    p = Path(path)
    if not p.exists():
        return ""
    data = base64.b64encode(p.read_bytes()).decode("ascii")
    cls = ' class="wide"' if wide else ""
    return f'<img{cls} alt="{html.escape(p.name)}" src="data:image/png;base64,{data}">'


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def _diff(model: float, paper: float) -> str:
    """model − paper to the significance the two numbers carry: zero when they agree to 1e-9 relative (no float
    noise like −1.78e-15), otherwise 3 significant digits but never finer than the inputs' own resolution."""
    d = model - paper
    scale = max(abs(model), abs(paper), 1e-300)
    if abs(d) <= 1e-9 * scale:
        return "0"
    return f"{d:+.3g}"


def write_html(rep: Any, path: Path) -> Path:
    """Write the report; every comparison row shows model, paper, difference and what explains it.

    Parameters
    ----------
    rep : Reproduction
        The run (:class:`~origami_haptics.paper.reproduce.Reproduction`).
    path : pathlib.Path
        The HTML file to write.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    e = html.escape
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>origami-haptics: {e(rep.model_name)}</title>",
             f"<style>{_STYLE}</style></head><body>",
             f"<h1>Reproduction of the paper's results</h1><p>Model <b>{e(rep.model_name)}</b>; every number computed "
             "by this run, beside the paper's.</p>"]
    sections: dict[str, list] = {}
    for row in rep.comparisons():
        sections.setdefault(row["section"], []).append(row)
    figs = {"Fig. 5 workspace": [f for f in rep.figures if "/workspace/" in f or "\\workspace\\" in f],
            "Fig. 4 bandwidth": [f for f in rep.figures if "bode" in f or "sensitivity" in f]}
    for name, rows in sections.items():
        parts.append(f"<h2>{e(name)}</h2><table><tr><th class='l'>quantity</th><th>model</th><th>paper</th>"
                     "<th>difference</th><th>unit</th><th class='l'>what explains it</th></tr>")
        for r in rows:
            parts.append(f"<tr><td class='l'>{e(r['quantity'])}</td><td>{_fmt(r['model'])}</td><td>{_fmt(r['paper'])}</td>"
                         f"<td>{_diff(r['model'], r['paper'])}</td><td>{e(r['unit'])}</td><td class='why'>{e(r['explanation'])}</td></tr>")
        parts.append("</table>")
        for f in figs.get(name, []):
            parts.append(_img(f))
    parts.append("<h2>Kinematics checks (docs/device-facts.md §7)</h2><table><tr><th class='l'>pose (mm, deg)</th>"
                 "<th>max q error [deg]</th><th>real FK solutions</th><th>FK∘IK error [m]</th><th>condition</th></tr>")
    for k in rep.kinematics:
        qe = "-" if k["max_q_error_deg"] is None else f"{k['max_q_error_deg']:.2e}"
        parts.append(f"<tr><td class='l'>{e(str(tuple(k['pose_mm_deg'])))}</td><td>{qe}</td>"
                     f"<td>{k['fk_real_solutions']}</td><td>{k['fk_round_trip_error_m']:.1e}</td><td>{k['condition_number']:.3g}</td></tr>")
    parts.append("</table>")
    for name, d in rep.demos.items():
        fig = {"surface": "Fig. 6", "pick": "Fig. 7"}.get(name, "")
        parts.append(f"<h2>VR demo '{e(name)}' ({fig})</h2><p>The paper shows this demo as a figure without numbers; "
                     f"first contact here at {d['first_contact_s']:.2f} s. Peak desired / achieved: "
                     + ", ".join(f"{e(k)} {d['peak_desired'][k]:.2f} / {d['peak_achieved'][k]:.2f}" for k in d["peak_desired"])
                     + "</p>")
        comp = getattr(rep, "demo_comparisons", {}).get(name)
        if comp:
            parts.append(f"<h3>{e(comp['figure'])}: desired vs achieved per phase</h3><table><tr><th class='l'>phase</th>"
                         "<th class='l'>component</th><th>desired peak</th><th>achieved peak</th><th>achieved/desired</th>"
                         "<th>unit</th><th class='l'>reasons for the gap</th></tr>")
            for r in comp["phases"]:
                ratio = "—" if r["achieved_over_desired"] is None else f"{r['achieved_over_desired']:.2f}"
                parts.append(f"<tr><td class='l'>{e(r['phase'])}</td><td class='l'>{e(r['component'])}</td>"
                             f"<td>{r['desired_peak']:.3g}</td><td>{r['achieved_peak']:.3g}</td><td>{ratio}</td>"
                             f"<td>{e(r['unit'])}</td><td class='why'>{e('; '.join(r['reasons']))}</td></tr>")
            parts.append("</table>")
        for f in rep.figures:
            if f"demo_{name}" in f:
                parts.append(_img(f, wide="snapshots" in f))
    parts.append("</body></html>")
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
