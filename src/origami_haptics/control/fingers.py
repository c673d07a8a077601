"""The rendered side of the haptic pipeline: finger poses in, the wrench on the device's finger out, and the
kinematic objects an application moves (:class:`FingerScene`, :class:`KinematicTrack`).

Input finger ``i`` (a row of world-frame poses x, y, z [m], qw, qx, qy, qz) becomes a fingertip contact of the world
the first time it is seen outside every object (a finger that appears inside one gets no proxy and no force until it
has come out); a NaN row keeps its last pose. Finger 0 is the one in the device: its wrench goes to the device frame
through the frames' ``fingertip_from_device`` rotation.

Moved grounded objects (boxes, spheres) have one owner of their motion between updates, :class:`KinematicTrack` (the
bridge's pose stream and the pipeline's own callers alike): an object moves on with its twist (given, or estimated
from its last two updates) for up to ``object_lifetime`` seconds, then holds; an update is not jumped to but reached
by a correction that decays over one update interval, so a 60-90 Hz stream never steps the force rendered at
1900 Hz. The fingers in contact with a moved object are carried along with it (a kinematic surface drags a sticking
finger, as a dynamic body does). A teleport is an update marked as one, or one farther than
:data:`TELEPORT_DISTANCE` (or turned more than :data:`TELEPORT_ANGLE`) from where the object is shown: no
continuous motion explains it, so the object jumps, every contact with it ends and its fingers' proxies restart
where the fingers are (:meth:`haptics.bodies.World.teleport_object`): the force never follows the object away.
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.rotations import matrix_rows, matrix_to_quat
from origami_haptics.control import _scene_kernels as SK
from origami_haptics.control import _track_kernels as TK
from origami_haptics.control.tick import CONTACT_FREE, CONTACT_SLIP, CONTACT_STICK
from origami_haptics.errors import InputError
from origami_haptics.haptics.kinds import MOVABLE, ShapeKind

__all__ = ["FingerScene", "KinematicTrack", "TELEPORT_DISTANCE", "TELEPORT_ANGLE"]

#: m: an update this far from the shown pose is a teleport (more than a fingertip diameter, 16 mm: no contact can
#: be carried across it; 25 mm in one 90 Hz update is 2.2 m/s above the motion the track already extrapolates)
TELEPORT_DISTANCE = 0.025
#: rad: an update turned this far from the shown orientation is a teleport (30°)
TELEPORT_ANGLE = math.radians(30.0)


class FingerScene:
    """A haptics ``bodies.World`` driven by finger poses (see the module docstring).

    Parameters
    ----------
    world : haptics.bodies.World
    radius : float [m]
        Fingertip radius.
    rate : float [Hz]
        Rendering rate (one world step per tick).
    device_rotation : array_like (3, 3)
        ``fingertip_from_device`` rotation.
    object_lifetime : float [s]
    """

    def __init__(self, world: object, *, radius: float, rate: float, device_rotation: object,
                 object_lifetime: float) -> None:
        if getattr(world, "fingers", None):
            # the scene maps its input fingers onto the world's fingertips by the order it adds them
            raise InputError(f"this World already has {len(world.fingers)} fingertip(s) (is another pipeline rendering "
                             "it?): give each pipeline a World of its own")
        self.world = world
        self.radius, self.rate, self.period = float(radius), float(rate), 1.0 / float(rate)
        self.object_lifetime = float(object_lifetime)
        self._R_fd = np.ascontiguousarray(device_rotation, dtype=float)
        if self._R_fd.shape != (3, 3):
            raise InputError(f"device_rotation must be a 3 × 3 rotation matrix, got shape {self._R_fd.shape}")
        self._fd_a = np.ascontiguousarray(self._R_fd.ravel())  # row by row, for the per-tick wrench
        self._seen = np.zeros(0)  # when each input finger was last seen [s] (−inf: never)
        self._fmap = np.zeros(0, dtype=np.int64)  # world finger index of each input finger (−1: not yet seen)
        self._goals = np.zeros((0, 3))  # each world finger's goal (its centre, or its proxy while parked)
        self._centres = np.zeros((0, 3))  # each world finger's last centre seen
        self._Rs = np.zeros((0, 3, 3))  # each world finger's orientation, the last one seen
        self._Rflat = self._Rs.reshape(0, 9)  # the same memory, one row of nine per finger
        self._parked: set[int] = set()  # world fingers released by a teleport while inside an object
        self._compiled = True  # the common tick in one compiled call (False: always the Python form; for the tests)
        # what each grounded object is, once (the bridge moves objects every tick): its kind if it can move, else None
        self._kind = [k if (k := ShapeKind.of(o)) in MOVABLE else None for o in world.grounded]
        # each moved object's motion between updates: one track row per grounded object (row = object index), all
        # sampled and written into the world in two compiled calls a tick; an object never moved, or at rest and
        # placed there, is "held" (nothing to write until its next update)
        ng = len(world.grounded)
        self._tracks: dict[int, KinematicTrack] = {}
        self._track_store = np.zeros((ng, TK.N_TRACK))
        self._track_objects = np.arange(ng, dtype=np.int64)
        self._track_boxes = np.array([k == ShapeKind.BOX for k in self._kind], dtype=bool).reshape(ng)
        self._track_held = np.ones(ng, dtype=bool)
        self._track_moved = np.zeros(ng, dtype=bool)
        self._track_rows = np.zeros((ng, 12))

    def warm_up(self, n_fingers: int = 2) -> int:
        """Run every rendering path a tick can reach once, on a deep copy of this scene (the first call of a
        compiled kernel compiles it or loads it from the disk cache: milliseconds to seconds, far longer than a
        tick, so it must happen before the loop starts; the real scene is not touched).

        Each object of the world (grounded ones and dynamic bodies) is pressed by finger 0 from outside along its
        normal (a plane's, else +z), sheared, twisted and lifted off; boxes and spheres are moved with a twist while
        touched (the carried contact and the extrapolation); the other fingers are first unseen, then seen far
        away; then the records are taken as the loop's hooks take them.

        Parameters
        ----------
        n_fingers : int
            Fingers to render (≥ 1): the arrays of every finger count share one compiled signature, so two cover
            any number.

        Returns
        -------
        int
            Ticks rendered on the copy.
        """
        from origami_haptics.control._warmup import warm_scene

        return warm_scene(self, n_fingers)

    def set_object_pose(self, index: int, pose: np.ndarray, velocity: np.ndarray | None, t: float, *,
                        stamp: float | None = None, teleport: bool = False) -> bool:
        """Grounded object ``index`` to ``pose`` at time ``t``, with an optional twist (module docstring: the
        object is reached smoothly, or jumps and releases its contacts when this is a teleport).

        Parameters
        ----------
        index : int
            Index of a grounded box or sphere of the world.
        pose : array_like, shape (7,)
            x, y, z [m], qw, qx, qy, qz (dimensionless; normalised here).
        velocity : array_like, shape (6,) or None
            Twist vx, vy, vz [m/s], wx, wy, wz [rad/s]; None: estimated from this update and the one before
            (at rest for the first).
        t : float
            Time of the pose [s] (pipeline time).
        stamp : float, optional
            The sender's own time of the pose [s], for the twist estimate (arrival times jitter).
        teleport : bool
            Jump there and release every contact with the object, whatever the distance.

        Returns
        -------
        bool
            Whether the update was taken as a teleport (marked, or beyond :data:`TELEPORT_DISTANCE` /
            :data:`TELEPORT_ANGLE`).
        """
        w = self.world
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(w.grounded):
            raise InputError(f"object index must be an integer 0..{len(w.grounded) - 1} (a grounded object), got {index!r}")
        if self._kind[index] is None:
            raise InputError(f"object {index} is a {type(w.grounded[index]).__name__}: only boxes and spheres move")
        p = np.array(pose, dtype=float).reshape(7)
        v = None if velocity is None else np.array(velocity, dtype=float).reshape(6)
        # plain floats: this runs for every update of every moved object (60-90 Hz each), in the loop's thread
        isfinite = math.isfinite
        qw, qx, qy, qz = p[3:].tolist()
        n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        if not (all(map(isfinite, p.tolist())) and (v is None or all(map(isfinite, v.tolist()))) and n > 1e-9):
            raise InputError(f"object pose must be finite with a non-zero quaternion, got {pose!r} / {velocity!r}")
        p[3:] /= n
        tr = self._tracks.get(index)
        if tr is None:  # from where the object stands now: the first update is reached at once (nothing streams yet)
            o = w.grounded[index]
            q0 = matrix_to_quat(o.R) if self._kind[index] == ShapeKind.BOX else np.array([1.0, 0.0, 0.0, 0.0])
            tr = self._tracks[index] = KinematicTrack(np.concatenate([o.centre, q0]), t,
                                                      horizon=max(self.object_lifetime, 1e-9),
                                                      store=self._track_store, row=index)
            jump = True
        else:
            jump = False
        dist, angle = tr.offset(p, t)
        teleport = bool(teleport) or dist > TELEPORT_DISTANCE or angle > TELEPORT_ANGLE
        tr.update(p, v, t, stamp, jump=jump or teleport)
        self._track_held[index] = False
        self._place(index, t, teleport)
        return teleport

    def render(self, fingers: object, t: float, wrench: np.ndarray) -> float:
        """Render the fingers at time ``t`` and step the world; write finger 0's wrench into ``wrench``.

        Parameters
        ----------
        fingers : array_like, shape (n_fingers, 7)
            World-frame finger poses x, y, z [m], qw, qx, qy, qz (dimensionless); a NaN row: not seen.
        t : float
            Pipeline time [s].
        wrench : numpy.ndarray, shape (4,)
            Receives the wrench ON finger 0 in the device frame (Fx, Fy, Fz [N], Mz [N·m]).

        Returns
        -------
        float
            How long ago finger 0 was last seen [s] (inf if never).
        """
        w = self.world
        f = np.asarray(fingers, dtype=float).reshape(-1, 7)
        if not (f.flags.c_contiguous and f.flags.writeable):  # the compiled tick's one array type (no new signature)
            f = np.array(f, dtype=float, order="C")
        n = f.shape[0]
        if self._fmap.shape[0] < n:  # input fingers never seen before: not yet in the world
            grow = n - self._fmap.shape[0]
            self._fmap = np.concatenate([self._fmap, np.full(grow, -1, dtype=np.int64)])
            self._seen = np.concatenate([self._seen, np.full(grow, -math.inf)])
        if self._tracks and TK.place_all(self._track_store, self._track_boxes, self._track_held, t, self._track_rows,
                                         self._track_moved):
            w.move_objects(self._track_objects, self._track_rows, self._track_boxes, self._track_moved)
        if w.fingers and not self._parked and self._compiled:
            # the common tick in one compiled call (control._scene_kernels); PYTHON: nothing stepped, do it below
            try:
                code = SK.render_tick(f, self._fmap, self._centres, self._seen, t, self._goals, self._Rflat, self._fd_a,
                                      wrench, *w.kernel_arrays(), self.period)
            except BaseException:  # as before the tick: no wrench from a world that failed to step
                wrench[:] = 0.0
                raise
            if code != SK.PYTHON:
                return t - self._seen[0] if n else math.inf
        self._render_python(w, f, t, wrench)
        return t - self._seen[0] if n else math.inf

    def _render_python(self, w: object, f: np.ndarray, t: float, wrench: np.ndarray) -> None:
        """:meth:`render`'s tick when the compiled one cannot take it: a finger seen for the first time (tested clear
        of every object, then added), a finger parked inside an object after a teleport, a zero quaternion (which
        raises here)."""
        fmap = self._fmap
        isfinite = math.isfinite
        for i, row in enumerate(f.tolist()):  # plain floats: a handful of numbers per finger
            if not all(map(isfinite, row)):
                continue
            k = int(fmap[i])
            if k < 0:
                if w.clearance(row[0], row[1], row[2]) < self.radius:
                    # it starts inside an object: no proxy yet, no force, until it comes out (tested here with one
                    # kernel call: making the contact to have it refused cost ~170 µs a tick while the finger stayed in)
                    continue
                try:
                    w.add_finger(f[i, :3], radius=self.radius, rate=self.rate)
                except ValueError:  # it starts inside an object: no proxy yet, no force, until it comes out
                    continue
                k = len(w.fingers) - 1
                fmap[i] = k
                self._goals = np.vstack([self._goals, f[i, None, :3]])
                self._centres = np.vstack([self._centres, f[i, None, :3]])
                self._Rs = np.concatenate([self._Rs, np.eye(3)[None]])
                self._Rflat = self._Rs.reshape(-1, 9)
            g = row[0:3]
            self._centres[k] = g
            if k in self._parked:  # released inside an object by a teleport: held clear until the finger is out
                if not w.restart_finger(k, g):
                    g = w.fingers[k].state.proxy.tolist()
                else:
                    self._parked.discard(k)
            self._goals[k] = g
            self._Rflat[k] = matrix_rows(row[3], row[4], row[5], row[6])
            self._seen[i] = t
        n = f.shape[0]
        if not w.fingers:
            wrench[:] = 0.0
            return
        try:
            out = w.tick(self._goals, self._Rs, dt=self.period)
        except BaseException:  # as before the tick: no wrench from a world that failed to step
            wrench[:] = 0.0
            raise
        k0 = int(fmap[0]) if n else -1
        if k0 < 0:
            wrench[:] = 0.0
            return
        # the wrench into the device frame: Rdᵀ o with Rd = R0 R_fd (world_R_device), as (R_fdᵀ (R0ᵀ o))
        SK.device_wrench(out[k0], self._Rflat[k0], self._fd_a, wrench)

    def _place(self, index: int, t: float, teleport: bool = False) -> None:
        """Write moved object ``index``'s pose at time ``t`` (its track's) into the world; the world carries the
        fingers touching it (:meth:`haptics.bodies.World.move_object`), or releases them after a teleport."""
        if self._track_held[index]:
            return  # at rest and placed there: nothing moves until the next update
        box = bool(self._track_boxes[index])
        row = self._track_rows[index]
        if TK.placement(self._track_store[index], t, box, row):
            self._track_held[index] = True
        if teleport:
            self._parked.update(self.world.teleport_object(index, row[0:3].tolist(),
                                                           row[3:12].tolist() if box else None))
        else:
            self.world.move_object(index, row[0:3], row[3:12] if box else None)

    def record(self) -> tuple:
        """The fingers, proxies, contacts, wrenches and bodies of the last tick, copies.

        Returns
        -------
        tuple of numpy.ndarray
            Finger centres (n, 3) [m], proxies (n, 3) [m] (NaN for fingers not yet in the world), contact states
            (n,) int (``CONTACT_FREE``, ``CONTACT_STICK``, ``CONTACT_SLIP``: shear), torsional slip (n,) bool,
            the wrench ON each finger in the world frame (n, 6): force [N] and torque [N·m] (the torque about the
            contact normal, as a vector; zeros for a finger not in the world), body poses (n_bodies, 7)
            (x, y, z [m], qw, qx, qy, qz).
        """
        w = self.world
        fmap = self._fmap.tolist()
        centres = self._centres.tolist()
        res = iter(w.outputs([k for k in fmap if k >= 0]))  # plain numbers, one row per finger in the world
        nan3 = [math.nan] * 3
        finger, proxy, contact, twist, wrench = [], [], [], [], []
        for k in fmap:
            if k < 0:
                finger.append(nan3)
                proxy.append(nan3)
                contact.append(CONTACT_FREE)
                twist.append(False)
                wrench.append([0.0] * 6)
                continue
            p, force, torque, touching, sliding, twisting = next(res)
            finger.append(centres[k])
            proxy.append(p)
            contact.append(CONTACT_FREE if not touching else (CONTACT_SLIP if sliding else CONTACT_STICK))
            twist.append(touching and twisting)
            wrench.append(force + torque)
        n = len(fmap)
        bodies = np.array([b.state[0:7] for b in w.bodies]).reshape(-1, 7) if w.bodies else np.zeros((0, 7))
        return (np.array(finger, dtype=float).reshape(n, 3), np.array(proxy, dtype=float).reshape(n, 3),
                np.array(contact, dtype=np.int64), np.array(twist, dtype=bool),
                np.array(wrench, dtype=float).reshape(n, 6), bodies)


class KinematicTrack:
    """The shown pose of one moved object between its updates (module docstring): its twist carries it on for up to
    ``horizon`` seconds after an update, and an update's difference from the shown pose is a correction that decays
    linearly to zero over one update interval (an exponential average of the measured intervals), so the shown pose
    is continuous; for an object that moves as its updates say the correction is zero.

    The state is one row of floats (:mod:`._track_kernels`, which holds the formulas, compiled): a scene keeps the
    rows of all its objects in one array (``store``) and samples them all in one compiled call per tick.

    Parameters
    ----------
    pose : array_like (7,)
        Starting pose (x, y, z [m], qw, qx, qy, qz).
    t : float
        Its time [s] (the clock :meth:`sample` is called with).
    horizon : float
        Longest extrapolation [s] after the last update.
    interval : float
        Expected update interval [s] until one is measured (default 1/60 s).
    store : numpy.ndarray, shape (n, 33), optional
        The array that holds the track's row (a scene's); default: a row of its own.
    row : int
        The track's row in ``store``.
    """

    def __init__(self, pose: object, t: float, *, horizon: float = 0.25, interval: float = 1.0 / 60.0,
                 store: np.ndarray | None = None, row: int = 0) -> None:
        p = np.asarray(pose, dtype=float)
        if p.shape != (7,) or not np.all(np.isfinite(p)):
            raise InputError(f"a pose is 7 finite numbers (x, y, z, qw, qx, qy, qz), got {pose!r}")
        if not (math.isfinite(horizon) and horizon > 0):
            raise InputError(f"extrapolation horizon must be > 0 s, got {horizon!r}")
        if not (math.isfinite(interval) and interval > 0):
            raise InputError(f"update interval must be > 0 s, got {interval!r}")
        n = float(np.linalg.norm(p[3:]))
        if not n > 1e-9:
            raise InputError(f"a pose's quaternion must be non-zero, got {pose!r}")
        # the store itself is kept, not a view of its row: a deep copy of a scene copies the store once and its
        # tracks keep pointing into that copy
        self._store = np.zeros((1, TK.N_TRACK)) if store is None else store
        self._row = int(row)
        self._store[self._row] = TK.new_track(np.concatenate([p[:3], p[3:] / n]), float(t), float(horizon),
                                              float(interval))
        self._shown, self._twist = np.empty(7), np.empty(6)  # the kernels' scratch

    @property
    def state(self) -> np.ndarray:
        """The track's row (:mod:`._track_kernels` fields), a view."""
        return self._store[self._row]

    @property
    def horizon(self) -> float:
        """Longest extrapolation after an update [s]."""
        return float(self._store[self._row, TK.T_HORIZON])

    @property
    def interval(self) -> float:
        """The update interval's running average [s] (the correction's decay time)."""
        return float(self._store[self._row, TK.T_INTERVAL])

    @property
    def updates(self) -> int:
        """Updates taken."""
        return int(self._store[self._row, TK.T_UPDATES])

    def resting(self, t: float) -> bool:
        """Whether the shown pose no longer changes from time ``t`` [s] until the next update (no twist and the
        correction done, or the extrapolation over).

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        bool
        """
        return bool(TK.resting(self._store[self._row], float(t)))

    def sample(self, t: float, correction: bool = True) -> tuple:
        """The shown pose at time ``t`` [s] and the object's own twist.

        Parameters
        ----------
        t : float
            Time [s].
        correction : bool
            Include what is left of the last update's correction (False: the plain extrapolation).

        Returns
        -------
        pose : numpy.ndarray, shape (7,)
            x, y, z [m], qw, qx, qy, qz.
        twist : numpy.ndarray, shape (6,)
            [m/s, rad/s]; zero once the extrapolation is over.
        """
        pose, twist = np.empty(7), np.empty(6)
        TK.sample(self._store[self._row], float(t), bool(correction), pose, twist)
        return pose, twist

    def offset(self, pose: object, t: float) -> tuple:
        """How far ``pose`` is from the pose shown at ``t``.

        Parameters
        ----------
        pose : array_like, shape (7,)
            x, y, z [m], qw, qx, qy, qz.
        t : float
            Time [s].

        Returns
        -------
        distance : float
            [m].
        angle : float
            [rad].
        """
        p = np.asarray(pose, dtype=float).reshape(7)
        d, a = TK.offset(self._store[self._row], p, float(t), self._shown, self._twist)
        return float(d), float(a)

    def update(self, pose: object, velocity: object | None, t: float, stamp: float | None = None, *,
               jump: bool = False) -> None:
        """Take a new pose.

        Parameters
        ----------
        pose : array_like (7,)
            x, y, z [m], qw, qx, qy, qz (unit quaternion).
        velocity : array_like (6,) or None
            vx, vy, vz [m/s], wx, wy, wz [rad/s]; None: estimated from this pose and the previous update's.
        t : float
            Its arrival [s] on the track's clock.
        stamp : float, optional
            The sender's own time [s], used for the estimate when given (arrival times jitter).
        jump : bool
            Show the pose at once, with no correction and no estimate from before (a first update, a teleport).
        """
        p = np.asarray(pose, dtype=float).reshape(7)
        v = _NO_TWIST if velocity is None else np.asarray(velocity, dtype=float).reshape(6)
        t = float(t)
        TK.update(self._store[self._row], p, v, velocity is not None, t, t if stamp is None else float(stamp),
                  bool(jump), self._shown, self._twist)


_NO_TWIST = np.zeros(6)  # the kernel's twist argument when none is given (read only)
