"""Haptic rendering for a spherical fingertip: god-object proxy, friction cone, soft-finger torsion.

Contact (god-object, Zilles & Salisbury 1995): the fingertip is a sphere of radius r, so contact is that of a point
(its centre) with the objects grown by r. The proxy is the point nearest the finger that stays outside every grown
object; it is found by moving it from where it was toward the finger, stopping at the first surface crossed
(exact segment entry tests per shape, so nothing is popped through at any speed), adding that surface's tangent
plane as a constraint and repeating with up to three planes (edges and corners).

Friction (friction cone, Harwin & Melder 2002): the frictionless proxy is where the finger would be pushed without
friction; the rendered proxy sticks while the tangential spring force stays inside the static cone
(|F_t| ≤ μ_s F_n), and while sliding is dragged to the dynamic cone's edge (|F_t| = μ_d F_n), sticking again once
the force falls inside the dynamic cone: |F_t| ≤ μ F_n at every tick.

Torsion (soft-finger proxy, Barbagli, Frisoli, Salisbury & Bergamasco 2004): a torsional proxy angle about the
contact normal; torque = k_θ (proxy twist − finger twist), bounded by torsional friction that grows with the
normal force, τ_max = μ_t F_n. We take μ_t = (3π/16) μ a, the torsional friction of a Hertzian pressure
distribution over a contact disc of radius a (Howe & Cutkosky 1996). Stick and slip as for the linear proxy; the
paper did not model slip, and ``torsion_slip=False`` reproduces that.

All of it is computed by the compiled kernels of :mod:`_render_kernels` on a packed copy of the scene (built once
per :class:`Scene`); the classes here validate, pack and unpack. One rendering tick of the demo scenes takes a few
microseconds, meshes included (their entry test is the exact ray against the triangle grown by the fingertip).
Moving objects: :meth:`Scene.replace` gives the scene with one object at a new pose, repacking only that object;
:mod:`bodies` integrates dynamic rigid bodies.

Units SI; the wrench returned is the one ON the finger, in world coordinates (see :mod:`frames` for the device frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from origami_haptics.haptics import _kernels as RK

__all__ = ["Material", "Plane", "Sphere", "Box", "Scene", "ContactState", "FingerContact", "RenderOutput", "twist_about",
           "scene_from_dict", "load_scene", "objects_from_dict", "Mesh", "BODY_KEYS"]


@dataclass(frozen=True)
class Material:
    """Contact properties: stiffness [N/m], static and dynamic friction coefficients, damping [N·s/m]."""

    stiffness: float = 500.0
    static_friction: float = 2.0
    dynamic_friction: float = 1.8
    damping: float = 0.0

    def __post_init__(self) -> None:
        for name in ("stiffness", "static_friction", "dynamic_friction", "damping"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"material {name} must be a finite number >= 0, got {v!r}")
        if self.stiffness == 0:
            raise ValueError("material stiffness must be > 0")
        if self.dynamic_friction > self.static_friction:
            raise ValueError(
                f"dynamic friction {self.dynamic_friction} must not exceed static friction {self.static_friction}"
            )

    @property
    def packed(self) -> tuple[float, float, float, float]:
        return (self.stiffness, self.static_friction, self.dynamic_friction, self.damping)


def _vec(v: object, name: str, n: int = 3) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be {n} finite numbers, got {v!r}")
    return a


_NO_TRIANGLES = np.zeros((0, 4, 3))


class _Shape:
    """What every shape shares: its own one-object packed scene (built when first needed), and distance / entry
    through the kernels."""

    def _pack_self(self) -> None:
        object.__setattr__(self, "_own", None)

    @property
    def _packed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if getattr(self, "_own", None) is None:
            kinds, P, M, T = _pack((self,))
            object.__setattr__(self, "_own", (kinds, P, T))
        return self._own

    def sdf(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """(signed distance [m], outward unit normal) at x."""
        kinds, P, T = self._packed
        x0, x1, x2 = (float(v) for v in x)
        d, n0, n1, n2 = RK.sdf(kinds, P, T, 0, x0, x1, x2)
        return d, np.array([n0, n1, n2])

    def enter(self, a: np.ndarray, u: np.ndarray, length: float, r: float) -> float | None:
        """Where the segment a + t u (0 ≤ t ≤ length, |u| = 1) first enters the shape grown by r, if it does."""
        kinds, P, T = self._packed
        t = RK.enter(kinds, P, T, 0, *(float(v) for v in a), *(float(v) for v in u), float(length), float(r))
        return None if t == RK.NO_HIT else t


@dataclass(frozen=True)
class Plane(_Shape):
    """Half-space below a plane through ``point`` with outward ``normal``."""

    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    material: Material = field(default_factory=Material)
    name: str = "plane"

    def __post_init__(self) -> None:
        n = _vec(self.normal, "plane normal")
        if np.linalg.norm(n) == 0:
            raise ValueError("plane normal must not be zero")
        object.__setattr__(self, "normal", tuple(n / np.linalg.norm(n)))
        object.__setattr__(self, "point", tuple(_vec(self.point, "plane point")))
        self._pack_self()

    def _row(self, row: np.ndarray) -> int:
        row[0:3] = self.normal
        row[3] = float(np.dot(self.point, self.normal))
        return RK.PLANE


@dataclass(frozen=True)
class Sphere(_Shape):
    centre: tuple[float, float, float]
    radius: float
    material: Material = field(default_factory=Material)
    name: str = "sphere"

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", tuple(_vec(self.centre, "sphere centre")))
        if isinstance(self.radius, bool) or not isinstance(self.radius, (int, float)) or not (
                math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"sphere radius must be a finite number > 0, got {self.radius!r}")
        self._pack_self()

    def _row(self, row: np.ndarray) -> int:
        row[0:3] = self.centre
        row[3] = self.radius
        return RK.SPHERE

    def moved(self, centre: np.ndarray, rotation: np.ndarray | None = None) -> "Sphere":  # noqa: ARG002
        """The same sphere at a new centre (a moving body updates its shape every tick)."""
        return Sphere(tuple(float(v) for v in centre), self.radius, self.material, self.name)


@dataclass(frozen=True)
class Box(_Shape):
    """A box of ``half_extents`` at ``centre``, turned by ``yaw`` [rad] about z, or by a full ``rotation`` matrix."""

    centre: tuple[float, float, float]
    half_extents: tuple[float, float, float]
    yaw: float = 0.0
    material: Material = field(default_factory=Material)
    name: str = "box"
    rotation: tuple | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", tuple(_vec(self.centre, "box centre")))
        h = _vec(self.half_extents, "box half extents")
        if np.any(h <= 0):
            raise ValueError(f"box half extents must be > 0, got {self.half_extents!r}")
        object.__setattr__(self, "half_extents", tuple(h))
        if not math.isfinite(self.yaw):
            raise ValueError(f"box yaw must be finite, got {self.yaw!r}")
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        if self.rotation is not None:
            R = np.asarray(self.rotation, dtype=float)
            if R.shape != (3, 3) or not np.all(np.isfinite(R)) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9):
                raise ValueError("box rotation must be an orthonormal 3×3 matrix")
        object.__setattr__(self, "_R", R)
        self._pack_self()

    def _row(self, row: np.ndarray) -> int:
        row[0:3] = self.centre
        row[3:6] = self.half_extents
        row[6:15] = self._R.ravel()
        return RK.BOX

    @property
    def R(self) -> np.ndarray:
        """Rotation matrix of the box (world from box axes)."""
        return self._R.copy()

    def moved(self, centre: np.ndarray, rotation: np.ndarray) -> "Box":
        """The same box at a new pose, given by a rotation known to be orthonormal (a moving body updates its
        shape every tick, so this skips the checks of the constructor)."""
        R = np.array(rotation, dtype=float)
        b = object.__new__(Box)
        for name, value in (("centre", tuple(float(v) for v in centre)), ("half_extents", self.half_extents),
                            ("yaw", 0.0), ("material", self.material), ("name", self.name),
                            ("rotation", tuple(map(tuple, R.tolist()))), ("_R", R), ("_own", None)):
            object.__setattr__(b, name, value)
        return b


def _pack(objects: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The kernels' arrays (kinds, P, M, T) for ``objects`` (see :mod:`_render_kernels`)."""
    n = len(objects)
    kinds = np.empty(n, dtype=np.int64)
    P = np.zeros((n, 16))
    M = np.zeros((n, 4))
    tris = []
    first = 0
    for i, o in enumerate(objects):
        if isinstance(o, Mesh):
            kinds[i] = RK.MESH
            P[i, 0], P[i, 1] = first, o.triangles.shape[0]
            tris.append(o.triangles)
            first += o.triangles.shape[0]
        else:
            kinds[i] = o._row(P[i])
        M[i] = o.material.packed
    T = np.ascontiguousarray(np.concatenate(tris)) if tris else _NO_TRIANGLES
    return kinds, P, M, T


