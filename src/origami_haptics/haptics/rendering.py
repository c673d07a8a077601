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

All of it is computed by the compiled kernels of :mod:`_kernels` on a packed copy of the scene (built once
per :class:`Scene`); the classes here validate, pack and unpack. One rendering tick of the demo scenes takes a few
microseconds, meshes included (their entry test is the exact ray against the triangle grown by the fingertip).
Moving objects: :meth:`Scene.replace` gives the scene with one object at a new pose, repacking only that object;
:mod:`bodies` integrates dynamic rigid bodies.

Units SI; the wrench returned is the one ON the finger, in world coordinates (see :mod:`frames` for the device frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from origami_haptics.haptics import _kernels as RK
from origami_haptics.haptics.scenefile import BODY_KEYS, load_scene, objects_from_dict, scene_from_dict  # noqa: F401
from origami_haptics.haptics.scenefile import _read_scene_file  # noqa: F401
from origami_haptics.haptics.shapes import Box, Material, Mesh, Plane, Scene, Sphere, _vec  # noqa: F401

__all__ = ["Material", "Plane", "Sphere", "Box", "Scene", "ContactState", "FingerContact", "RenderOutput", "twist_about",
           "scene_from_dict", "load_scene", "objects_from_dict", "Mesh", "BODY_KEYS"]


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
    passivity_scale: float = 1.0  # the passivity controller's factor α ∈ [0, 1] on the displayed wrench
    port_energy: float = 0.0  # energy [J] the finger has put into the rendering port in this contact (observer)

    @property
    def normal_force(self) -> float:
        return float(self.force @ self.normal) if self.in_contact else 0.0

    @property
    def tangential_force(self) -> float:
        if not self.in_contact:
            return 0.0
        return float(np.linalg.norm(self.force - (self.force @ self.normal) * self.normal))


_IDENTITY = np.eye(3)
_ZERO3 = np.zeros(3)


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
    passivity : bool
        The passivity observer and controller on the port to the finger (default on; see :mod:`_kernels`): the
        wrench is scaled down whenever, with the finger moving on as in the last tick, the port would put out more
        energy than it has taken in (zero-order hold included).
    """

    def __init__(self, scene: Scene, start: object, *, radius: float = 0.008, contact_radius: float = 0.005,
                 torsional_stiffness: float | None = None, torsion_slip: bool = True, rate: float = 1900.0,
                 passivity: bool = True) -> None:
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
        self.passivity = bool(passivity)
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
                       bool(self.torsion_slip), self.dt, self.passivity, _ZERO3, _ZERO3, 0.0, self._out)
        return _output(self._out)

    @property
    def params(self) -> tuple[float, float, float, bool, bool]:
        """(radius, contact radius, torsional stiffness or −1 for the default, torsion slip, passivity) for the
        kernels."""
        return (self.radius, self.contact_radius, -1.0 if self.k_twist is None else float(self.k_twist),
                bool(self.torsion_slip), self.passivity)


def _output(o: np.ndarray) -> RenderOutput:
    """A kernel's output row as a :class:`RenderOutput`."""
    return RenderOutput(o[0:3].copy(), float(o[RK.O_TORQUE]), o[4:7].copy(), o[7:10].copy(), float(o[RK.O_DEPTH]),
                        bool(o[RK.O_SLIDING]), bool(o[RK.O_TWIST_SLIDING]), bool(o[RK.O_CONTACT]),
                        int(o[RK.O_OBJECT]), float(o[RK.O_PC_SCALE]), float(o[RK.O_ENERGY]))

