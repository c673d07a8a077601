"""Reading, writing and describing device models: plain dicts and TOML files (SI units).

The functions here check the format and each field's own rule. The rules that need the kinematics (the geometry
assembles, the home pose is reachable, the four-bar closes) are checked by :mod:`origami_haptics.mechanism.compiled`,
whose ``load_model`` and ``model_from_dict`` are the public ones (``oh.load_model``).
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

import tomli_w

from origami_haptics.errors import ModelError
from origami_haptics.model.params import _DEG, _RPM, _SECTIONS, DeviceModel, default_model

__all__ = ["model_to_dict", "parse_model", "read_model", "save_model", "describe"]


def model_to_dict(model: DeviceModel) -> dict[str, Any]:
    """The model as a plain nested dict (SI units), the content of a complete TOML file.

    Parameters
    ----------
    model : DeviceModel
        The device.

    Returns
    -------
    dict
        {"name": ..., section: {field: value}} in SI units (tuples as lists).
    """
    out: dict[str, Any] = {"name": model.name}
    for key in _SECTIONS:
        sec = getattr(model, key)
        d: dict[str, Any] = {}
        for f in dataclasses.fields(sec):
            v = getattr(sec, f.name)
            d[f.name] = [list(r) if isinstance(r, tuple) else r for r in v] if isinstance(v, tuple) else v
        out[key] = d
    return out


def parse_model(data: dict[str, Any], base: DeviceModel | None = None, source: str = "model data") -> DeviceModel:
    """Build a model from a (partial) nested dict: keys not given keep the values of ``base`` (default model).

    Parameters
    ----------
    data : dict
        {section: {field: value}} and an optional top-level ``name``, SI units.
    base : DeviceModel, optional
        Values for what ``data`` leaves out (default: the paper's device).
    source : str
        Where the data came from, for messages.

    Returns
    -------
    DeviceModel
        The model (field rules checked; the rules that need the kinematics are checked by
        :func:`origami_haptics.mechanism.compiled.check_model`).

    Raises
    ------
    ModelError
        Unknown sections or keys, or values of the wrong type, named with ``source``.
    """
    base = base or default_model()
    if not isinstance(data, dict):
        raise ModelError(f"{source}: expected a table of sections, got {type(data).__name__}")
    unknown = set(data) - set(_SECTIONS) - {"name"}
    if unknown:
        raise ModelError(f"{source}: unknown section(s) {sorted(unknown)}; known: ['name', {', '.join(map(repr, _SECTIONS))}]")
    kwargs: dict[str, Any] = {"name": data.get("name", base.name)}
    for key, cls in _SECTIONS.items():
        current = getattr(base, key)
        given = data.get(key, {})
        if not isinstance(given, dict):
            raise ModelError(f"{source}: section [{key}] must be a table, got {type(given).__name__}")
        names = {f.name: f for f in dataclasses.fields(cls)}
        bad = set(given) - set(names)
        if bad:
            raise ModelError(f"{source}: unknown key(s) {sorted(bad)} in [{key}]; known: {sorted(names)}")
        for k, v in given.items():
            if isinstance(getattr(current, k), tuple):
                if not isinstance(v, (list, tuple)):
                    raise ModelError(f"{source}: [{key}] {k} must be an array, got {v!r}")
            elif isinstance(getattr(current, k), str):
                if not isinstance(v, str):
                    raise ModelError(f"{source}: [{key}] {k} must be a string, got {v!r} ({type(v).__name__})")
            elif isinstance(v, (list, tuple, dict, str)) or isinstance(v, bool):
                raise ModelError(f"{source}: [{key}] {k} must be a number, got {v!r} ({type(v).__name__})")
        try:
            kwargs[key] = dataclasses.replace(current, **given)
        except ModelError as exc:
            raise ModelError(f"{source}: {exc}") from None
    try:
        return DeviceModel(**kwargs)
    except ModelError as exc:
        raise ModelError(f"{source}: {exc}") from None


def read_model(path: str | Path) -> DeviceModel:
    """Read a device model from TOML (SI units); keys not in the file keep the paper's values.

    Parameters
    ----------
    path : str or Path
        TOML file with any of the sections ``geometry``, ``limits``, ``fourbar``, ``motor``, ``gearhead``,
        ``encoder``, ``amplifier``, ``daq``, ``controller`` and a top-level ``name``.

    Returns
    -------
    DeviceModel
        The model (field rules checked).

    Raises
    ------
    ModelError
        Unreadable or malformed TOML, unknown sections or keys, wrong types, or a field rule broken. The rules
        that need the kinematics are checked by :func:`origami_haptics.mechanism.compiled.load_model`.
    """
    p = Path(path)
    try:
        with p.open("rb") as fh:
            data = tomllib.load(fh)
    except OSError as exc:
        raise ModelError(f"cannot read model file {p}: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"model file {p} is not valid TOML: {exc}") from None
    return parse_model(data, source=str(p))


def save_model(model: DeviceModel, path: str | Path, *, sources: dict[str, str] | None = None,
               header: tuple[str, ...] = ()) -> None:
    """Write the complete model as TOML, every value annotated with its unit and source.

    Parameters
    ----------
    model : DeviceModel
        The device.
    path : str or Path
        The TOML file to write (it loads back identical).
    sources : dict of str to str, optional
        ``"section.field"`` → source written instead of the field's own (the paper's) for values that changed
        (e.g. "design sweep <id>, <space file>").
    header : tuple of str
        Further comment lines at the top (without the "# ").
    """
    sources = sources or {}
    lines = [
        "# origami-haptics device model. SI units (m, rad, N, N·m, s, A, V).",
        "# Load with origami_haptics.load_model(); any key left out keeps the paper's value.",
        *(f"# {h}" for h in header),
        tomli_w.dumps({"name": model.name}).rstrip(),
    ]
    for key in _SECTIONS:
        sec = getattr(model, key)
        lines += ["", f"[{key}]"]
        for f in dataclasses.fields(sec):
            v = getattr(sec, f.name)
            value = [list(r) if isinstance(r, tuple) else r for r in v] if isinstance(v, tuple) else v
            text = tomli_w.dumps({f.name: value}).strip().replace("\n", " ")
            text = " ".join(text.split())
            src = sources.get(f"{key}.{f.name}", f.metadata["source"])
            lines.append(f"{text}  # [{f.metadata['unit']}] {f.metadata['doc']}; {src}")
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def describe(model: DeviceModel) -> list[tuple[str, str, str, str, str]]:
    """Rows for printing the model.

    Parameters
    ----------
    model : DeviceModel
        The device.

    Returns
    -------
    list of tuple of str
        (section, field, value in display units (mm, degrees, rpm ...), unit, source) per field.
    """
    rows = []
    for key in _SECTIONS:
        sec = getattr(model, key)
        for f in dataclasses.fields(sec):
            v = getattr(sec, f.name)
            unit = f.metadata["unit"]
            shown, shown_unit = _display(v, unit)
            rows.append((key, f.name, shown, shown_unit, f.metadata["source"]))
    return rows


def _display(v: Any, unit: str) -> tuple[str, str]:
    """Convert an SI value to the paper's units for display (mm, degrees)."""
    scale, shown_unit = {"m": (1e3, "mm"), "rad": (1 / _DEG, "deg"), "rad/s": (1 / _RPM, "rpm"), "kg·m²": (1e7, "g·cm²"),
                         "N·m": (1e3, "mN·m"), "m, m, m, rad": (None, "mm, mm, mm, deg")}.get(unit, (1.0, unit))
    if unit == "m, m, m, rad":
        x, y, z, th = v
        return f"({x * 1e3:g}, {y * 1e3:g}, {z * 1e3:g}, {th / _DEG:g})", shown_unit
    if isinstance(v, tuple):
        if v and isinstance(v[0], tuple):
            return "; ".join("(" + ", ".join(f"{c * scale:g}" for c in r) + ")" for r in v), shown_unit
        if all(isinstance(c, int) for c in v):
            return ", ".join(str(c) for c in v), shown_unit
        return ", ".join(f"{c * scale:g}" for c in v), shown_unit
    if isinstance(v, str):
        return v, shown_unit
    if isinstance(v, int):
        return str(v), shown_unit
    return f"{v * scale:.6g}", shown_unit
