"""Shapes of a haptic scene (planes, spheres, boxes, closed triangle meshes), their materials, and the
:class:`Scene` that packs them once into the arrays the compiled kernels work on (see :mod:`_geometry`).

The classes only validate and pack; every distance and entry test is computed by the kernels, so the Python API and
the real-time path cannot disagree. Units SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from origami_haptics.haptics import _geometry as G
from origami_haptics.errors import InputError

__all__ = ["Material", "Plane", "Sphere", "Box", "Mesh", "Scene"]


@dataclass(frozen=True)
class Material:
    """Contact properties: stiffness [N/m], static and dynamic friction coefficients, damping [N·s/m].

    Attributes
    ----------
    stiffness : float
        Contact stiffness [N/m], > 0.
    static_friction, dynamic_friction : float
        Coulomb friction coefficients (dimensionless), dynamic <= static.
    damping : float
        Contact damping [N·s/m], >= 0.
    """

    stiffness: float = 500.0
    static_friction: float = 2.0
    dynamic_friction: float = 1.8
    damping: float = 0.0

    def __post_init__(self) -> None:
        for name in ("stiffness", "static_friction", "dynamic_friction", "damping"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise InputError(f"material {name} must be a finite number >= 0, got {v!r}")
        if self.stiffness == 0:
            raise InputError("material stiffness must be > 0")
        if self.dynamic_friction > self.static_friction:
            raise InputError(
                f"dynamic friction {self.dynamic_friction} must not exceed static friction {self.static_friction}"
            )

    @property
    def packed(self) -> tuple[float, float, float, float]:
        """(stiffness [N/m], static friction, dynamic friction, damping [N·s/m]): the kernels' material row."""
        return (self.stiffness, self.static_friction, self.dynamic_friction, self.damping)


def _vec(v: object, name: str, n: int = 3) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise InputError(f"{name} must be {n} finite numbers, got {v!r}")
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
        d, n0, n1, n2 = G.sdf(kinds, P, T, 0, x0, x1, x2)
        return d, np.array([n0, n1, n2])

    def enter(self, a: np.ndarray, u: np.ndarray, length: float, r: float) -> float | None:
        """Where the segment a + t u (0 ≤ t ≤ length, |u| = 1) first enters the shape grown by r, if it does."""
        kinds, P, T = self._packed
        t = G.enter(kinds, P, T, 0, *(float(v) for v in a), *(float(v) for v in u), float(length), float(r))
        return None if t == G.NO_HIT else t


@dataclass(frozen=True)
class Plane(_Shape):
    """Half-space below a plane through ``point`` with outward ``normal``.

    Attributes
    ----------
    point : tuple of 3 float
        A point of the plane [m].
    normal : tuple of 3 float
        Outward normal (normalised on construction; dimensionless).
    material : Material
        Its contact properties.
    name : str
        Label (for scenes, logs and the view).
    """

    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    material: Material = field(default_factory=Material)
    name: str = "plane"

    def __post_init__(self) -> None:
        n = _vec(self.normal, "plane normal")
        if np.linalg.norm(n) == 0:
            raise InputError("plane normal must not be zero")
        object.__setattr__(self, "normal", tuple(n / np.linalg.norm(n)))
        object.__setattr__(self, "point", tuple(_vec(self.point, "plane point")))
        self._pack_self()

    def _row(self, row: np.ndarray) -> int:
        row[0:3] = self.normal
        row[3] = float(np.dot(self.point, self.normal))
        return G.PLANE


@dataclass(frozen=True)
class Sphere(_Shape):
    """A solid sphere.

    Attributes
    ----------
    centre : tuple of 3 float
        Centre [m].
    radius : float
        Radius [m], > 0.
    material : Material
        Its contact properties.
    name : str
        Label (for scenes, logs and the view).
    """

    centre: tuple[float, float, float]
    radius: float
    material: Material = field(default_factory=Material)
    name: str = "sphere"

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", tuple(_vec(self.centre, "sphere centre")))
        if isinstance(self.radius, bool) or not isinstance(self.radius, (int, float)) or not (
                math.isfinite(self.radius) and self.radius > 0):
            raise InputError(f"sphere radius must be a finite number > 0, got {self.radius!r}")
        self._pack_self()

    def _row(self, row: np.ndarray) -> int:
        row[0:3] = self.centre
        row[3] = self.radius
        return G.SPHERE

    def moved(self, centre: np.ndarray, rotation: np.ndarray | None = None) -> "Sphere":  # noqa: ARG002
        """The same sphere at a new centre (a moving body updates its shape every tick).

        Parameters
        ----------
        centre : array_like, shape (3,)
            The new centre [m].
        rotation : array_like, shape (3, 3), optional
            Ignored (a sphere looks the same turned); accepted so that every body shape moves alike.

        Returns
        -------
        Sphere
            The moved sphere.
        """
        return Sphere(tuple(float(v) for v in centre), self.radius, self.material, self.name)


