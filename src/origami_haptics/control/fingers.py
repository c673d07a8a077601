"""The rendered side of the haptic pipeline: finger poses in, the wrench on the device's finger out, and the
kinematic objects an application moves (:class:`FingerScene`).

Input finger ``i`` (a row of world-frame poses x, y, z [m], qw, qx, qy, qz) becomes a fingertip contact of the world
the first time it is seen outside every object (a finger that appears inside one gets no proxy and no force until it
has come out); a NaN row keeps its last pose. Finger 0 is the one in the device: its wrench goes to the device frame
through the frames' ``fingertip_from_device`` rotation. Moved grounded objects (boxes, spheres) are extrapolated with
their twist for up to ``object_lifetime`` seconds after each update, then held; the fingers in contact with a moved
object are carried along with it (a kinematic surface drags a sticking finger, as a dynamic body does).
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.rotations import matrix_rows, qexp, qmul
from origami_haptics.control.tick import CONTACT_FREE, CONTACT_SLIP, CONTACT_STICK
from origami_haptics.errors import InputError
from origami_haptics.haptics.kinds import MOVABLE, ShapeKind

__all__ = ["FingerScene"]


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
        self._fd = self._R_fd.ravel().tolist()  # row by row, plain floats for the per-tick wrench
        self._seen_at: list[float] = []
        self._finger_map: list[int] = []  # world finger index of each input finger (−1: not yet seen)
        self._goals = np.zeros((0, 3))
        self._Rs = np.zeros((0, 3, 3))  # each world finger's orientation, the last one seen
        self._Rflat = self._Rs.reshape(0, 9)  # the same memory, one row of nine per finger
        self._rows: list[list] = []  # the same, as nine floats row by row
        self._rows_goal: list[list] = []  # each world finger's last centre seen, three floats
        self._objects: dict[int, tuple] = {}
        self._held: set[int] = set()  # moved objects whose extrapolation has ended and that are placed there
        # what each grounded object is, once (the bridge moves objects every tick): its kind if it can move, else None
        self._kind = [k if (k := ShapeKind.of(o)) in MOVABLE else None for o in world.grounded]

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
        import copy

        from origami_haptics.haptics.rendering import Plane

        scene = copy.deepcopy(self)
        w = scene.world
        objs = list(w.grounded) + [b.shape_now() for b in w.bodies]
        if not objs:
            return 0
        r = self.radius
        eye = [1.0, 0.0, 0.0, 0.0]
        wrench = np.zeros(4)
        ticks = 0
        far = [math.nan] * 7
        nf = max(1, int(n_fingers))
        for index, obj in enumerate(objs):
            if isinstance(obj, Plane):
                a, u = np.asarray(obj.point, float), np.asarray(obj.normal, float)
            else:
                a = np.asarray(getattr(obj, "centre", None) if hasattr(obj, "centre")
                               else np.asarray(obj.vertices, float).mean(axis=0), float)
                u = np.array([0.0, 0.0, 1.0])
            touch = _touch_point(w.scene, a, u, r)
            if touch is None:
                continue
            path = [touch + u * s for s in np.linspace(0.002, -0.002, 12)]  # in from 2 mm out, 2 mm deep
            path += [path[-1] + np.array([dx, 0.0, 0.0]) for dx in np.linspace(0.0, 0.004, 8)]  # shear: stick, slip
            path += [path[-1]] * 8  # twist in place (below)
            path += [touch + u * s for s in np.linspace(-0.002, 0.004, 6)]  # lift off
            for k, x in enumerate(path):
                ang = 0.0 if not 20 <= k < 28 else 0.15 * (k - 19)
                qrow = [x[0], x[1], x[2], math.cos(ang / 2), 0.0, 0.0, math.sin(ang / 2)]
                fingers = [qrow] + [far if k < 6 else [x[0] + 1.0, x[1] + 1.0, x[2] + 1.0, *eye]] * (nf - 1)
                t = ticks * self.period
                if k == 14 and index < len(w.grounded) and scene._kind[index] is not None:
                    c = np.asarray(obj.centre, float)
                    scene.set_object_pose(index, np.array([*c, 1.0, 0.0, 0.0, 0.0]),
                                          np.array([1e-3, 0.0, 0.0, 0.0, 0.0, 0.1]), t)
                scene.render(np.array(fingers, dtype=float), t, wrench)
                ticks += 1
            scene.record()
        return ticks

    def set_object_pose(self, index: int, pose: np.ndarray, velocity: np.ndarray | None, t: float) -> None:
        """Grounded object ``index`` to ``pose`` at time ``t``, with an optional twist.

        Parameters
        ----------
        index : int
            Index of a grounded box or sphere of the world.
        pose : array_like, shape (7,)
            x, y, z [m], qw, qx, qy, qz (dimensionless; normalised here).
        velocity : array_like, shape (6,) or None
            Twist vx, vy, vz [m/s], wx, wy, wz [rad/s]; None: at rest.
        t : float
            Time of the pose [s] (pipeline time).
        """
        w = self.world
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(w.grounded):
            raise InputError(f"object index must be an integer 0..{len(w.grounded) - 1} (a grounded object), got {index!r}")
        if self._kind[index] is None:
            raise InputError(f"object {index} is a {type(w.grounded[index]).__name__}: only boxes and spheres move")
        p = np.array(pose, dtype=float).reshape(7).tolist()  # plain floats (a copy): this runs every tick
        v = [0.0] * 6 if velocity is None else np.array(velocity, dtype=float).reshape(6).tolist()
        n = math.sqrt(p[3] * p[3] + p[4] * p[4] + p[5] * p[5] + p[6] * p[6])
        if not (all(map(math.isfinite, p)) and all(map(math.isfinite, v)) and n > 1e-9):
            raise InputError(f"object pose must be finite with a non-zero quaternion, got {pose!r} / {velocity!r}")
        self._objects[index] = (p[0:3], (p[3] / n, p[4] / n, p[5] / n, p[6] / n), v, t, self._kind[index] == ShapeKind.BOX)
        self._held.discard(index)
        self._place(index, t)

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
        n = f.shape[0]
        fmap = self._finger_map
        while len(fmap) < n:
            fmap.append(-1)
            self._seen_at.append(-math.inf)
        for i in self._objects:
            self._place(i, t)
        isfinite = math.isfinite
        for i, row in enumerate(f.tolist()):  # plain floats: a handful of numbers per finger, every tick
            if not all(map(isfinite, row)):
                continue
            k = fmap[i]
            if k < 0:
                if w.clearance(row[0], row[1], row[2]) < self.radius:
                    # it starts inside an object: no proxy yet, no force, until it comes out (tested here with one
                    # kernel call: making the contact to have it refused cost ~170 µs a tick while the finger stayed in)
                    continue
                try:
                    w.add_finger(f[i, :3], radius=self.radius, rate=self.rate)
                except ValueError:  # it starts inside an object: no proxy yet, no force, until it comes out
                    continue
                k = fmap[i] = len(w.fingers) - 1
                self._goals = np.vstack([self._goals, f[i, None, :3]])
                self._Rs = np.concatenate([self._Rs, np.eye(3)[None]])
                self._Rflat = self._Rs.reshape(-1, 9)
                self._rows.append([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])
                self._rows_goal.append(None)
            g = self._rows_goal[k] = row[0:3]
            self._goals[k] = g
            r = self._rows[k] = matrix_rows(row[3], row[4], row[5], row[6])
            self._Rflat[k] = r
            self._seen_at[i] = t
        age = t - self._seen_at[0] if n else math.inf
        if not w.fingers:
            wrench[:] = 0.0
            return age
        try:
            out = w.tick(self._goals, self._Rs, dt=self.period)
        except BaseException:  # as before the tick: no wrench from a world that failed to step
            wrench[:] = 0.0
            raise
        k0 = fmap[0] if n else -1
        if k0 < 0:
            wrench[:] = 0.0
            return age
        # the wrench into the device frame: Rdᵀ o with Rd = R0 R_fd (world_R_device), as (R_fdᵀ (R0ᵀ o)) in floats
        o = out[k0].tolist()
        r, a = self._rows[k0], self._fd
        fx, fy, fz, tn, nx, ny, nz = o[0], o[1], o[2], o[3], o[4], o[5], o[6]
        gx = r[0] * fx + r[3] * fy + r[6] * fz
        gy = r[1] * fx + r[4] * fy + r[7] * fz
        gz = r[2] * fx + r[5] * fy + r[8] * fz
        hx = r[0] * nx + r[3] * ny + r[6] * nz  # R0ᵀ n: the torque is tn n, only its device-z part is rendered
        hy = r[1] * nx + r[4] * ny + r[7] * nz
        hz = r[2] * nx + r[5] * ny + r[8] * nz
        wrench[:] = (a[0] * gx + a[3] * gy + a[6] * gz, a[1] * gx + a[4] * gy + a[7] * gz,
                     a[2] * gx + a[5] * gy + a[8] * gz, tn * (a[2] * hx + a[5] * hy + a[8] * hz))
        return age

    def _place(self, index: int, t: float) -> None:
        """Write moved object ``index``'s pose at time ``t`` (extrapolated with its twist) into the world; the world
        carries the fingers touching it (:meth:`haptics.bodies.World.move_object`)."""
        if index in self._held:
            return  # extrapolated to its end and placed there: nothing moves until the next update
        c, q, v, t0, is_box = self._objects[index]
        dt = min(max(t - t0, 0.0), self.object_lifetime)
        if dt >= self.object_lifetime or not any(v):
            self._held.add(index)
        R = None
        if is_box:  # the rotation by the twist over dt, then the last pose's: exp(ω dt / 2) ⊗ q
            R = matrix_rows(*qmul(qexp(v[3] * dt, v[4] * dt, v[5] * dt), q))
        self.world.move_object(index, [c[0] + v[0] * dt, c[1] + v[1] * dt, c[2] + v[2] * dt], R)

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
        fmap = self._finger_map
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
            finger.append(self._rows_goal[k])
            proxy.append(p)
            contact.append(CONTACT_FREE if not touching else (CONTACT_SLIP if sliding else CONTACT_STICK))
            twist.append(touching and twisting)
            wrench.append(force + torque)
        n = len(fmap)
        bodies = np.array([b.state[0:7] for b in w.bodies]).reshape(-1, 7) if w.bodies else np.zeros((0, 7))
        return (np.array(finger, dtype=float).reshape(n, 3), np.array(proxy, dtype=float).reshape(n, 3),
                np.array(contact, dtype=np.int64), np.array(twist, dtype=bool),
                np.array(wrench, dtype=float).reshape(n, 6), bodies)


def _touch_point(scene: object, anchor: np.ndarray, u: np.ndarray, radius: float) -> np.ndarray | None:
    """The fingertip centre on the line ``anchor + s u`` (s > 0) where it first touches the scene coming from
    outside (signed distance = ``radius``), by bisection; None if the line never leaves the scene within 1 m."""
    lo, hi = 0.0, 1e-3
    while scene.nearest(anchor + u * hi)[0] < radius + 1e-4:
        lo, hi = hi, hi * 2.0
        if hi > 1.0:
            return None
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if scene.nearest(anchor + u * mid)[0] < radius:
            lo = mid
        else:
            hi = mid
    return anchor + u * hi

