"""Haptic rendering for a spherical fingertip: god-object proxy, friction cone, soft-finger torsion.

Contact (god-object, Zilles & Salisbury 1995): the fingertip is a sphere of radius r, so contact is that of a point
(its centre) with the objects grown by r. The proxy is the point nearest the finger that stays outside every grown
object; it is found by moving it from where it was toward the finger, stopping at the first surface crossed
(sphere tracing on signed distances, so nothing is popped through at any speed), adding that surface's tangent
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

Units SI; the wrench returned is the one ON the finger, in world coordinates (see :mod:`frames` for the device frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["Material", "Plane", "Sphere", "Box", "Scene", "ContactState", "FingerContact", "RenderOutput", "twist_about",
           "scene_from_dict", "load_scene", "Mesh"]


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


def _vec(v: object, name: str, n: int = 3) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be {n} finite numbers, got {v!r}")
    return a


@dataclass(frozen=True)
class Plane:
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
        # arrays built once: the rendering tick must not rebuild them
        object.__setattr__(self, "_n", np.array(self.normal))
        object.__setattr__(self, "_d", float(np.array(self.point) @ self._n))

    def sdf(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        return float(x @ self._n) - self._d, self._n

    def enter(self, a: np.ndarray, u: np.ndarray, length: float, r: float) -> float | None:
        """Where the segment a + t u (0 ≤ t ≤ length) first enters the plane grown by r, if it does."""
        dn = float(u @ self._n)
        if dn >= 0:
            return None  # parallel or moving away
        d0 = float(a @ self._n) - self._d - r
        t = max(-d0 / dn, 0.0)
        return t if t <= length else None


@dataclass(frozen=True)
class Sphere:
    centre: tuple[float, float, float]
    radius: float
    material: Material = field(default_factory=Material)
    name: str = "sphere"

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", tuple(_vec(self.centre, "sphere centre")))
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"sphere radius must be a finite number > 0, got {self.radius!r}")
        object.__setattr__(self, "_c", np.array(self.centre))

    def sdf(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        d = x - self._c
        r = math.sqrt(float(d @ d))
        n = d / r if r > 0 else np.array([0.0, 0.0, 1.0])
        return r - self.radius, n

    def enter(self, a: np.ndarray, u: np.ndarray, length: float, r: float) -> float | None:
        w = a - self._c
        rho = self.radius + r
        b = float(w @ u)
        c0 = float(w @ w) - rho * rho
        disc = b * b - c0
        if disc < 0:
            return None
        t = -b - math.sqrt(disc)
        if t < 0:
            if c0 <= 1e-12 * rho * rho and b < 0:
                t = 0.0  # on the surface, moving in
            else:
                return None
        return t if t <= length else None


@dataclass(frozen=True)
class Box:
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
            if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9):
                raise ValueError("box rotation must be an orthonormal 3×3 matrix")
        object.__setattr__(self, "_R", R)
        object.__setattr__(self, "_c", np.array(self.centre))
        object.__setattr__(self, "_h", np.array(self.half_extents))
        # plain floats for the scalar distance function
        object.__setattr__(self, "_Rf", tuple(R.ravel().tolist()))
        object.__setattr__(self, "_cf", tuple(self._c.tolist()))
        object.__setattr__(self, "_hf", tuple(self._h.tolist()))

    def moved(self, centre: np.ndarray, rotation: np.ndarray) -> "Box":
        """The same box at a new pose, without re-validating (a moving body updates its box every tick)."""
        b = object.__new__(Box)
        R = np.asarray(rotation, dtype=float)
        c = np.asarray(centre, dtype=float)
        for name, value in (("centre", tuple(c.tolist())), ("half_extents", self.half_extents), ("yaw", 0.0),
                            ("material", self.material), ("name", self.name), ("rotation", None),
                            ("_R", R), ("_c", c), ("_h", self._h), ("_Rf", tuple(R.ravel().tolist())),
                            ("_cf", tuple(c.tolist())), ("_hf", self._hf)):
            object.__setattr__(b, name, value)
        return b

    def sdf(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        # Scalar arithmetic on purpose: this is the innermost call of the rendering tick, and numpy's per-call
        # overhead on 3-vectors costs more than the arithmetic.
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = self._Rf
        c0, c1, c2 = self._cf
        x0, x1, x2 = x.tolist()
        dx, dy, dz = x0 - c0, x1 - c1, x2 - c2
        p0 = r00 * dx + r10 * dy + r20 * dz
        p1 = r01 * dx + r11 * dy + r21 * dz
        p2 = r02 * dx + r12 * dy + r22 * dz
        h0, h1, h2 = self._hf
        q0, q1, q2 = abs(p0) - h0, abs(p1) - h1, abs(p2) - h2
        o0, o1, o2 = max(q0, 0.0), max(q1, 0.0), max(q2, 0.0)
        no = math.sqrt(o0 * o0 + o1 * o1 + o2 * o2)
        if no > 0:
            n0 = math.copysign(o0, p0) / no
            n1 = math.copysign(o1, p1) / no
            n2 = math.copysign(o2, p2) / no
            d = no
        else:
            n0 = n1 = n2 = 0.0
            if q0 >= q1 and q0 >= q2:
                n0, d = math.copysign(1.0, p0), q0
            elif q1 >= q2:
                n1, d = math.copysign(1.0, p1), q1
            else:
                n2, d = math.copysign(1.0, p2), q2
        return d, np.array([r00 * n0 + r01 * n1 + r02 * n2, r10 * n0 + r11 * n1 + r12 * n2, r20 * n0 + r21 * n1 + r22 * n2])

    def enter(self, a: np.ndarray, u: np.ndarray, length: float, r: float) -> float | None:
        """Slab test on the box grown by r along its axes, then, in an edge or corner region (where the grown box
        is rounded), sphere tracing on the exact distance from there. Scalar arithmetic: this is the hot path."""
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = self._Rf
        c0, c1, c2 = self._cf
        a0, a1, a2 = a.tolist()
        u0, u1, u2 = u.tolist()
        d0, d1, d2 = a0 - c0, a1 - c1, a2 - c2
        pa = (r00 * d0 + r10 * d1 + r20 * d2, r01 * d0 + r11 * d1 + r21 * d2, r02 * d0 + r12 * d1 + r22 * d2)
        pu = (r00 * u0 + r10 * u1 + r20 * u2, r01 * u0 + r11 * u1 + r21 * u2, r02 * u0 + r12 * u1 + r22 * u2)
        hf = self._hf
        t0, t1 = 0.0, length
        for k in range(3):
            h = hf[k] + r
            if abs(pu[k]) < 1e-15:
                if abs(pa[k]) > h:
                    return None
                continue
            ta, tb = (-h - pa[k]) / pu[k], (h - pa[k]) / pu[k]
            if ta > tb:
                ta, tb = tb, ta
            if ta > t0:
                t0 = ta
            if tb < t1:
                t1 = tb
            if t0 > t1:
                return None
        outside = sum(1 for k in range(3) if abs(pa[k] + t0 * pu[k]) > hf[k])
        if outside <= 1:
            d, n = self.sdf(a + t0 * u)
            return t0 if float(n @ u) < 0 or d - r < -1e-12 else None
        t = t0
        for _ in range(40):
            d, n = self.sdf(a + t * u)
            gap = d - r
            if gap <= 1e-10:
                return t if float(n @ u) < 0 else None
            t += gap
            if t > t1:
                return None
        return None


@dataclass(frozen=True)
class Scene:
    """Grounded objects (planes, spheres, boxes) the fingertip touches."""

    objects: tuple = ()

    def nearest(self, x: np.ndarray) -> tuple[float, np.ndarray, int]:
        """(signed distance, outward normal, object index) of the object nearest ``x``."""
        best, bn, bi = math.inf, np.array([0.0, 0.0, 1.0]), -1
        for i, o in enumerate(self.objects):
            d, n = o.sdf(x)
            if d < best:
                best, bn, bi = d, n, i
        return best, bn, bi


def twist_about(R: np.ndarray, axis: np.ndarray) -> float:
    """Twist angle [rad] of rotation matrix R about unit ``axis`` (swing-twist decomposition)."""
    w, v = _quat_from_matrix(R)
    proj = float(v @ axis)
    return 2.0 * math.atan2(proj, w)


def _quat_from_matrix(R: np.ndarray) -> tuple[float, np.ndarray]:
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        w = 0.25 * s
        v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / s
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k]) * 2
        v = np.zeros(3)
        v[i] = 0.25 * s
        v[j] = (R[j, i] + R[i, j]) / s
        v[k] = (R[k, i] + R[i, k]) / s
        w = (R[k, j] - R[j, k]) / s
    if w < 0:
        w, v = -w, -v
    return w, v


@dataclass
class ContactState:
    """What a fingertip contact remembers between ticks."""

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

    @property
    def normal_force(self) -> float:
        return float(self.force @ self.normal) if self.in_contact else 0.0

    @property
    def tangential_force(self) -> float:
        if not self.in_contact:
            return 0.0
        return float(np.linalg.norm(self.force - (self.force @ self.normal) * self.normal))


class FingerContact:
    """God-object proxy with friction cone and torsional proxy for one spherical fingertip.

    Parameters
    ----------
    scene : Scene
    radius : float
        Fingertip radius [m] (default 8 mm, as the paper's CHAI3D tool).
    contact_radius : float
        Radius a of the contact disc for the torsional friction bound (3π/16) μ a [m].
    torsional_stiffness : float
        k_θ [N·m/rad]; default k a² with the object's stiffness.
    torsion_slip : bool
        Let the torsional proxy slip at the friction bound (False: as in the paper, no slip).
    """

    def __init__(self, scene: Scene, start: object, *, radius: float = 0.008, contact_radius: float = 0.005,
                 torsional_stiffness: float | None = None, torsion_slip: bool = True) -> None:
        if not (math.isfinite(radius) and radius > 0):
            raise ValueError(f"fingertip radius must be > 0, got {radius}")
        if not (math.isfinite(contact_radius) and contact_radius > 0):
            raise ValueError(f"contact radius must be > 0, got {contact_radius}")
        self.scene = scene
        self.radius = radius
        self.contact_radius = contact_radius
        self.k_twist = torsional_stiffness
        self.torsion_slip = torsion_slip
        x0 = _vec(start, "finger start position")
        d, _, i = scene.nearest(x0)
        if d < radius:
            name = scene.objects[i].name if i >= 0 else "?"
            raise ValueError(f"the fingertip starts inside '{name}' ({(radius - d) * 1e3:.2f} mm deep): start it outside")
        self.state = ContactState(proxy=x0.copy())

    # -- geometry ------------------------------------------------------------------------------------------------

    def _first_hit(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """First point on the segment a→b where a grown object is entered (exact per shape), and its normal."""
        seg = b - a
        length = math.sqrt(float(seg @ seg))
        if length == 0:
            return None
        u = seg / length
        best, hit = math.inf, None
        for o in self.scene.objects:
            t = o.enter(a, u, length, self.radius)
            if t is not None and t < best:
                best, hit = t, o
        if hit is None:
            return None
        x = a + best * u
        _, n = hit.sdf(x)
        return x, n

    @staticmethod
    def _project(goal: np.ndarray, planes: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        """Nearest point to ``goal`` on the feasible side of every constraint plane (n·(x − p) ≥ 0)."""
        if not planes:
            return goal
        if len(planes) == 1:
            n, p = planes[0]
            return goal + max(0.0, float(n @ (p - goal))) * n
        best, best_d = None, math.inf
        m = len(planes)
        for mask in range(1, 1 << m):
            act = [planes[i] for i in range(m) if mask >> i & 1]
            N = np.array([n for n, _ in act])
            c = np.array([n @ p for n, p in act])
            # x = goal + Nᵀ λ with N x = c
            G = N @ N.T
            try:
                lam = np.linalg.solve(G, c - N @ goal)
            except np.linalg.LinAlgError:
                continue
            x = goal + N.T @ lam
            if all(n @ (x - p) >= -1e-12 for n, p in planes):
                d = float(np.linalg.norm(x - goal))
                if d < best_d:
                    best, best_d = x, d
        if all(n @ (goal - p) >= 0 for n, p in planes):
            return goal
        return best if best is not None else goal

    def _god_object(self, start: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, list]:
        """Move the proxy from ``start`` toward ``goal`` without entering any grown object.

        Each surface met adds its tangent plane as a constraint (up to three: edges and corners) and the proxy
        heads for the nearest point to the goal on the allowed side of them. On a curved surface the tangent
        plane leads away from the surface; when the proxy ends up off every constraining surface the planes
        are dropped and the search starts again from there, which walks it onto the surface point nearest the
        goal in a few rounds.
        """
        planes: list[tuple[np.ndarray, np.ndarray]] = []
        p = start.copy()
        for _ in range(12):
            target = self._project(goal, planes)
            hit = self._first_hit(p, target)
            if hit is None:
                if not planes:
                    return target, planes
                d, _, _ = self.scene.nearest(target)
                if d - self.radius <= 1e-9 or np.allclose(target, p, atol=1e-12):
                    return target, planes
                p, planes = target, []  # left the curved surface: re-linearise from here
                continue
            x, n = hit
            p = x
            planes.append((n, x))
            if len(planes) > 3:
                planes.pop(0)
        return p, planes

    def _push_out(self, x: np.ndarray) -> np.ndarray:
        """Safeguard: if ``x`` lies inside a grown object (where two surfaces meet at an angle the tangent-plane
        steps can cut a corner), move it out along the deepest object's normal until it is outside everything."""
        for _ in range(16):
            d, n, _ = self.scene.nearest(x)
            gap = d - self.radius
            if gap >= -1e-12:
                return x
            x = x + (-gap + 1e-12) * n
        return x

    # -- one tick ------------------------------------------------------------------------------------------------

    def carry(self, centre_old: np.ndarray, centre_new: np.ndarray, R_delta: np.ndarray, twist_delta: float) -> None:
        """Move a stuck contact with the object it touches (a moving body): the proxy rides on the surface and the
        torsional proxy turns with it."""
        if self.state.in_contact:
            self.state.proxy = R_delta @ (self.state.proxy - centre_old) + centre_new
            self.state.twist_proxy += twist_delta

    def update(self, finger: object, finger_rotation: np.ndarray | None = None) -> RenderOutput:
        """Render one tick for the fingertip centre ``finger`` [m] (and its orientation, for torsion)."""
        goal = _vec(finger, "finger position")
        st = self.state
        # frictionless proxy: from the previous proxy toward the finger
        free, planes = self._god_object(st.proxy, goal)
        free = self._push_out(free)
        d, n, idx = self.scene.nearest(free)
        held = free - goal
        if float(held @ held) <= 1e-24:  # nothing holds the proxy back: free space
            st.proxy, st.in_contact, st.sliding = free.copy(), False, False
            return RenderOutput(np.zeros(3), 0.0, n, free.copy(), 0.0, False, False, False)
        mat = self.scene.objects[idx].material
        # The frictionless force k (free − goal) defines the contact normal for friction (at an edge or corner it
        # is not any single face's normal), and its length the depth: then F_n = k·depth and F_t = k·|proxy − free|.
        gap = free - goal
        depth = math.sqrt(float(gap @ gap))
        if depth > 1e-15:
            n = gap / depth
        if not st.in_contact:
            st.proxy = free.copy()
            st.sliding = False
            if finger_rotation is not None:
                st.twist_proxy = twist_about(finger_rotation, n)
        # friction cone: the stuck proxy stays where it was, moved into the plane through the frictionless proxy
        # perpendicular to the normal
        stuck = st.proxy - float((st.proxy - free) @ n) * n
        t_vec = stuck - free
        t_len = math.sqrt(float(t_vec @ t_vec))
        limit_s = mat.static_friction * depth
        limit_d = mat.dynamic_friction * depth
        if st.sliding:
            if t_len <= limit_d:
                st.sliding = False
                target = stuck
            else:
                target = free + t_vec * (limit_d / t_len)
        else:
            if t_len <= limit_s:
                target = stuck
            else:
                st.sliding = True
                target = free + t_vec * (limit_d / t_len)
        # move from the frictionless proxy toward the friction target without entering anything
        hit = self._first_hit(free, target)
        proxy = self._push_out(target if hit is None else hit[0])
        st.proxy, st.in_contact = proxy, True
        force = mat.stiffness * (proxy - goal)
        # torsion about the contact normal
        torque = 0.0
        if finger_rotation is not None:
            k_t = self.k_twist if self.k_twist is not None else mat.stiffness * self.contact_radius**2
            phi_f = twist_about(finger_rotation, n)
            fn = max(float(force @ n), 0.0)
            mu = mat.dynamic_friction if st.twist_sliding else mat.static_friction
            tmax = 3 * math.pi / 16 * mu * self.contact_radius * fn
            diff = math.remainder(st.twist_proxy - phi_f, 2 * math.pi)
            if self.torsion_slip and k_t * abs(diff) > tmax:
                st.twist_sliding = True
                tmax_d = 3 * math.pi / 16 * mat.dynamic_friction * self.contact_radius * fn
                diff = math.copysign(tmax_d / k_t, diff)
                st.twist_proxy = phi_f + diff
            else:
                st.twist_sliding = False
            torque = k_t * diff
        return RenderOutput(force, torque, n, proxy.copy(), depth, st.sliding, st.twist_sliding, True)


# ----------------------------------------------------------------------------------------------- scene files

_SHAPES = {"plane": Plane, "sphere": Sphere, "box": Box}
_MATERIAL_KEYS = {"stiffness", "static_friction", "dynamic_friction", "damping"}


def scene_from_dict(data: dict, source: str = "scene", base_dir: Path | None = None) -> Scene:
    """Build a scene from plain data (what a TOML or JSON scene file holds)::

        [[objects]]
        type = "box"            # plane | sphere | box
        centre = [0.0, 0.0, -0.02]
        half_extents = [0.06, 0.06, 0.02]
        stiffness = 500.0       # N/m; static_friction, dynamic_friction, damping likewise
        static_friction = 2.0
        dynamic_friction = 1.8

    A ``type = "mesh"`` object names a closed mesh ``file`` (relative to the scene file) and an optional ``scale``
    to metres. SI units. Unknown types or keys, negative stiffness or friction, non-finite values: ValueError
    naming the object and the key.
    """
    if not isinstance(data, dict) or not isinstance(data.get("objects"), list) or not data["objects"]:
        raise ValueError(f"{source}: a scene needs a non-empty list 'objects'")
    objs = []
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
                objs.append(Mesh.load(mfile, mat, float(spec.get("scale", 1.0))))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{where} (mesh): {exc}") from None
            continue
        if kind not in _SHAPES:
            raise ValueError(f"{where}: unknown type {kind!r}; known: {sorted(_SHAPES) + ['mesh']}")
        cls = _SHAPES[kind]
        geom_keys = {f for f in cls.__dataclass_fields__ if not f.startswith("_")} - {"material", "rotation"}
        unknown = set(spec) - geom_keys - _MATERIAL_KEYS - {"type"}
        if unknown:
            raise ValueError(f"{where} ({kind}): unknown key(s) {sorted(unknown)}")
        try:
            mat = Material(**{k: spec[k] for k in _MATERIAL_KEYS if k in spec})
            geom = {k: spec[k] for k in geom_keys if k in spec}
            for k, v in geom.items():
                if isinstance(v, list):
                    geom[k] = tuple(v)
            geom.setdefault("name", f"{kind}{i}")
            objs.append(cls(material=mat, **geom))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where} ({kind}): {exc}") from None
    return Scene(tuple(objs))