@dataclass(frozen=True)
class Scene:
    """The objects (planes, spheres, boxes, meshes) the fingertip touches, packed once for the kernels."""

    objects: tuple = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "objects", tuple(self.objects))
        for i, o in enumerate(self.objects):
            if not isinstance(o, (Plane, Sphere, Box, Mesh)):
                raise ValueError(f"scene object {i} is a {type(o).__name__}, not a Plane, Sphere, Box or Mesh")
        object.__setattr__(self, "_packed", _pack(self.objects))

    @property
    def packed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(kinds, P, M, T): the arrays the rendering kernels work on."""
        return self._packed

    def replace(self, index: int, obj: object) -> "Scene":
        """The scene with object ``index`` replaced by ``obj`` (same kind), repacking only that object."""
        old = self.objects[index]
        if type(obj) is not type(old) or isinstance(obj, Mesh):
            return Scene(self.objects[:index] + (obj,) + self.objects[index + 1:])
        new = object.__new__(Scene)
        kinds, P, M, T = self._packed
        P2, M2 = P.copy(), M.copy()
        obj._row(P2[index])
        M2[index] = obj.material.packed
        object.__setattr__(new, "objects", self.objects[:index] + (obj,) + self.objects[index + 1:])
        object.__setattr__(new, "_packed", (kinds, P2, M2, T))
        return new

    def nearest(self, x: np.ndarray) -> tuple[float, np.ndarray, int]:
        """(signed distance, outward normal, object index) of the object nearest ``x``."""
        kinds, P, M, T = self._packed
        d, n0, n1, n2, i = RK.nearest(kinds, P, T, float(x[0]), float(x[1]), float(x[2]))
        return d, np.array([n0, n1, n2]), int(i)


def twist_about(R: np.ndarray, axis: np.ndarray) -> float:
    """Twist angle [rad] of rotation matrix R about unit ``axis`` (swing-twist decomposition)."""
    a = np.asarray(axis, dtype=float)
    return float(RK.twist_about(np.ascontiguousarray(R, dtype=float), float(a[0]), float(a[1]), float(a[2])))


@dataclass
class ContactState:
    """What a fingertip contact remembers between ticks (a view of the kernel's state array)."""

    proxy: np.ndarray
    sliding: bool = False
    in_contact: bool = False
    twist_proxy: float = 0.0
    twist_sliding: bool = False


@dataclass(frozen=True)
class RenderOutput:
    """One rendering tick: the wrench ON the finger in world coordinates and what produced it."""

    force: np.ndarray
    torque_normal: float
    normal: np.ndarray
    proxy: np.ndarray
    penetration: float
    sliding: bool
    twist_sliding: bool
    in_contact: bool
    object_index: int = -1  # the scene object touched (−1: none)

    @property
    def normal_force(self) -> float:
        return float(self.force @ self.normal) if self.in_contact else 0.0

    @property
    def tangential_force(self) -> float:
        if not self.in_contact:
            return 0.0
        return float(np.linalg.norm(self.force - (self.force @ self.normal) * self.normal))


_IDENTITY = np.eye(3)


class FingerContact:
    """God-object proxy with friction cone and torsional proxy for one spherical fingertip.

    Parameters
    ----------
    scene : Scene
        May be replaced between ticks (``contact.scene = scene.replace(...)``) for moving objects.
    radius : float
        Fingertip radius [m] (default 8 mm, as the paper's CHAI3D tool).
    contact_radius : float
        Radius a of the contact disc for the torsional friction bound (3π/16) μ a [m].
    torsional_stiffness : float
        k_θ [N·m/rad]; default k a² with the object's stiffness.
    torsion_slip : bool
        Let the torsional proxy slip at the friction bound (False: as in the paper, no slip).
    rate : float
        Rendering rate [Hz]: the finger's velocity for the materials' damping is its displacement per tick times
        this (default: 1900 Hz, the paper's loop).
    """

    def __init__(self, scene: Scene, start: object, *, radius: float = 0.008, contact_radius: float = 0.005,
                 torsional_stiffness: float | None = None, torsion_slip: bool = True, rate: float = 1900.0) -> None:
        if not (math.isfinite(radius) and radius > 0):
            raise ValueError(f"fingertip radius must be > 0, got {radius}")
        if not (math.isfinite(contact_radius) and contact_radius > 0):
            raise ValueError(f"contact radius must be > 0, got {contact_radius}")
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"rendering rate must be a finite number > 0 Hz, got {rate}")
        self.dt = 1.0 / float(rate)
        if torsional_stiffness is not None and not (math.isfinite(torsional_stiffness) and torsional_stiffness >= 0):
            raise ValueError(f"torsional stiffness must be a finite number >= 0, got {torsional_stiffness}")
        self.scene = scene
        self.radius = float(radius)
        self.contact_radius = float(contact_radius)
        self.k_twist = torsional_stiffness
        self.torsion_slip = torsion_slip
        x0 = _vec(start, "finger start position")
        d, _, i = scene.nearest(x0)
        if d < radius:
            name = scene.objects[i].name if i >= 0 else "?"
            raise ValueError(f"the fingertip starts inside '{name}' ({(radius - d) * 1e3:.2f} mm deep): start it outside")
        self._state = np.zeros(RK.NSTATE)
        self._state[0:3] = x0
        self._out = np.zeros(RK.NOUT)
        self._goal = np.empty(3)

    @property
    def state(self) -> ContactState:
        """A copy of what the contact remembers (proxy, stick/slip flags, torsional proxy)."""
        s = self._state
        return ContactState(s[0:3].copy(), bool(s[RK.S_SLIDING]), bool(s[RK.S_CONTACT]), float(s[RK.S_TWIST]),
                            bool(s[RK.S_TWIST_SLIDING]))

    def carry(self, centre_old: np.ndarray, centre_new: np.ndarray, R_delta: np.ndarray, twist_delta: float) -> None:
        """Move a stuck contact with the object it touches (a moving body): the proxy rides on the surface and the
        torsional proxy turns with it."""
        RK.carry_state(self._state, np.asarray(centre_old, dtype=float), np.asarray(centre_new, dtype=float),
                       np.ascontiguousarray(R_delta, dtype=float), float(twist_delta))

    def update(self, finger: object, finger_rotation: np.ndarray | None = None) -> RenderOutput:
        """Render one tick for the fingertip centre ``finger`` [m] (and its orientation, for torsion)."""
        g = self._goal
        try:
            g[0], g[1], g[2] = finger
        except (TypeError, ValueError):
            raise ValueError(f"finger position must be 3 finite numbers, got {finger!r}") from None
        if not (math.isfinite(g[0]) and math.isfinite(g[1]) and math.isfinite(g[2])):
            raise ValueError(f"finger position must be 3 finite numbers, got {finger!r}")
        has_r = finger_rotation is not None
        R = np.ascontiguousarray(finger_rotation, dtype=float) if has_r else _IDENTITY
        kinds, P, M, T = self.scene.packed
        kt = -1.0 if self.k_twist is None else float(self.k_twist)
        RK.render_tick(kinds, P, M, T, self._state, g, R, has_r, self.radius, self.contact_radius, kt,
                       bool(self.torsion_slip), self.dt, self._out)
        return _output(self._out)

    @property
    def params(self) -> tuple[float, float, float, bool]:
        """(radius, contact radius, torsional stiffness or −1 for the default, torsion slip) for the kernels."""
        return (self.radius, self.contact_radius, -1.0 if self.k_twist is None else float(self.k_twist),
                bool(self.torsion_slip))