@dataclass(frozen=True)
class Box(_Shape):
    """A box of ``half_extents`` at ``centre``, turned by ``yaw`` [rad] about z, or by a full ``rotation`` matrix.

    Attributes
    ----------
    centre : tuple of 3 float
        Centre [m].
    half_extents : tuple of 3 float
        Half the side lengths along the box axes [m], > 0.
    yaw : float
        Turn about z [rad] (used when ``rotation`` is None).
    material : Material
        Its contact properties.
    name : str
        Label (for scenes, logs and the view).
    rotation : tuple of tuples, shape (3, 3), or None
        World from box axes (orthonormal, dimensionless); overrides ``yaw``.
    """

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
            raise InputError(f"box half extents must be > 0, got {self.half_extents!r}")
        object.__setattr__(self, "half_extents", tuple(h))
        if not math.isfinite(self.yaw):
            raise InputError(f"box yaw must be finite, got {self.yaw!r}")
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        if self.rotation is not None:
            R = np.asarray(self.rotation, dtype=float)
            if R.shape != (3, 3) or not np.all(np.isfinite(R)) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9):
                raise InputError("box rotation must be an orthonormal 3×3 matrix")
        object.__setattr__(self, "_R", R)
        self._pack_self()

    def _row(self, row: np.ndarray) -> int:
        row[0:3] = self.centre
        row[3:6] = self.half_extents
        row[6:15] = self._R.ravel()
        return G.BOX

    @property
    def R(self) -> np.ndarray:
        """Rotation matrix of the box (world from box axes)."""
        return self._R.copy()

    def moved(self, centre: np.ndarray, rotation: np.ndarray) -> "Box":
        """The same box at a new pose, given by a rotation known to be orthonormal (a moving body updates its
        shape every tick, so this skips the checks of the constructor).

        Parameters
        ----------
        centre : array_like, shape (3,)
            The new centre [m].
        rotation : array_like, shape (3, 3)
            The new rotation, world from box axes (orthonormal, dimensionless).

        Returns
        -------
        Box
            The moved box.
        """
        R = np.array(rotation, dtype=float)
        b = object.__new__(Box)
        for name, value in (("centre", tuple(float(v) for v in centre)), ("half_extents", self.half_extents),
                            ("yaw", 0.0), ("material", self.material), ("name", self.name),
                            ("rotation", tuple(map(tuple, R.tolist()))), ("_R", R), ("_own", None)):
            object.__setattr__(b, name, value)
        return b


