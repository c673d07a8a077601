"""The bridge: a VR application (Unity, Unreal, Godot, C++, Python) owns the virtual world and sends it here over a
local WebSocket; the haptic loop renders the touch at the device's rate and streams fingers, proxies, wrenches and
the device's state back (docs/bridge.md; schema docs/bridge-schema.json).

Modules: :mod:`messages` (the checked messages, error codes, limits), :mod:`schema` (the checks), :mod:`scene`
(scene messages → haptics Scene / World; kinematic objects move by the pipeline's
:class:`~origami_haptics.control.fingers.KinematicTrack`), :mod:`snapshot` and
:mod:`core` (the loop side), :mod:`server` (threads and transport), :mod:`simulated` (on the simulated device),
:mod:`run` (inside ``ohd run``: the run's own pipeline and loop),
:mod:`client` (the Python client), :mod:`selftest` (conformance test), :mod:`lsl` (lab streams).
Names are imported lazily so that ``import origami_haptics.bridge`` costs nothing.
"""

from __future__ import annotations

__all__ = ["Client", "BridgeServer", "BridgeCore", "Limits", "SCHEMA_VERSION", "serve_simulated"]

_WHERE = {"Client": "client", "BridgeServer": "server", "BridgeCore": "core", "Limits": "messages",
          "SCHEMA_VERSION": "messages", "serve_simulated": "simulated"}


def __getattr__(name: str) -> object:
    if name in _WHERE:
        import importlib

        return getattr(importlib.import_module(f"origami_haptics.bridge.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'origami_haptics.bridge' has no attribute {name!r}")