def _output(o: np.ndarray) -> RenderOutput:
    """A kernel's output row as a :class:`RenderOutput`."""
    return RenderOutput(o[0:3].copy(), float(o[RK.O_TORQUE]), o[4:7].copy(), o[7:10].copy(), float(o[RK.O_DEPTH]),
                        bool(o[RK.O_SLIDING]), bool(o[RK.O_TWIST_SLIDING]), bool(o[RK.O_CONTACT]),
                        int(o[RK.O_OBJECT]))


# ----------------------------------------------------------------------------------------------- scene files

_SHAPES = {"plane": Plane, "sphere": Sphere, "box": Box}
_MATERIAL_KEYS = {"stiffness", "static_friction", "dynamic_friction", "damping"}


#: Keys that make a box or sphere of a scene file a dynamic body (:func:`bodies.world_from_dict`).
BODY_KEYS = {"mass", "velocity", "angular_velocity"}


def objects_from_dict(data: dict, source: str = "scene", base_dir: Path | None = None, *,
                      bodies: bool = False) -> list[tuple[object, dict | None]]:
    """The objects a scene file holds, each with its dynamic-body keys (None for a grounded object).

    With ``bodies`` False a body key is an error (a :class:`Scene` is grounded objects only).
    """
    if not isinstance(data, dict) or not isinstance(data.get("objects"), list) or not data["objects"]:
        raise ValueError(f"{source}: a scene needs a non-empty list 'objects'")
    if set(data) - {"objects"}:
        raise ValueError(f"{source}: unknown top-level key(s) {sorted(set(data) - {'objects'})}; expected 'objects'")
    objs: list[tuple[object, dict | None]] = []
    for i, spec in enumerate(data["objects"]):
        where = f"{source}: object {i}"
        if not isinstance(spec, dict):
            raise ValueError(f"{where} must be a table")
        kind = spec.get("type")
        if kind == "mesh":
            bad = set(spec) - {"type", "file", "scale", "name"} - _MATERIAL_KEYS
            if bad or "file" not in spec:
                raise ValueError(f"{where} (mesh): needs 'file' (and optional scale, name, material keys); unknown {sorted(bad)}")
            try:
                mat = Material(**{k: spec[k] for k in _MATERIAL_KEYS if k in spec})
                mfile = Path(spec["file"])
                if not mfile.is_absolute() and base_dir is not None:
                    mfile = base_dir / mfile
                objs.append((Mesh.load(mfile, mat, float(spec.get("scale", 1.0))), None))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{where} (mesh): {exc}") from None
            continue
        if kind not in _SHAPES:
            raise ValueError(f"{where}: unknown type {kind!r}; known: {sorted(_SHAPES) + ['mesh']}")
        cls = _SHAPES[kind]
        geom_keys = {f for f in cls.__dataclass_fields__ if not f.startswith("_")} - {"material"}
        dyn = {k: spec[k] for k in BODY_KEYS if k in spec}
        if dyn and not bodies:
            raise ValueError(f"{where} ({kind}): {sorted(dyn)} make a dynamic body: load the file with "
                             "bodies.load_world (or ohd run), not as a grounded scene")
        if dyn and kind == "plane":
            raise ValueError(f"{where}: a plane cannot be a dynamic body")
        unknown = set(spec) - geom_keys - _MATERIAL_KEYS - BODY_KEYS - {"type"}
        if unknown:
            raise ValueError(f"{where} ({kind}): unknown key(s) {sorted(unknown)}")
        try:
            mat = Material(**{k: spec[k] for k in _MATERIAL_KEYS if k in spec})
            geom = {k: spec[k] for k in geom_keys if k in spec}
            for k, v in geom.items():
                if isinstance(v, list):
                    geom[k] = tuple(tuple(r) if isinstance(r, list) else r for r in v)
            geom.setdefault("name", f"{kind}{i}")
            objs.append((cls(material=mat, **geom), dyn or None))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where} ({kind}): {exc}") from None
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
    """
    return Scene(tuple(o for o, _ in objects_from_dict(data, source, base_dir)))


def _read_scene_file(path) -> tuple[dict, Path]:  # noqa: ANN001 - str or Path
    import json
    import tomllib

    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ValueError(f"cannot read scene file {p}: {exc.strerror or exc}") from None
    try:
        data = json.loads(raw) if p.suffix.lower() == ".json" else tomllib.loads(raw.decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"scene file {p} is not valid {'JSON' if p.suffix.lower() == '.json' else 'TOML'}: {exc}") from None
    return data, p


def load_scene(path) -> Scene:  # noqa: ANN001 - str or Path
    """Read a scene of grounded objects from a ``.toml`` or ``.json`` file (see :func:`scene_from_dict`)."""
    data, p = _read_scene_file(path)
    return scene_from_dict(data, str(p), p.parent)


# ----------------------------------------------------------------------------------------------- triangle meshes


@dataclass(frozen=True)
class Mesh(_Shape):
    """A closed triangle mesh: vertices (n, 3) [m] and faces (m, 3) with outward winding; load files with
    :meth:`load` (trimesh reads STL, OBJ, PLY…).

    Distance: the closest point over all triangles (exact). Inside/outside: from the normal of the closest
    triangle, exact for convex meshes including their edges and corners. Entry of a segment into the mesh grown by
    r: per triangle, the exact first contact of the segment with the triangle grown by a ball of radius r (two
    offset faces, three edge cylinders, three vertex spheres). Brute force over the triangles: meant for the few
    hundred triangles of a haptic scene.
    """

    vertices: np.ndarray
    faces: np.ndarray
    material: Material = field(default_factory=Material)
    name: str = "mesh"

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=float)
        f = np.asarray(self.faces)
        if v.ndim != 2 or v.shape[1] != 3 or not np.all(np.isfinite(v)):
            raise ValueError(f"mesh vertices must be finite (n, 3), got shape {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3 or f.size == 0 or f.min() < 0 or f.max() >= v.shape[0]:
            raise ValueError("mesh faces must be (m, 3) indices into the vertices")
        A, B, C = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        n = np.cross(B - A, C - A)
        area = np.linalg.norm(n, axis=1)
        if np.any(area == 0):
            raise ValueError("mesh has degenerate (zero-area) triangles")
        tri = np.ascontiguousarray(np.stack([A, B, C, n / area[:, None]], axis=1))
        for name, val in (("vertices", v), ("faces", f), ("triangles", tri)):
            object.__setattr__(self, name, val)
        self._pack_self()

    @classmethod
    def load(cls, path, material: Material | None = None, scale: float = 1.0) -> "Mesh":  # noqa: ANN001
        """Load a closed mesh file with trimesh; ``scale`` turns its units into metres."""
        import trimesh

        if not (math.isfinite(scale) and scale > 0):
            raise ValueError(f"mesh scale must be a finite number > 0, got {scale!r}")
        try:
            m = trimesh.load(path, force="mesh")
        except Exception as exc:  # noqa: BLE001 - trimesh raises many kinds
            raise ValueError(f"cannot load mesh {path}: {exc}") from None
        if not m.is_watertight:
            raise ValueError(f"mesh {path} is not closed (watertight): inside and outside are undefined")
        return cls(np.asarray(m.vertices) * scale, np.asarray(m.faces), material or Material(), Path(str(path)).stem)
