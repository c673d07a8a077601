"""The workspace analysis beside the paper's figures (paper §IV-B, Fig. 5): half-ranges and the largest box at the
required rotation; the paper's numbers come from :mod:`paper.numbers` only."""

from __future__ import annotations

from typing import Any

from origami_haptics.paper.numbers import WORKSPACE

__all__ = ["paper_comparison"]


def paper_comparison(result: Any) -> list[dict]:
    """Rows (quantity, model, paper, difference, unit, note) comparing a result with the paper's figures.

    Parameters
    ----------
    result : WorkspaceResult
        A grid analysis.

    Returns
    -------
    list of dict
        One per quantity: ``quantity``, ``model``, ``paper``, ``difference`` (model − paper), ``unit`` ("mm", "deg"
        or "cm³") and ``note``.
    """
    s = result.summary()
    rows = []
    for a, unit in (("x", "mm"), ("y", "mm"), ("z", "mm"), ("theta", "deg")):
        e = s["extents_mm_deg"][a]
        ne = s["neutral_axis_extents_mm_deg"][a]
        paper = WORKSPACE["free_text_mm_deg"][a]
        note = "input: the θ limit is a constraint" if a == "theta" and result.constraints.theta_limits else ""
        rows.append({"quantity": f"{a} half-range, whole workspace", "model": e["half_range"], "paper": paper,
                     "unit": unit, "note": note})
        rows.append({"quantity": f"{a} half-range, along {a} through the neutral pose",
                     "model": (ne["max"] - ne["min"]) / 2, "paper": paper, "unit": unit, "note": note})
    if s["box"] is not None:
        for k, a in enumerate(("x", "y", "z")):
            rows.append({"quantity": f"largest box, {a} side ({result.rotation.describe()})",
                         "model": s["box"]["dims_mm"][k], "paper": WORKSPACE["rotation_cube_mm"][k], "unit": "mm", "note": ""})
        rows.append({"quantity": "largest box, volume", "model": s["box"]["volume_cm3"],
                     "paper": WORKSPACE["rotation_cube_cm3"], "unit": "cm³", "note": ""})
    for r in rows:
        r["difference"] = r["model"] - r["paper"]
    return rows
