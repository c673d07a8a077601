"""From a checked ``scene`` message to what the haptic loop renders: a :class:`haptics.rendering.Scene` (every object
static or kinematic) or a :class:`haptics.bodies.World` (some dynamic), built by the haptics loaders, and the map
from the application's object ids to scene indices.

Order of the rendered scene (as :class:`bodies.World` lays it out): the static and kinematic objects in the order
of the message, then the dynamic bodies. Kinematic objects are grounded objects to the renderer whose pose the
application sets; dynamic ones are simulated here (gravity, the fingers' reactions, the ground planes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from origami_haptics._util.rotations import matrix_to_quat
from origami_haptics.bridge.schema import ErrorCode, SceneMsg
from origami_haptics.errors import BridgeProtocolError
from origami_haptics.haptics.bodies import World
from origami_haptics.haptics.rendering import Material, Mesh, Scene, objects_from_dict

__all__ = ["BuiltScene", "build_scene", "object_pose"]

_MATERIAL = ("stiffness", "static_friction", "dynamic_friction", "damping")


@dataclass(frozen=True)
class BuiltScene:
    """A scene ready for the loop.

    Attributes
    ----------
    world : Scene or World
    index : dict
        Application object id → index in the rendered scene.
    kinematic : tuple of str
        Ids of the kinematic objects (the ones ``pose`` messages may move).
    initial : dict
        Kinematic id → its starting pose (7,) from the scene message.
    dynamic : tuple of str
        Ids of the dynamic bodies, in body order (their poses come back in the state stream).
    source : SceneMsg
        The message it was built from (to build a fresh copy: a rendered world changes as it is rendered).
    """

    world: object
    index: dict
    kinematic: tuple
    initial: dict
    dynamic: tuple
    source: SceneMsg


def object_pose(shape: object) -> np.ndarray:
    """The pose of a box or sphere.

    Parameters
    ----------
    shape : haptics.rendering.Box or haptics.rendering.Sphere

    Returns
    -------
    numpy.ndarray (7,)
        x, y, z [m], qw, qx, qy, qz (a sphere's orientation is the identity).
    """
    from origami_haptics.haptics.rendering import Box

    q = matrix_to_quat(shape.R) if isinstance(shape, Box) else np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([np.asarray(shape.centre, dtype=float), q])


def build_scene(msg: SceneMsg) -> BuiltScene:
    """Build the rendered scene of a checked scene message.

    Parameters
    ----------
    msg : SceneMsg
        Checked by :func:`schema.decode` (every value's kind and range); the haptics loaders check the geometry
        and the materials.

    Returns
    -------
    BuiltScene

    Raises
    ------
    BridgeProtocolError
        ``bad_value``, naming the object, for a spec the haptics loaders refuse.
    """
    grounded_specs, body_specs, meshes = [], [], {}
    for i, o in enumerate(msg.objects):
        if o["type"] == "mesh":
            try:
                mat = Material(**{k: o[k] for k in _MATERIAL if k in o})
                meshes[len(grounded_specs)] = Mesh(np.array(o["vertices"], dtype=float),
                                                   np.array(o["faces"], dtype=np.int64), mat, o.get("name", o["id"]))
            except ValueError as exc:
                raise BridgeProtocolError(ErrorCode.BAD_VALUE.value, f"scene object {i} ('{o['id']}'): {exc}") from None
            grounded_specs.append((i, o, None))
            continue
        spec = {k: v for k, v in o.items() if k not in ("id", "motion")}
        spec.setdefault("name", o["id"])
        (body_specs if o["motion"] == "dynamic" else grounded_specs).append((i, o, spec))
    ordered = grounded_specs + body_specs
    try:
        # the haptics loader owns the scene-file format: give it everything but the meshes (built above from
        # their content, since the loader reads meshes from files)
        plain = [spec for _, _, spec in ordered if spec is not None]
        built = iter(objects_from_dict({"objects": plain}, "bridge scene", bodies=True)) if plain else iter(())
    except ValueError as exc:
        raise BridgeProtocolError(ErrorCode.BAD_VALUE.value, str(exc)) from None
    grounded, bodies = [], []
    for k, (i, o, spec) in enumerate(ordered):
        if spec is None:
            grounded.append(meshes[k])
            continue
        obj, dyn = next(built)
        if o["motion"] == "dynamic":
            bodies.append((obj, dyn or {}))
        else:
            grounded.append(obj)
    index = {o["id"]: k for k, (_, o, _) in enumerate(ordered)}
    kinematic = tuple(o["id"] for _, o, _ in ordered if o["motion"] == "kinematic")
    initial = {oid: object_pose(grounded[index[oid]]) for oid in kinematic}
    if bodies:
        from origami_haptics.haptics.bodies import RigidBody

        try:
            rb = [RigidBody(obj, float(dyn["mass"]), velocity=np.asarray(dyn.get("velocity", (0.0, 0.0, 0.0)), float),
                            angular_velocity=np.asarray(dyn.get("angular_velocity", (0.0, 0.0, 0.0)), float))
                  for obj, dyn in bodies]
            world: object = World(grounded, rb, gravity=msg.gravity)
        except ValueError as exc:
            raise BridgeProtocolError(ErrorCode.BAD_VALUE.value, f"bridge scene: {exc}") from None
    else:
        world = Scene(tuple(grounded))
    dynamic = tuple(o["id"] for _, o, _ in body_specs)
    return BuiltScene(world, index, kinematic, initial, dynamic, msg)
