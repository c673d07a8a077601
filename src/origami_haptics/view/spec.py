"""What the view draws, as plain picklable data: built once from a haptics Scene or bodies.World, sent to the view
process at start (the view never imports or touches the live world the loop renders)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from origami_haptics.haptics.kinds import ShapeKind

from origami_haptics._util.rotations import matrix_to_quat
from origami_haptics.haptics.bodies import World
from origami_haptics.haptics.rendering import Box, Mesh, Plane, Scene, Sphere
from origami_haptics.errors import InputError

__all__ = ["SceneSpec", "shape_spec", "spec_from_world"]


def shape_spec(obj: object) -> dict:
    """A drawing description of one scene object: kind, name, pose and size [m].

    Parameters
    ----------
    obj : Plane, Box, Sphere or Mesh
        A haptics scene object.

    Returns
    -------
    dict
        ``kind``, ``name`` and, by kind: ``point``, ``normal`` (plane); ``centre`` [m], ``half`` [m], ``wxyz``
        (box); ``centre`` [m], ``radius`` [m] (sphere); ``vertices`` [m], ``faces`` (mesh).
    """
    if isinstance(obj, Plane):
        return {"kind": ShapeKind.PLANE.label, "name": obj.name, "point": np.asarray(obj.point, float),
                "normal": np.asarray(obj.normal, float)}
    if isinstance(obj, Box):
        return {"kind": ShapeKind.BOX.label, "name": obj.name, "centre": np.asarray(obj.centre, float),
                "half": np.asarray(obj.half_extents, float), "wxyz": matrix_to_quat(obj.R)}
    if isinstance(obj, Sphere):
        return {"kind": ShapeKind.SPHERE.label, "name": obj.name, "centre": np.asarray(obj.centre, float), "radius": float(obj.radius)}
    if isinstance(obj, Mesh):
        return {"kind": ShapeKind.MESH.label, "name": obj.name, "vertices": np.asarray(obj.vertices, float),
                "faces": np.asarray(obj.faces, np.int32)}
    raise InputError(f"the view cannot draw a {type(obj).__name__}")


@dataclass(frozen=True)
class SceneSpec:
    """Everything the view needs to build its scene graph.

    Attributes
    ----------
    shapes : tuple of dict — grounded objects (see :func:`shape_spec`)
    bodies : tuple of dict — dynamic bodies' shapes; their poses come with every frame
    n_fingers : int — 1 to 4
    finger_radius : float [m]
    fingertip_from_device : (3, 3) rotation of the device frame in the fingertip frame (to draw device-frame
        wrenches in the world)
    lower, upper : (3,) [m] box the virtual finger may move in
    start : (3,) [m] its first position
    twist_axis : (3,) finger axis for the handle's twist (dimensionless)
    grip : bool — the pick demo's two-finger grip
    grip_range : (2,) [m] allowed grip aperture
    grip_start : float [m] initial grip aperture
    finger_quat : (n_fingers, 4) orientation of each finger at zero twist (qw, qx, qy, qz)
    force_scale : float [m/N] arrow length per newton
    torque_scale : float [m/(N·m)] arrow length per newton metre
    device_offset : (3,) [m] where the small device view sits in the world
    interactive : bool — add the transform handle, keys and grip slider
    title : str
    forces : bool — draw the wrench (arrows and values), the device view and the strip charts; False for a study's
        participant, who feels the stimulus and must not see it (view.panel: the participant mode)
    """

    shapes: tuple
    bodies: tuple = ()
    n_fingers: int = 1
    finger_radius: float = 0.008
    fingertip_from_device: np.ndarray = field(default_factory=lambda: np.eye(3))
    lower: np.ndarray = field(default_factory=lambda: np.array([-0.05, -0.05, 0.0]))
    upper: np.ndarray = field(default_factory=lambda: np.array([0.05, 0.05, 0.06]))
    start: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.02]))
    twist_axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    grip: bool = False
    grip_range: tuple = (0.0, 0.1)
    grip_start: float = 0.05
    finger_quat: np.ndarray | None = None
    force_scale: float = 0.02
    torque_scale: float = 0.5
    device_offset: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.11, 0.03]))
    interactive: bool = False
    title: str = "origami-haptics"
    forces: bool = True

    def __post_init__(self) -> None:
        if not (isinstance(self.n_fingers, int) and 1 <= self.n_fingers <= 4):
            raise InputError(f"n_fingers must be 1..4, got {self.n_fingers!r}")
        for k in ("finger_radius", "force_scale", "torque_scale"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{k} must be a finite number > 0, got {v!r}")
        if self.finger_quat is None:
            object.__setattr__(self, "finger_quat", np.tile([1.0, 0.0, 0.0, 0.0], (self.n_fingers, 1)))


def spec_from_world(world: Scene | World, **kw: object) -> SceneSpec:
    """A :class:`SceneSpec` for a haptics ``Scene`` (static) or a bodies ``World`` (grounded objects and bodies);
    keyword arguments set the other fields of :class:`SceneSpec`.

    Parameters
    ----------
    world : haptics.rendering.Scene or haptics.bodies.World
        What is drawn.
    **kw : object
        Other fields of :class:`SceneSpec` (units as there).

    Returns
    -------
    SceneSpec
    """
    if isinstance(world, World):
        shapes = tuple(shape_spec(o) for o in world.grounded)
        bodies = []
        for b in world.bodies:
            s = shape_spec(b.shape)
            # the body's pose travels with each frame: draw the shape about its own centre, unrotated
            s.update(centre=np.zeros(3), wxyz=np.array([1.0, 0.0, 0.0, 0.0]))
            bodies.append(s)
        return SceneSpec(shapes, tuple(bodies), **kw)  # type: ignore[arg-type]
    if isinstance(world, Scene):
        return SceneSpec(tuple(shape_spec(o) for o in world.objects), (), **kw)  # type: ignore[arg-type]
    raise InputError(f"the view draws a haptics Scene or a bodies World, got {type(world).__name__}")
