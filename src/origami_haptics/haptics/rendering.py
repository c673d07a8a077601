"""Haptic rendering for a spherical fingertip: god-object proxy, friction cone and limit surface, soft-finger
torsion, and a passivity controller on the port to the finger.

Contact (god-object, Zilles & Salisbury 1995): the fingertip is a sphere of radius r, so contact is that of a point
(its centre) with the objects grown by r. The proxy is the point nearest the finger that stays outside every grown
object; it is found by moving it from where it was toward the finger, stopping at the first surface crossed
(exact segment entry tests per shape, so nothing is popped through at any speed), adding that surface's tangent
plane as a constraint and repeating with up to three planes (edges and corners). A segment that starts on (or a
rounding error inside) a grown surface enters it only if it heads deeper: every grown primitive is convex, and a mesh is tested
triangle by triangle, each grown triangle convex (the grown mesh is not, unless the mesh is), so one that
does not head in never gets deeper, and a proxy resting on a sphere or an edge slides instead of stalling. On a
curved surface the search re-linearises until a round no longer moves the proxy (then on a frictionless sphere
the proxy is the nearest surface point to 1e-10 m, |F| = k·depth).

Friction (friction cone, Harwin & Melder 2002): the frictionless proxy is where the finger would be pushed without
friction; the rendered proxy sticks while the tangential spring force stays inside the static cone
(|F_t| ≤ μ_s F_n), and while sliding is dragged to the dynamic cone's edge (|F_t| = μ_d F_n), sticking again once
the force falls inside the dynamic cone: |F_t| ≤ μ F_n at every tick.

Torsion (soft-finger proxy, Barbagli, Frisoli, Salisbury & Bergamasco 2004): a torsional proxy angle about the
contact normal; torque = k_θ (proxy twist − finger twist), k_θ = k a²/2 by default. Its friction bound for a uniform
pressure over a contact disc of radius a is τ_max = (2/3) μ a F_n (:mod:`contact` owns both and says why uniform,
docs/device-facts.md §4 soft.uniform). Shear and torsion share
one contact, so they slip together on the elliptical limit surface of Howe & Cutkosky (§4 soft.limit):
(F_t/(μF_n))² + (τ/τ_max)² ≤ 1, static μ_s to start slipping, dynamic μ_d while sliding, the trial wrench returned
onto the ellipse along its normal (maximum dissipation). The paper did not model torsional slip; ``torsion_slip=False`` reproduces that
(the linear cone alone then applies). The contact radius is a constant, or with ``hertz_load`` grows with the
load as Hertz's a ∝ F_n^⅓ (then τ_max ∝ F_n^(4/3)).

Passivity (Hannaford & Ryu 2002): the wrench is held over each tick (zero-order hold), and a sampled spring then
puts out about k·D·v·T more energy than it took in over an in/out cycle. An observer sums the exact held-wrench
energy of past ticks; a controller scales the next wrench by α ∈ [0, 1] so that, for the finger moving on as it
did (with a margin for the change of its step), the port never puts out more than it has taken in. See
:func:`_kernels.render_tick`.

All of it is computed by the compiled kernels of :mod:`_kernels` on a packed copy of the scene (built once
per :class:`Scene`); the classes here validate, pack and unpack. One rendering tick of the demo scenes takes
about 10 µs, meshes included (their entry test is the exact ray against the triangle grown by the fingertip).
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
from origami_haptics.errors import InputError

__all__ = ["Material", "Plane", "Sphere", "Box", "Scene", "ContactState", "FingerContact", "RenderOutput", "twist_about",
           "scene_from_dict", "load_scene", "objects_from_dict", "Mesh", "BODY_KEYS"]


def twist_about(R: np.ndarray, axis: np.ndarray) -> float:
    """Twist angle [rad] of rotation matrix R about unit ``axis`` (swing-twist decomposition).

    Parameters
    ----------
    R : array_like, shape (3, 3)
        A rotation matrix (dimensionless).
    axis : array_like, shape (3,)
        Unit axis (dimensionless).

    Returns
    -------
    float
        The twist [rad].
    """
    a = np.asarray(axis, dtype=float)
    return float(RK.twist_about(np.ascontiguousarray(R, dtype=float), float(a[0]), float(a[1]), float(a[2])))


@dataclass
class ContactState:
    """What a fingertip contact remembers between ticks (a view of the kernel's state array).

    Attributes
    ----------
    proxy : numpy.ndarray, shape (3,)
        The god-object proxy, world frame [m].
    sliding, twist_sliding : bool
        The contact slips in shear; the torsional proxy slips.
    in_contact : bool
        The proxy is held on a surface.
    twist_proxy : float
        The torsional proxy's angle about the contact normal [rad].
    """

    proxy: np.ndarray
    sliding: bool = False
    in_contact: bool = False
    twist_proxy: float = 0.0
    twist_sliding: bool = False


@dataclass(frozen=True)
class RenderOutput:
    """One rendering tick: the wrench ON the finger in world coordinates and what produced it.

    Attributes
    ----------
    force : numpy.ndarray, shape (3,)
        Force on the finger, world frame [N].
    torque_normal : float
        Torque on the finger about the contact normal [N·m].
    normal : numpy.ndarray, shape (3,)
        Contact normal, outward unit vector (dimensionless).
    proxy : numpy.ndarray, shape (3,)
        The god-object proxy, world frame [m].
    penetration : float
        Depth of the fingertip centre behind the proxy [m].
    sliding, twist_sliding, in_contact : bool
        Shear slip, torsional slip, contact.
    object_index : int
        The scene object touched (−1: none).
    passivity_scale : float
        The passivity controller's factor α ∈ [0, 1] on the displayed wrench (dimensionless).
    port_energy : float
        Energy the finger has put into the rendering port in this contact (observer) [J].
    """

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
        """Force along the contact normal [N] (0 out of contact)."""
        return float(self.force @ self.normal) if self.in_contact else 0.0

    @property
    def tangential_force(self) -> float:
        """Magnitude of the force across the contact normal [N] (0 out of contact)."""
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
    start : array_like, shape (3,)
        The fingertip centre's starting position [m], outside every object (grown by ``radius``).
    radius : float
        Fingertip radius [m] (default 8 mm, as the paper's CHAI3D tool).
    contact_radius : float
        Radius a of the contact disc for the torsional friction bound (2/3) μ a F_n and the default k_θ [m].
    torsional_stiffness : float
        k_θ [N·m/rad]; default k a²/2 with the object's stiffness (:func:`contact.disc_torsion`).
    torsion_slip : bool
        Let the torsional proxy slip at the friction bound (False: as in the paper, no slip).
    rate : float
        Rendering rate [Hz]: the finger's velocity for the materials' damping is its displacement per tick times
        this (default: 1900 Hz, the paper's loop).
    hertz_load : float, optional
        Load [N] at which the contact radius is ``contact_radius``; given, the radius for the friction bounds grows
        as Hertz contact does, a = contact_radius (F_n / hertz_load)^⅓ (default: constant radius).
    passivity : bool
        The passivity observer and controller on the port to the finger (default on; see :mod:`_kernels`): the
        wrench is scaled down whenever, with the finger moving on as in the last tick, the port would put out more
        energy than it has taken in (zero-order hold included).
    """

    def __init__(self, scene: Scene, start: object, *, radius: float = 0.008, contact_radius: float = 0.005,
                 torsional_stiffness: float | None = None, torsion_slip: bool = True, rate: float = 1900.0,
                 passivity: bool = True, hertz_load: float | None = None) -> None:
        if not (math.isfinite(radius) and radius > 0):
            raise InputError(f"fingertip radius must be > 0, got {radius}")
        if not (math.isfinite(contact_radius) and contact_radius > 0):
            raise InputError(f"contact radius must be > 0, got {contact_radius}")
        if not (math.isfinite(rate) and rate > 0):
            raise InputError(f"rendering rate must be a finite number > 0 Hz, got {rate}")
        self.dt = 1.0 / float(rate)
        if torsional_stiffness is not None and not (math.isfinite(torsional_stiffness) and torsional_stiffness >= 0):
            raise InputError(f"torsional stiffness must be a finite number >= 0, got {torsional_stiffness}")
        self.scene = scene
        self.radius = float(radius)
        self.contact_radius = float(contact_radius)
        self.k_twist = torsional_stiffness
        self.torsion_slip = torsion_slip
        self.passivity = bool(passivity)
        if hertz_load is not None and not (math.isfinite(hertz_load) and hertz_load > 0):
            raise InputError(f"Hertz reference load must be a finite number > 0 N, got {hertz_load}")
        self.hertz_load = -1.0 if hertz_load is None else float(hertz_load)
        x0 = _vec(start, "finger start position")
        d, _, i = scene.nearest(x0)
        if d < radius:
            name = scene.objects[i].name if i >= 0 else "?"
            raise InputError(f"the fingertip starts inside '{name}' ({(radius - d) * 1e3:.2f} mm deep): start it outside")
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
        torsional proxy turns with it.

        Parameters
        ----------
        centre_old, centre_new : array_like, shape (3,)
            The object's centre before and after the move [m].
        R_delta : array_like, shape (3, 3)
            The object's rotation over the move (dimensionless).
        twist_delta : float
            Its turn about the contact normal over the move [rad].
        """
        RK.carry_state(self._state, np.asarray(centre_old, dtype=float), np.asarray(centre_new, dtype=float),
                       np.ascontiguousarray(R_delta, dtype=float), float(twist_delta))

    def update(self, finger: object, finger_rotation: np.ndarray | None = None) -> RenderOutput:
        """Render one tick for the fingertip centre ``finger`` [m] (and its orientation, for torsion).

        Parameters
        ----------
        finger : array_like, shape (3,)
            The fingertip centre, world frame [m].
        finger_rotation : array_like, shape (3, 3), optional
            The fingertip's orientation in the world (dimensionless); None: no torsion from twisting.

        Returns
        -------
        RenderOutput
            The wrench on the finger [N, N·m] and the contact's state.
        """
        g = self._goal
        try:
            g[0], g[1], g[2] = finger
        except (TypeError, ValueError):
            raise InputError(f"finger position must be 3 finite numbers, got {finger!r}") from None
        if not (math.isfinite(g[0]) and math.isfinite(g[1]) and math.isfinite(g[2])):
            raise InputError(f"finger position must be 3 finite numbers, got {finger!r}")
        has_r = finger_rotation is not None
        R = np.ascontiguousarray(finger_rotation, dtype=float) if has_r else _IDENTITY
        kinds, P, M, T = self.scene.packed
        kt = -1.0 if self.k_twist is None else float(self.k_twist)
        RK.render_tick(kinds, P, M, T, self._state, g, R, has_r, self.radius, self.contact_radius, kt,
                       bool(self.torsion_slip), self.dt, self.passivity, _ZERO3, _ZERO3, 0.0,
                       self.hertz_load, self._out)
        return _output(self._out)

    @property
    def params(self) -> tuple[float, float, float, bool, bool, float]:
        """(radius, contact radius, torsional stiffness or −1 for the default, torsion slip, passivity, Hertz
        reference load or −1) for the kernels."""
        return (self.radius, self.contact_radius, -1.0 if self.k_twist is None else float(self.k_twist),
                bool(self.torsion_slip), self.passivity, self.hertz_load)


def _output(o: np.ndarray) -> RenderOutput:
    """A kernel's output row as a :class:`RenderOutput`."""
    return RenderOutput(o[0:3].copy(), float(o[RK.O_TORQUE]), o[4:7].copy(), o[7:10].copy(), float(o[RK.O_DEPTH]),
                        bool(o[RK.O_SLIDING]), bool(o[RK.O_TWIST_SLIDING]), bool(o[RK.O_CONTACT]),
                        int(o[RK.O_OBJECT]), float(o[RK.O_PC_SCALE]), float(o[RK.O_ENERGY]))