def load_scene(path) -> Scene:  # noqa: ANN001 - str or Path
    """Read a scene from a ``.toml`` or ``.json`` file (see :func:`scene_from_dict`)."""
    import json
    import tomllib
    from pathlib import Path

    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ValueError(f"cannot read scene file {p}: {exc.strerror or exc}") from None
    try:
        data = json.loads(raw) if p.suffix.lower() == ".json" else tomllib.loads(raw.decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"scene file {p} is not valid {'JSON' if p.suffix.lower() == '.json' else 'TOML'}: {exc}") from None
    return scene_from_dict(data, str(p), p.parent)


# ----------------------------------------------------------------------------------------------- triangle meshes


def _closest_on_triangles(x: np.ndarray, A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Closest point to each x (m, 3) on each triangle (A, B, C: (m, 3)) by the triangle's Voronoi regions
    (Ericson, Real-Time Collision Detection, §5.1.5), vectorised over the triangles."""
    ab, ac = B - A, C - A
    ap, bp, cp = x - A, x - B, x - C
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        out = A + ab * (vb / denom)[:, None] + ac * (vc / denom)[:, None]  # inside the face
        e = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        out = np.where(e[:, None], A + (d1 / (d1 - d3))[:, None] * ab, out)
        e = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        out = np.where(e[:, None], A + (d2 / (d2 - d6))[:, None] * ac, out)
        e = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
        out = np.where(e[:, None], B + ((d4 - d3) / ((d4 - d3) + (d5 - d6)))[:, None] * (C - B), out)
    out = np.where(((d1 <= 0) & (d2 <= 0))[:, None], A, out)
    out = np.where(((d3 >= 0) & (d4 <= d3))[:, None], B, out)
    out = np.where(((d6 >= 0) & (d5 <= d6))[:, None], C, out)
    return out


@dataclass(frozen=True)
class Mesh:
    """A closed triangle mesh: vertices (n, 3) [m] and faces (m, 3) with outward winding; load files with
    :meth:`load` (trimesh reads STL, OBJ, PLY…).

    Distance: the closest point over all triangles (exact). Inside/outside: from the normal of the closest
    triangle, exact for convex meshes including their edges and corners. Entry of a segment into the mesh grown by
    r: the distance to one triangle along a line is a convex function of the line parameter, so per triangle a
    golden-section search finds its minimum and a bisection the first point at distance r — vectorised over the
    triangles, exact to 1e-9 of the segment. Brute force over all triangles: meant for the few hundred
    triangles of a haptic scene, and slower than the analytic shapes.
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
        for name, val in (("vertices", v), ("faces", f), ("_A", A), ("_B", B), ("_C", C), ("_N", n / area[:, None])):
            object.__setattr__(self, name, val)

    @classmethod
    def load(cls, path, material: Material | None = None, scale: float = 1.0) -> "Mesh":  # noqa: ANN001
        """Load a closed mesh file with trimesh; ``scale`` turns its units into metres."""
        import trimesh

        try:
            m = trimesh.load(path, force="mesh")
        except Exception as exc:  # noqa: BLE001 - trimesh raises many kinds
            raise ValueError(f"cannot load mesh {path}: {exc}") from None
        if not m.is_watertight:
            raise ValueError(f"mesh {path} is not closed (watertight): inside and outside are undefined")
        return cls(np.asarray(m.vertices) * scale, np.asarray(m.faces), material or Material(), Path(str(path)).stem)

    def _dist(self, pts: np.ndarray) -> np.ndarray:
        cp = _closest_on_triangles(pts, self._A, self._B, self._C)
        d = pts - cp
        return np.sqrt(np.einsum("ij,ij->i", d, d))

    def sdf(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        x = np.asarray(x, dtype=float)
        cp = _closest_on_triangles(np.broadcast_to(x, self._A.shape), self._A, self._B, self._C)
        diff = x - cp
        dist = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        k = int(np.argmin(dist))
        d = float(dist[k])
        n = diff[k] / d if d > 0 else self._N[k]
        if float(diff[k] @ self._N[k]) < 0:
            return -d, -n
        return d, n

    def enter(self, a: np.ndarray, u: np.ndarray, length: float, r: float) -> float | None:
        m = self._A.shape[0]
        lo, hi = np.zeros(m), np.full(m, length)
        g = (math.sqrt(5) - 1) / 2
        # golden-section search for each triangle's closest approach along the segment (a convex function)
        x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
        f1 = self._dist(a + x1[:, None] * u)
        f2 = self._dist(a + x2[:, None] * u)
        for _ in range(60):
            left = f1 < f2
            f1_old = f2  # when the minimum is to the right, the old x2 becomes the new x1
            hi = np.where(left, x2, hi)
            lo = np.where(left, lo, x1)
            x2n = np.where(left, x1, lo + g * (hi - lo))
            x1n = np.where(left, hi - g * (hi - lo), x2)
            f2 = np.where(left, f1, self._dist(a + x2n[:, None] * u))
            f1 = np.where(left, self._dist(a + x1n[:, None] * u), f1_old)
            x1, x2 = x1n, x2n
            if float(np.max(hi - lo)) < 1e-9 * max(length, 1e-12):
                break
        tmin = (lo + hi) / 2
        fmin = self._dist(a + tmin[:, None] * u)
        f0 = self._dist(np.broadcast_to(a, self._A.shape))
        cand = fmin <= r
        if not np.any(cand):
            return None
        # already within r at the start (resting on the surface): a hit only if the segment heads closer
        if np.any(cand & (f0 <= r + 1e-10)):
            resting = cand & (f0 <= r + 1e-10)
            if np.any(fmin[resting] < f0[resting] - 1e-10):
                return 0.0
            cand &= ~resting
            if not np.any(cand):
                return None
        blo, bhi = np.zeros(m), tmin.copy()
        for _ in range(60):
            mid = (blo + bhi) / 2
            inside = self._dist(a + mid[:, None] * u) <= r
            bhi = np.where(inside, mid, bhi)
            blo = np.where(inside, blo, mid)
        t = float(np.min(np.where(cand, bhi, np.inf)))
        return t if t <= length else None
