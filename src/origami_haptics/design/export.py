"""Exporting a design of a results folder as a device model TOML that every command accepts (``ohd run --model``,
``ohd reproduce --model``, ``ohd workspace --model``), and picking designs by id.

An exported design is rounded to what can be manufactured and set (:data:`PRECISION`): lengths to 0.01 mm,
dimensionless ratios (gear ratio N, rotation amplification r) to 0.01, angles to 1e-5 rad (0.0006°), anything else
to 4 significant digits. The rounding is applied to the design's parameters first, so the model written is exactly
the rounded design (home pose placed and checked as in the evaluation, neutral pose at its box centre), and the
rounded design is evaluated again so that its own numbers are written beside the stored ones. Every value that
differs from the base model carries the provenance "design sweep <id>, <space file>" instead of the base model's
source; the rotation amplification is the model field ``geometry.rotation_amplification``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from origami_haptics.design.objectives import OBJECTIVES, DesignStatus
from origami_haptics.errors import InputError

if TYPE_CHECKING:  # Results (design.results) is not imported: it imports this module (write_best_models)
    from origami_haptics.design.space import DesignSpace
    from origami_haptics.model.params import DeviceModel

__all__ = ["PRECISION", "round_value", "rounded_values", "find_rows", "exported_model", "export_design"]

#: SI unit → (step, words): the precision an exported design is rounded to.
PRECISION = {"m": (1e-5, "0.01 mm"), "-": (0.01, "0.01"), "rad": (1e-5, "1e-5 rad (0.0006°)")}
_SIGNIFICANT = 4  # digits kept of a value in any other unit


def round_value(v: float, unit: str) -> float:
    """``v`` rounded to the precision of ``unit`` (:data:`PRECISION`; 4 significant digits otherwise).

    Parameters
    ----------
    v : float
        The value in its SI unit.
    unit : str
        Its unit ("m", "rad", "-", ...).

    Returns
    -------
    float
        The rounded value (the nearest double to the decimal, so that TOML writes it short; −0 becomes 0).
    """
    if not math.isfinite(v) or v == 0:
        return float(v) + 0.0
    step = PRECISION.get(unit, (None,))[0]
    if step is not None:
        return round(v, int(round(-math.log10(step)))) + 0.0
    return float(f"{v:.{_SIGNIFICANT}g}") + 0.0


def rounded_values(space: "DesignSpace", values: dict[str, float]) -> dict[str, float]:
    """A design's free parameters rounded to :data:`PRECISION` in their units.

    Parameters
    ----------
    space : DesignSpace
        The space of the design.
    values : dict of str to float
        {name: value} [SI].

    Returns
    -------
    dict of str to float
    """
    from origami_haptics.design.space import parameter_unit

    return {k: round_value(float(v), parameter_unit(k, space.base)) for k, v in values.items()}


def find_rows(results: Any, ids: list[str]) -> list[dict[str, Any]]:
    """Rows of ``results`` by design id (a unique prefix of at least 4 digits will do; "paper" is the paper's).

    Parameters
    ----------
    results : Results
    ids : list of str

    Returns
    -------
    list of dict
        One result row per id, in order.

    Raises
    ------
    InputError
        An id that names no design or several.
    """
    col = results.table["design_id"].astype(str)
    out = []
    for i in ids:
        key = results.paper_id if i == "paper" else str(i).strip()
        if len(key) < 4:
            raise InputError(f"design id {i!r} is too short: give at least 4 of its 16 digits (or 'paper')")
        hit = results.table[col.str.startswith(key)]
        if hit.empty:
            raise InputError(f"no design {i!r} in {results.path} ({len(results.table):,} designs; 'ohd design show "
                             f"{results.path}' lists the best)")
        if len(hit) > 1:
            raise InputError(f"design id {i!r} matches {len(hit)} designs in {results.path}: give more digits")
        out.append(hit.iloc[0].to_dict())
    return out


def _values(row: dict[str, Any]) -> dict[str, float]:
    return {k[2:]: float(v) for k, v in row.items()
            if k.startswith("p:") and v is not None and not (isinstance(v, float) and math.isnan(v))}


def _round_field(v: Any, unit: str) -> Any:
    if isinstance(v, tuple):
        units = [u.strip() for u in unit.split(",")] if "," in unit else [unit] * len(v)
        return tuple(_round_field(c, u) for c, u in zip(v, units))
    return round_value(v, unit) if isinstance(v, float) else v


def exported_model(space: "DesignSpace", row: dict[str, Any]) -> tuple["DeviceModel", dict[str, str], dict[str, float]]:
    """The rounded design of ``row`` as a checked model with its rotation amplification, the provenance of every
    value that differs from the base model, and the rounded parameter values.

    Parameters
    ----------
    space : DesignSpace
    row : dict
        A result row (``p:`` columns [SI], the box corners when its status is ok).

    Returns
    -------
    model : DeviceModel
    sources : dict of str to str
        ``"section.field"`` → provenance.
    values : dict of str to float
        The rounded free parameters [SI].
    """
    from origami_haptics.design.front import best_model
    from origami_haptics.mechanism.compiled import check_model
    from origami_haptics.model.io import model_to_dict

    values = rounded_values(space, _values(row))
    box = {k: row[k] for k in row if k.startswith("box_")} if row.get("status") == DesignStatus.OK.value else {}
    rrow = {**{f"p:{k}": v for k, v in values.items()}, "status": row.get("status"), **box}
    model, extra = best_model(space, rrow)
    g = dataclasses.replace(model.geometry, rotation_amplification=extra["transmission.rotation_amplification"])
    model = dataclasses.replace(model, geometry=g)
    kw = {}
    for sec in ("geometry", "limits", "gearhead"):  # the sections a design changes; a value kept is not rounded
        obj, was = getattr(model, sec), getattr(space.base, sec)
        upd = {f.name: _round_field(getattr(obj, f.name), f.metadata.get("unit", "")) for f in dataclasses.fields(obj)
               if isinstance(getattr(obj, f.name), (float, tuple)) and getattr(obj, f.name) != getattr(was, f.name)}
        kw[sec] = dataclasses.replace(obj, **upd)
    model = check_model(dataclasses.replace(model, name=f"{space.name}-{row['design_id']}", **kw))
    where = f"design sweep {row['design_id']}, {space.source or 'space ' + repr(space.name)}"
    mine, base = model_to_dict(model), model_to_dict(space.base)
    sources = {f"{sec}.{k}": where for sec, d in mine.items() if isinstance(d, dict)
               for k, v in d.items() if base[sec][k] != v}
    for k in ("limits.home_pose", "limits.neutral_pose"):
        if k in sources:
            sources[k] = where + (": neutral pose at the centre of the design's box" if "neutral" in k
                                  else ": home pose placed by the design tool (legs nearest the paper's home angle)")
    return model, sources, values


def export_design(results: Any, row: dict[str, Any], out: str | Path, *, reevaluate: bool = True) -> Path:
    """Write ``row``'s rounded design as ``<out>/<design_id>.toml`` and ``<design_id>.design.json``.

    Parameters
    ----------
    results : Results
        The results folder read back.
    row : dict
        A result row of it.
    out : str or Path
        Output folder (created if missing).
    reevaluate : bool
        Evaluate the rounded design again and write its objectives beside the stored ones (about a second).

    Returns
    -------
    Path
        The model TOML file.
    """
    from origami_haptics.model.io import save_model

    space = results.space
    model, sources, values = exported_model(space, row)
    o = Path(out)
    o.mkdir(parents=True, exist_ok=True)
    f = o / f"{row['design_id']}.toml"
    precision = ", ".join(f"{u}: {w}" for u, (_, w) in PRECISION.items())
    save_model(model, f, sources=sources, header=(
        f"design {row['design_id']} of space '{space.name}' ({space.source or 'no file'}), results {results.path}",
        f"rounded to manufacturable precision ({precision}; other units 4 significant digits)",
        f"rotation amplification r = {model.geometry.rotation_amplification:g}: pose θ is the tactor's "
        "(geometry.rotation_amplification)"))
    info: dict[str, Any] = {"design_id": row["design_id"], "space": space.name, "space_file": space.source,
                            "results": str(results.path), "status": row["status"], "reason": row.get("reason", ""),
                            "parameters_rounded": values,
                            "objectives": {n: row.get(n) for n in OBJECTIVES}}  # as stored (unrounded design)
    if reevaluate:
        from origami_haptics.design.evaluate import evaluate_design

        again = evaluate_design(space, values)
        info["objectives_rounded_design"] = {n: again.get(n) for n in OBJECTIVES}
        info["status_rounded_design"] = again["status"]
    (o / f"{row['design_id']}.design.json").write_text(json.dumps(info, indent=2, default=float), encoding="utf-8")
    return f