def _pack(objects: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The kernels' arrays (kinds, P, M, T) for ``objects`` (see :mod:`_geometry`)."""
    n = len(objects)
    kinds = np.empty(n, dtype=np.int64)
    P = np.zeros((n, 16))
    M = np.zeros((n, 4))
    tris = []
    first = 0
    for i, o in enumerate(objects):
        if isinstance(o, Mesh):
            kinds[i] = G.MESH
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
    """The objects (planes, spheres, boxes, meshes) the fingertip touches, packed once for the kernels.

    Attributes
    ----------
    objects : tuple of Plane, Sphere, Box or Mesh
        The objects; an object's index here is its index in the rendering's outputs.
    """

    objects: tuple = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "objects", tuple(self.objects))
        for i, o in enumerate(self.objects):
            if not isinstance(o, (Plane, Sphere, Box, Mesh)):
                raise InputError(f"scene object {i} is a {type(o).__name__}, not a Plane, Sphere, Box or Mesh")
        object.__setattr__(self, "_packed", _pack(self.objects))

    @property
    def packed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(kinds, P, M, T): the arrays the rendering kernels work on."""
        return self._packed

    def replace(self, index: int, obj: object) -> "Scene":
        """The scene with object ``index`` replaced by ``obj`` (same kind), repacking only that object.

        Parameters
        ----------
        index : int
            Which object.
        obj : Plane, Sphere, Box or Mesh
            The new object (another kind, or a mesh, repacks the whole scene).

        Returns
        -------
        Scene
            The new scene (this one is unchanged).
        """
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
        """(signed distance, outward normal, object index) of the object nearest ``x``.

        Parameters
        ----------
        x : array_like, shape (3,)
            A point [m].

        Returns
        -------
        d : float
            Signed distance [m] (negative inside).
        normal : numpy.ndarray, shape (3,)
            Outward unit normal (dimensionless).
        index : int
            The nearest object's index in :attr:`objects`.
        """
        kinds, P, M, T = self._packed
        d, n0, n1, n2, i = G.nearest(kinds, P, T, float(x[0]), float(x[1]), float(x[2]))
        return d, np.array([n0, n1, n2]), int(i)



@dataclass(frozen=True)
class Mesh(_Shape):
    """A closed triangle mesh: vertices (n, 3) [m] and faces (m, 3) with outward winding; load files with
    :meth:`load` (trimesh reads STL, OBJ, PLY…).

    Distance: the closest point over all triangles (exact). Inside/outside: from the normal of the closest
    triangle, exact for convex meshes including their edges and corners. Entry of a segment into the mesh grown by
    r: per triangle, the exact first contact of the segment with the triangle grown by a ball of radius r (two
    offset faces, three edge cylinders, three vertex spheres). Brute force over the triangles: meant for the few
    hundred triangles of a haptic scene.

    Attributes
    ----------
    vertices : numpy.ndarray, shape (n, 3)
        Vertex positions [m].
    faces : numpy.ndarray of int, shape (m, 3)
        Vertex indices per triangle, outward (counter-clockwise) winding.
    material : Material
        Its contact properties.
    name : str
        Label (for scenes, logs and the view).
    """

    vertices: np.ndarray
    faces: np.ndarray
    material: Material = field(default_factory=Material)
    name: str = "mesh"

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=float)
        f = np.asarray(self.faces)
        if v.ndim != 2 or v.shape[1] != 3 or not np.all(np.isfinite(v)):
            raise InputError(f"mesh vertices must be finite (n, 3), got shape {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3 or f.size == 0 or f.min() < 0 or f.max() >= v.shape[0]:
            raise InputError("mesh faces must be (m, 3) indices into the vertices")
        A, B, C = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        n = np.cross(B - A, C - A)
        area = np.linalg.norm(n, axis=1)
        if np.any(area == 0):
            raise InputError("mesh has degenerate (zero-area) triangles")
        tri = np.ascontiguousarray(np.stack([A, B, C, n / area[:, None]], axis=1))
        for name, val in (("vertices", v), ("faces", f), ("triangles", tri)):
            object.__setattr__(self, name, val)
        self._pack_self()

    @classmethod
    def load(cls, path, material: Material | None = None, scale: float = 1.0) -> "Mesh":  # noqa: ANN001
        """Load a closed mesh file with trimesh; ``scale`` turns its units into metres.

        Parameters
        ----------
        path : str or pathlib.Path
            The mesh file (STL, OBJ, PLY…); it must be closed (watertight).
        material : Material, optional
            Contact properties (default :class:`Material`).
        scale : float
            Metres per file unit (e.g. 1e-3 for a file in mm), > 0.

        Returns
        -------
        Mesh
            The mesh, named after the file's stem.
        """
        import trimesh

        if not (math.isfinite(scale) and scale > 0):
            raise InputError(f"mesh scale must be a finite number > 0, got {scale!r}")
        try:
            m = trimesh.load(path, force="mesh")
        except Exception as exc:  # noqa: BLE001 - trimesh raises many kinds
            raise InputError(f"cannot load mesh {path}: {exc}") from None
        if not m.is_watertight:
            raise InputError(f"mesh {path} is not closed (watertight): inside and outside are undefined")
        return cls(np.asarray(m.vertices) * scale, np.asarray(m.faces), material or Material(), Path(str(path)).stem)
