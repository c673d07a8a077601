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

__all__ = ["BuiltScene", "build_scene", "object_pose", "min_mass", "check_mesh"]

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


def min_mass(kind: str, rate: float) -> float:
    """The lightest dynamic body of ``kind`` ("box" or "sphere") the bridge simulates stably at ``rate`` [Hz] [kg].

    Why: a body's ground contact is integrated explicitly, one step a tick (dt = 1 / rate), with the default
    stiffness k = 5000 N/m and damping c = 4 N·s/m per contact point (:class:`haptics.bodies.RigidBody`); with n
    points in contact the step is stable only while n c dt / (2 m_e) < 1 and n k dt² / (4 m_e) < 1, m_e being the
    mass for a translation and I / r² for a rocking (m / 3 for a box of any size, whose corners are at r from the
    axis; a sphere touches at one point under its centre: no rocking). Box: n = 4, m_e = m / 3; sphere: n = 1,
    m_e = m; with a margin of 1.5. At 1900 Hz: 18.9 g for a box, 1.6 g for a sphere. Measured with the bodies'
    integrator of issue 26 (which takes back any energy a ground step adds): a box at 0.2 × the bound rests, also
    dropped rocking; at 0.1 × (1.9 g) it leaves the ground to 5 cm, a 1 g box to 5.4 cm (before that integrator,
    a 10 g box dropped rocking gained spin without bound and a 1 g one launched to 1.4 m). The bound keeps the
    margin of the stability condition above, which the energy correction does not remove, only tames.

    Parameters
    ----------
    kind : str
    rate : float
        The loop rate [Hz].

    Returns
    -------
    float
        [kg]
    """
    n, frac = (4, 1.0 / 3.0) if kind == "box" else (1, 1.0)
    dt = 1.0 / rate
    return 1.5 * max(n * 4.0 * dt / 2.0, n * 5000.0 * dt * dt / 4.0) / frac


def check_mesh(vertices: np.ndarray, faces: np.ndarray, where: str) -> None:
    """Refuse a mesh that is not closed or not wound outward (the renderer's inside test needs both).

    Parameters
    ----------
    vertices : numpy.ndarray (n, 3)
        [m]
    faces : numpy.ndarray (m, 3)
        Vertex indices.
    where : str
        The object, for the message.

    Raises
    ------
    BridgeProtocolError
        ``bad_value``: open (an edge not shared by exactly two faces), inconsistently wound, or wound inward
        (negative enclosed volume).
    """
    import trimesh

    m = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    if not m.is_watertight:
        raise BridgeProtocolError(ErrorCode.BAD_VALUE.value, f"{where}: the mesh is open (an edge not shared by "
                                                             "exactly two triangles): it must be closed")
    if not m.is_winding_consistent:
        raise BridgeProtocolError(ErrorCode.BAD_VALUE.value, f"{where}: the mesh's triangles are wound "
                                                             "inconsistently: wind every one counter-clockwise seen "
                                                             "from outside")
    if m.volume <= 0.0:
        raise BridgeProtocolError(ErrorCode.BAD_VALUE.value, f"{where}: the mesh is wound inward (enclosed volume "
                                                             f"{m.volume:.3g} m³): wind its triangles "
                                                             "counter-clockwise seen from outside")


def build_scene(msg: SceneMsg, rate: float = 1900.0) -> BuiltScene:
    """Build the rendered scene of a checked scene message.

    Parameters
    ----------
    msg : SceneMsg
        Checked by :func:`schema.decode` (every value's kind and range); the haptics loaders check the geometry
        and the materials; meshes are checked closed and outward (:func:`check_mesh`).
    rate : float
        The loop rate [Hz], for the dynamic bodies' mass bound (:func:`min_mass`).

    Returns
    -------
    BuiltScene

    Raises
    ------
    BridgeProtocolError
        ``bad_value``, naming the object, for a spec the haptics loaders refuse, an open or inward mesh, a dynamic
        body lighter than :func:`min_mass`.
    """
    grounded_specs, body_specs, meshes = [], [], {}
    for i, o in enumerate(msg.objects):
        if o["motion"] == "dynamic" and not o["mass"] >= min_mass(o["type"], rate):
            raise BridgeProtocolError(ErrorCode.BAD_VALUE.value, (
                f"scene object {i} ('{o['id']}'): mass {o['mass']:g} kg is below {min_mass(o['type'], rate):.3g} kg, "
                f"the lightest {o['type']} simulated stably at {rate:g} Hz (its explicit ground contact would "
                "gain energy: docs/bridge.md, Limits)"))
        if o["type"] == "mesh":
            check_mesh(np.array(o["vertices"], dtype=float), np.array(o["faces"], dtype=np.int64),
                       f"scene object {i} ('{o['id']}')")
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
