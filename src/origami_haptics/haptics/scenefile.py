"""Scene files: grounded objects (and, for :mod:`bodies`, dynamic-body keys) from TOML or JSON data."""

from __future__ import annotations

from pathlib import Path

from origami_haptics.haptics.shapes import Box, Material, Mesh, Plane, Scene, Sphere
from origami_haptics.errors import InputError

__all__ = ["objects_from_dict", "scene_from_dict", "load_scene", "BODY_KEYS"]

_SHAPES = {"plane": Plane, "sphere": Sphere, "box": Box}
_MATERIAL_KEYS = {"stiffness", "static_friction", "dynamic_friction", "damping"}


#: Keys that make a box or sphere of a scene file a dynamic body (:func:`bodies.world_from_dict`).
BODY_KEYS = {"mass", "velocity", "angular_velocity"}


def objects_from_dict(data: dict, source: str = "scene", base_dir: Path | None = None, *,
                      bodies: bool = False) -> list[tuple[object, dict | None]]:
    """The objects a scene file holds, each with its dynamic-body keys (None for a grounded object).

    With ``bodies`` False a body key is an error (a :class:`Scene` is grounded objects only).

    Parameters
    ----------
    data : dict
        The file's data (``objects``: a list of tables, SI units).
    source : str
        Name of the data's origin, for error messages.
    base_dir : pathlib.Path, optional
        Folder that relative mesh ``file`` paths are resolved against.
    bodies : bool
        Allow the dynamic-body keys of :data:`BODY_KEYS`.

    Returns
    -------
    list of (object, dict or None)
        Each shape with its body keys (mass [kg], velocity [m/s], angular_velocity [rad/s]), None if grounded.
    """
    if not isinstance(data, dict) or not isinstance(data.get("objects"), list) or not data["objects"]:
        raise InputError(f"{source}: a scene needs a non-empty list 'objects'")
    if set(data) - {"objects"}:
        raise InputError(f"{source}: unknown top-level key(s) {sorted(set(data) - {'objects'})}; expected 'objects'")
    objs: list[tuple[object, dict | None]] = []
    for i, spec in enumerate(data["objects"]):
        where = f"{source}: object {i}"
        if not isinstance(spec, dict):
            raise InputError(f"{where} must be a table")
        kind = spec.get("type")
        if kind == "mesh":
            bad = set(spec) - {"type", "file", "scale", "name"} - _MATERIAL_KEYS
            if bad or "file" not in spec:
                raise InputError(f"{where} (mesh): needs 'file' (and optional scale, name, material keys); unknown {sorted(bad)}")
            try:
                mat = Material(**{k: spec[k] for k in _MATERIAL_KEYS if k in spec})
                mfile = Path(spec["file"])
                if not mfile.is_absolute() and base_dir is not None:
                    mfile = base_dir / mfile
                objs.append((Mesh.load(mfile, mat, float(spec.get("scale", 1.0))), None))
            except (TypeError, ValueError) as exc:
                raise InputError(f"{where} (mesh): {exc}") from None
            continue
        if kind not in _SHAPES:
            raise InputError(f"{where}: unknown type {kind!r}; known: {sorted(_SHAPES) + ['mesh']}")
        cls = _SHAPES[kind]
        geom_keys = {f for f in cls.__dataclass_fields__ if not f.startswith("_")} - {"material"}
        dyn = {k: spec[k] for k in BODY_KEYS if k in spec}
        if dyn and not bodies:
            raise InputError(f"{where} ({kind}): {sorted(dyn)} make a dynamic body: load the file with "
                             "bodies.load_world (or ohd run), not as a grounded scene")
        if dyn and kind == "plane":
            raise InputError(f"{where}: a plane cannot be a dynamic body")
        unknown = set(spec) - geom_keys - _MATERIAL_KEYS - BODY_KEYS - {"type"}
        if unknown:
            raise InputError(f"{where} ({kind}): unknown key(s) {sorted(unknown)}")
        try:
            mat = Material(**{k: spec[k] for k in _MATERIAL_KEYS if k in spec})
            geom = {k: spec[k] for k in geom_keys if k in spec}
            for k, v in geom.items():
                if isinstance(v, list):
                    geom[k] = tuple(tuple(r) if isinstance(r, list) else r for r in v)
            geom.setdefault("name", f"{kind}{i}")
            objs.append((cls(material=mat, **geom), dyn or None))
        except (TypeError, ValueError) as exc:
            raise InputError(f"{where} ({kind}): {exc}") from None
    return objs


def scene_from_dict(data: dict, source: str = "scene", base_dir: Path | None = None) -> Scene:
    """Build a scene of grounded objects from plain data (what a TOML or JSON scene file holds)::

        [[objects]]
        type = "box"            # plane | sphere | box | mesh
        centre = [0.0, 0.0, -0.02]
        half_extents = [0.06, 0.06, 0.02]
        stiffness = 500.0       # N/m; static_friction, dynamic_friction, damping [N·s/m] likewise
        static_friction = 2.0
        dynamic_friction = 1.8

    A ``type = "mesh"`` object names a closed mesh ``file`` (relative to the scene file) and an optional ``scale``
    to metres; a box may have a ``rotation`` (3 × 3) or a ``yaw``. A box or sphere with a ``mass`` [kg] is a
    dynamic body: such files load with :func:`bodies.load_world`. SI units. Unknown types or keys, negative
    stiffness or friction, non-finite values: ValueError naming the object and the key.

    Parameters
    ----------
    data : dict
        The file's data.
    source : str
        Name of the data's origin, for error messages.
    base_dir : pathlib.Path, optional
        Folder that relative mesh ``file`` paths are resolved against.

    Returns
    -------
    Scene
        The grounded objects.
    """
    return Scene(tuple(o for o, _ in objects_from_dict(data, source, base_dir)))


def _read_scene_file(path) -> tuple[dict, Path]:  # noqa: ANN001 - str or Path
    import json
    import tomllib

    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read scene file {p}: {exc.strerror or exc}") from None
    try:
        data = json.loads(raw) if p.suffix.lower() == ".json" else tomllib.loads(raw.decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise InputError(f"scene file {p} is not valid {'JSON' if p.suffix.lower() == '.json' else 'TOML'}: {exc}") from None
    return data, p


def load_scene(path) -> Scene:  # noqa: ANN001 - str or Path
    """Read a scene of grounded objects from a ``.toml`` or ``.json`` file (see :func:`scene_from_dict`).

    Parameters
    ----------
    path : str or pathlib.Path
        The scene file (SI units).

    Returns
    -------
    Scene
        The grounded objects.
    """
    data, p = _read_scene_file(path)
    return scene_from_dict(data, str(p), p.parent)

