"""Dynamic rigid bodies for haptic scenes: boxes and spheres with mass, inertia and gravity, pushed by the
fingertips' reaction forces and torsion, resting on the grounded planes of the scene.

A :class:`World` holds the grounded objects (any shape of :mod:`rendering`) and the bodies, and gives the
:class:`rendering.Scene` of both at the present instant (grounded objects first, then one shape per body). Each
:meth:`World.step`:

0. renders every fingertip against the scene (:func:`_kernels.render_tick`);
1. takes every fingertip contact that touches a body and applies its reaction to that body: minus the force the
   rendering puts on the finger, at the contact point (proxy − r n), and minus its torsion about the normal;
2. adds gravity and the ground: at each of a box's eight corners (a sphere's lowest point) below a grounded plane,
   a penalty spring-damper along the plane's normal and Coulomb friction opposing the point's sliding, capped at
   what would stop that sliding within the step, with the point's effective mass (the explicit step would
   otherwise overshoot and chatter);
3. integrates the centre by semi-implicit Euler (v, then x) and the rotation by a kick of the world angular
   momentum with the torque's impulse followed by a symplectic splitting of the free rotation
   (:func:`_body_kernels._rotate_free`): torque-free, undamped, it keeps the angular momentum to rounding and the
   energy to O(Δt²) without drift (explicit Euler on Euler's equations gained 0.82 % in 2 s); while a body touches
   the ground a step may not add energy beyond the fingers' work (the penalty spring sampled across its switching
   instants did, up to 1.9 % a bounce). A little angular damping, of the order of air drag, slows a free spin;
4. carries each finger that sticks to a body along with it (proxy and torsional proxy), so a held object does not
   slide out of a grasp because it moved; a stuck contact is damped on the relative motion of finger and body
   (:attr:`RigidBody.contact_damping`), or a held body would ring on the contacts' tangential springs.

The compiled parts are in :mod:`_body_kernels`.

All of it is one compiled call per tick (:meth:`World.tick`). Bodies touch grounded planes and fingers; body-body
contact and bodies resting on grounded boxes or meshes are not modelled.
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics.haptics import _kernels as RK
from origami_haptics.haptics.kinds import ShapeKind
from origami_haptics.haptics._geometry import nearest
from origami_haptics.haptics._godobject import push_out
from origami_haptics.haptics._body_kernels import (_CD, _CG, _DANG, _I, _KG, _KIND, _MASS, _MUG, _SIZE,  # noqa: F401
                                                  NB_PAR, NB_STATE, body_step, move_grounded,
                                                  move_grounded_rows, world_tick)
from origami_haptics.haptics.rendering import FingerContact, RenderOutput, _output
from origami_haptics.haptics.rigid import RigidBody
from origami_haptics.haptics.shapes import Box, Plane, Scene, Sphere
from origami_haptics.errors import InputError
from origami_haptics._util.rotations import quat_to_matrix

__all__ = ["RigidBody", "World", "world_from_dict", "load_world"]


class World:
    """Grounded objects, dynamic bodies and the fingertips that touch them (see the module docstring).

    Parameters
    ----------
    grounded : sequence of shapes
        Planes, boxes, spheres, meshes that do not move; the planes are also the ground the bodies rest on.
    bodies : sequence of RigidBody
        The dynamic bodies (their shapes follow the grounded objects in :attr:`scene`).
    gravity : float
        Gravitational acceleration [m/s²], along −z.

    Examples
    --------
    >>> from origami_haptics.haptics.rendering import Box, Plane
    >>> w = World([Plane()], [RigidBody(Box((0, 0, 0.05), (0.01, 0.01, 0.01)), mass=0.02)])
    >>> finger = w.add_finger([0.0, 0.0, 0.1])
    >>> outs = w.tick([[0.0, 0.0, 0.1]], dt=1 / 1900)      # render the finger, step the block
    """

    def __init__(self, grounded: tuple | list, bodies: tuple | list = (), *, gravity: float = 9.81) -> None:
        if not (math.isfinite(gravity) and gravity >= 0):
            raise InputError(f"gravity must be a finite number >= 0, got {gravity!r}")
        self.grounded = tuple(grounded)
        self.bodies = list(bodies)
        for b in self.bodies:
            if not isinstance(b, RigidBody):
                raise InputError(f"bodies must be RigidBody objects, got {type(b).__name__}")
        self.gravity = float(gravity)
        planes = [o for o in self.grounded if isinstance(o, Plane)]
        self._planes = np.array([[*p.normal, float(np.dot(p.point, p.normal))] for p in planes]).reshape(-1, 4)
        self._kinds, P, M, self._T = Scene(self.grounded + tuple(b.shape for b in self.bodies)).packed
        self._P, self._M = P.copy(), M.copy()  # the world's own: body rows change every tick
        self._bpar = np.array([b.par for b in self.bodies]).reshape(-1, NB_PAR)
        self._bstate = np.array([b.state for b in self.bodies]).reshape(-1, NB_STATE)
        for i, b in enumerate(self.bodies):
            b.state = self._bstate[i]  # each body's state is a view of the world's array
        self.fingers: list[FingerContact] = []
        self._fstate = np.zeros((0, RK.NSTATE))
        self._fpar = np.zeros((0, 6))
        self._has_r = np.zeros(0, dtype=np.bool_)
        self._Rs = np.zeros((0, 3, 3))
        self._goals = np.zeros((0, 3))
        self.out = np.zeros((0, RK.NOUT))
        self._move = np.zeros(12)  # move_object's centre and rotation for the kernel (it runs every tick)
        self._all_r = False  # whether every finger's _has_r is set (tick with an array of rotations sets them once)
        self._kernel_args: tuple | None = None  # kernel_arrays()'s tuple, until a finger is added
        self._sync_rows()

    def _sync_rows(self) -> None:
        first = len(self.grounded)
        for b, st in enumerate(self._bstate):
            row = self._P[first + b]
            row[0:3] = st[0:3]
            if self._bpar[b, _KIND] == ShapeKind.BOX:
                row[6:15] = quat_to_matrix(st[3:7]).ravel()

    @property
    def scene(self) -> Scene:
        """The scene at this instant: grounded objects, then each body's shape at its pose (index
        ``len(grounded) + b``)."""
        sc = object.__new__(Scene)
        objs = self.grounded + tuple(b.shape_now() for b in self.bodies)
        object.__setattr__(sc, "objects", objs)
        object.__setattr__(sc, "_packed", (self._kinds, self._P.copy(), self._M, self._T))
        return sc

    def clearance(self, x: float, y: float, z: float) -> float:
        """Signed distance [m] from the point (x, y, z) [m] to the nearest object of the world as it is now (grounded
        objects and bodies; negative inside): what a new fingertip's start is tested against, without building the
        scene.

        Parameters
        ----------
        x, y, z : float
            The point [m].

        Returns
        -------
        float
            Signed distance [m].
        """
        return nearest(self._kinds, self._P, self._T, float(x), float(y), float(z))[0]

    def body_index(self, scene_index: int) -> int | None:
        """The body whose shape is scene object ``scene_index``, or None for a grounded object.

        Parameters
        ----------
        scene_index : int
            Index in :attr:`scene`'s objects.

        Returns
        -------
        int or None
            Index in :attr:`bodies`, or None.
        """
        b = scene_index - len(self.grounded)
        return b if 0 <= b < len(self.bodies) else None

    def add_finger(self, start: object, **kw: object) -> FingerContact:
        """A fingertip contact in this world (keywords as :class:`rendering.FingerContact`), rendered by
        :meth:`tick`; its state lives in the world's arrays.

        Parameters
        ----------
        start : array_like, shape (3,)
            The fingertip centre's starting position [m], outside every object.
        **kw
            Keywords of :class:`~origami_haptics.haptics.rendering.FingerContact` (radius [m], rate [Hz], ...).

        Returns
        -------
        FingerContact
            The new contact.
        """
        fc = FingerContact(self.scene, start, **kw)
        self.fingers.append(fc)
        self._fstate = np.vstack([self._fstate, fc._state[None, :]])
        for i, f in enumerate(self.fingers):
            f._state = self._fstate[i]
        r, a, kt, slip, passive, hertz = fc.params
        self._fpar = np.vstack([self._fpar, [[r, a, kt, float(slip), float(passive), hertz]]])
        self._has_r = np.append(self._has_r, False)
        self._all_r = False
        self._Rs = np.concatenate([self._Rs, np.eye(3)[None]])
        self._goals = np.vstack([self._goals, fc._state[None, 0:3]])
        self.out = np.zeros((len(self.fingers), RK.NOUT))
        self._kernel_args = None  # its arrays were replaced
        return fc

    def tick(self, goals: object, rotations: list | None = None, *, dt: float) -> np.ndarray:
        """Render every finger at ``goals`` (n, 3) [m] (orientations ``rotations``, each 3 × 3 or None), then step
        the bodies by ``dt`` [s]; one compiled call. Returns the output rows (see :mod:`_kernels`;
        :meth:`output` turns one into a :class:`rendering.RenderOutput`).

        Parameters
        ----------
        goals : array_like, shape (n, 3)
            Fingertip centres, one per finger in the order added [m].
        rotations : list of (array_like, shape (3, 3), or None), or numpy.ndarray, shape (n, 3, 3), optional
            Their orientations (dimensionless); None: no torsion from twisting.
        dt : float
            Time step [s], > 0.

        Returns
        -------
        numpy.ndarray, shape (n, 21)
            The kernels' output rows (force [N], torque about the normal [N·m], normal, proxy [m], depth [m],
            flags, object index, passivity scale, port energy [J]); the world's own array, overwritten next tick.
        """
        if not (math.isfinite(dt) and dt > 0):
            raise InputError(f"dt must be a finite number > 0 s, got {dt!r}")
        n = len(self.fingers)
        g = np.asarray(goals, dtype=float).reshape(n, 3)
        if not all(map(math.isfinite, g.ravel().tolist())):  # plain floats: a few numbers, every tick
            raise InputError("finger positions must be finite")
        self._goals[:] = g
        if isinstance(rotations, np.ndarray):  # every finger's, at once (the haptic pipeline's per-tick form)
            self._Rs[:] = rotations.reshape(n, 3, 3)
            if not self._all_r:
                self._has_r[:] = True
                self._all_r = True
        else:
            self._all_r = False
            for i in range(n):
                R = None if rotations is None else rotations[i]
                self._has_r[i] = R is not None
                if R is not None:
                    self._Rs[i] = R
        world_tick(self._kinds, self._P, self._M, self._T, self._fstate, self._goals, self._Rs, self._has_r,
                   self._fpar, self.out, self._bpar, self._bstate, self._planes, len(self.grounded), self.gravity, dt)
        return self.out

    def kernel_arrays(self) -> tuple:
        """The arrays :func:`_body_kernels.world_tick` steps, in its argument order up to ``dt`` (kinds, packed
        scene rows, meshes, fingertip states, goals, rotations, rotation flags, fingertip parameters, output rows,
        body parameters, body states, planes, number of grounded objects, gravity), for a compiled caller that
        steps the world inside its own kernel (the haptic pipeline's rendering tick, ``control._scene_kernels``),
        writing the goals and rotations and setting every rotation flag itself. The same tuple until a finger is
        added (which replaces the arrays).

        Returns
        -------
        tuple
        """
        if self._kernel_args is None:
            self._kernel_args = (self._kinds, self._P, self._M, self._T, self._fstate, self._goals, self._Rs,
                                 self._has_r, self._fpar, self.out, self._bpar, self._bstate, self._planes,
                                 len(self.grounded), self.gravity)
        return self._kernel_args

    def step(self, dt: float) -> None:
        """Advance the bodies by ``dt`` [s] with no fingers rendered (they keep their state).

        Parameters
        ----------
        dt : float
            Time step [s], > 0.
        """
        if not (math.isfinite(dt) and dt > 0):
            raise InputError(f"dt must be a finite number > 0 s, got {dt!r}")
        z = np.zeros((0, RK.NOUT))
        world_tick(self._kinds, self._P, self._M, self._T, self._fstate[:0], self._goals[:0], self._Rs[:0],
                   self._has_r[:0], self._fpar[:0], z, self._bpar, self._bstate, self._planes, len(self.grounded),
                   self.gravity, dt)

    def move_object(self, index: int, centre: np.ndarray, rotation: np.ndarray | None = None) -> None:
        """Move grounded object ``index`` to ``centre`` (and a box to ``rotation``), carrying the fingers in contact
        with it along, as :meth:`tick` does for the contacts on its dynamic bodies: each contact's proxy moves with
        the surface (rotated about the old centre, then translated to the new one) and its torsional proxy turns with
        the object's rotation about the contact normal, so a surface moved under a sticking finger drags it
        (friction) instead of sliding under a proxy that stays put.

        Parameters
        ----------
        index : int
            A grounded box or sphere (the caller checks it).
        centre : numpy.ndarray, shape (3,)
            New centre [m].
        rotation : numpy.ndarray, shape (3, 3), or list of 9 floats (row by row), optional
            New rotation of a box (dimensionless); None: unchanged (a sphere has none).
        """
        buf = self._move  # one compiled call (:func:`_body_kernels.move_grounded`): this runs every tick
        if rotation is None:
            buf[0:3] = centre
        elif isinstance(rotation, list) and isinstance(centre, list):  # plain floats: one write
            buf[:] = centre + rotation
        else:
            buf[0:3] = centre
            buf[3:12] = np.asarray(rotation, dtype=float).reshape(9)
        move_grounded(self._P, index, buf, rotation is not None, self.out, self._fstate)

    def move_objects(self, objects: np.ndarray, rows: np.ndarray, has_rotation: np.ndarray,
                     moved: np.ndarray) -> int:
        """:meth:`move_object` for several grounded objects at once, one compiled call (the moved objects of one
        tick).

        Parameters
        ----------
        objects : numpy.ndarray of int64, shape (n,)
            Grounded boxes or spheres (the caller checks them).
        rows : numpy.ndarray, shape (n, 12)
            Each one's new centre [m], then (when ``has_rotation``) a box's rotation row by row (dimensionless).
        has_rotation : numpy.ndarray of bool, shape (n,)
        moved : numpy.ndarray of bool, shape (n,)
            Which rows to apply.

        Returns
        -------
        int
            Fingers carried along.
        """
        return move_grounded_rows(self._P, objects, rows, has_rotation, moved, self.out, self._fstate)

    def restart_finger(self, finger: int, centre: object) -> bool:
        """Forget finger ``finger``'s contact (proxy, friction and torsion history, port energy) and restart its proxy
        at ``centre`` [m] if that is clear of every object, else at the nearest clear point.

        Parameters
        ----------
        finger : int
            The fingertip's index in :attr:`fingers`.
        centre : array_like, shape (3,)
            Where its proxy restarts [m].

        Returns
        -------
        bool
            Whether ``centre`` was clear (False: the caller keeps the finger out of contact until it is).
        """
        c = np.array(centre, dtype=float).reshape(3)
        st, r = self._fstate[finger], float(self._fpar[finger, 0])
        st[:] = 0.0
        clear = bool(nearest(self._kinds, self._P, self._T, c[0], c[1], c[2])[0] >= r)
        if not clear:
            push_out(self._kinds, self._P, self._T, c, r)
        st[0:3] = c
        self.out[finger, :] = 0.0
        return clear

    def teleport_object(self, index: int, centre: np.ndarray, rotation: np.ndarray | None = None) -> list:
        """:meth:`move_object` for a jump no continuous motion explains: no finger is carried along; every contact
        with the object ends and its finger restarts (:meth:`restart_finger`) at its last goal, so no force follows
        the object away.

        Parameters
        ----------
        index : int
            The grounded object (a box or sphere).
        centre : numpy.ndarray, shape (3,)
            Its new centre [m].
        rotation : numpy.ndarray, shape (3, 3), optional
            Its new rotation (a box).

        Returns
        -------
        list of int
            The released fingers whose goal is inside an object (proxies pushed out).
        """
        out = self.out
        released = [f for f in range(min(len(self.fingers), out.shape[0]))
                    if out[f, RK.O_CONTACT] != 0.0 and int(out[f, RK.O_OBJECT]) == index]
        for f in released:
            self._fstate[f, RK.S_CONTACT] = 0.0  # not carried by the move
        self.move_object(index, centre, rotation)
        return [f for f in released if not self.restart_finger(f, self._goals[f])]

    def outputs(self, fingers: list) -> list:
        """The last tick's results of several fingers at once, in plain Python numbers: the fields of
        :meth:`output` that a tick's record keeps (no per-finger objects, no small arrays: this runs every tick).

        Parameters
        ----------
        fingers : list of int
            The fingers' indices (in the order they were added).

        Returns
        -------
        list of tuple
            Per finger: proxy [m] (3 floats), force on the finger [N] (3 floats), torque about the contact normal as a
            vector (``torque_normal * normal``) [N·m] (3 floats), in contact, sliding (shear), twist sliding (bool),
            world frame.
        """
        rows = self.out.tolist()
        res = []
        for f in fingers:
            o = rows[f]
            tn = o[RK.O_TORQUE]
            res.append((o[RK.O_PROXY:RK.O_PROXY + 3], o[RK.O_FORCE:RK.O_FORCE + 3],
                        [tn * o[RK.O_NORMAL], tn * o[RK.O_NORMAL + 1], tn * o[RK.O_NORMAL + 2]],
                        o[RK.O_CONTACT] != 0.0, o[RK.O_SLIDING] != 0.0, o[RK.O_TWIST_SLIDING] != 0.0))
        return res

    def output(self, finger: int) -> RenderOutput:
        """The last tick's result for finger ``finger`` (in the order they were added).

        Parameters
        ----------
        finger : int
            The finger's index.

        Returns
        -------
        RenderOutput
            Its wrench [N, N·m] and contact state.
        """
        return _output(self.out[finger])


def world_from_dict(data: dict, source: str = "scene", base_dir=None, *, gravity: float = 9.81) -> World:  # noqa: ANN001
    """A :class:`World` from a scene file's data: objects with a ``mass`` [kg] (and optional ``velocity``
    [m/s], ``angular_velocity`` [rad/s]) are dynamic bodies, the others grounded (see
    :func:`rendering.scene_from_dict` for the rest of the format).

    Parameters
    ----------
    data : dict
        The file's data (SI units).
    source : str
        Name of the data's origin, for error messages.
    base_dir : pathlib.Path, optional
        Folder that relative mesh ``file`` paths are resolved against.
    gravity : float
        Gravitational acceleration [m/s²], along −z.

    Returns
    -------
    World
        The world.
    """
    from origami_haptics.haptics.scenefile import objects_from_dict

    grounded, bodies = [], []
    for i, (obj, dyn) in enumerate(objects_from_dict(data, source, base_dir, bodies=True)):
        if dyn is None:
            grounded.append(obj)
            continue
        if "mass" not in dyn:
            raise InputError(f"{source}: object {i}: a dynamic body needs a 'mass' (kg); it has {sorted(dyn)}")
        try:
            bodies.append(RigidBody(obj, float(dyn["mass"]),
                                    velocity=np.asarray(dyn.get("velocity", (0.0, 0.0, 0.0)), dtype=float).reshape(3),
                                    angular_velocity=np.asarray(dyn.get("angular_velocity", (0.0, 0.0, 0.0)),
                                                                dtype=float).reshape(3)))
        except (TypeError, ValueError) as exc:
            raise InputError(f"{source}: object {i}: {exc}") from None
    return World(grounded, bodies, gravity=gravity)


def load_world(path, *, gravity: float = 9.81) -> World:  # noqa: ANN001 - str or Path
    """Read a scene file (TOML or JSON) with grounded objects and dynamic bodies into a :class:`World`.

    Parameters
    ----------
    path : str or pathlib.Path
        The scene file (SI units).
    gravity : float
        Gravitational acceleration [m/s²], along −z.

    Returns
    -------
    World
        The world.
    """
    from origami_haptics.haptics.scenefile import _read_scene_file

    data, p = _read_scene_file(path)
    return world_from_dict(data, str(p), p.parent, gravity=gravity)
