"""Haptic rendering of virtual objects for a spherical fingertip: shapes and scenes (:mod:`shapes`, scene files in
:mod:`scenefile`), the god-object contact with friction, torsion and a passivity controller (:mod:`rendering`),
dynamic rigid bodies (:mod:`bodies`), the frames of the haptic loop (:mod:`frames`) and recorded finger motion
(:mod:`recording`).

The public classes are importable from here; they load lazily (PEP 562), so importing the package alone does not
compile anything.
"""

from __future__ import annotations

import importlib

_LAZY = {
    "Material": "shapes", "Plane": "shapes", "Sphere": "shapes", "Box": "shapes", "Mesh": "shapes", "Scene": "shapes",
    "objects_from_dict": "scenefile", "scene_from_dict": "scenefile", "load_scene": "scenefile",
    "BODY_KEYS": "scenefile",
    "ContactState": "rendering", "FingerContact": "rendering", "RenderOutput": "rendering",
    "twist_about": "rendering",
    "RigidBody": "bodies", "World": "bodies", "world_from_dict": "bodies",
    "load_world": "bodies",
    "Transform": "frames", "FingerFrames": "frames", "frames_from_dict": "frames", "load_frames": "frames",
    "read_finger_samples": "recording",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> object:
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
