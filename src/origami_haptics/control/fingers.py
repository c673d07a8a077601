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

from origami_haptics._util.rotations import qexp, qmul, quat_to_matrix
from origami_haptics.control.tick import CONTACT_FREE, CONTACT_SLIP, CONTACT_STICK
from origami_haptics.errors import InputError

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
        self.world = world
        self.radius, self.rate, self.period = float(radius), float(rate), 1.0 / float(rate)
        self.object_lifetime = float(object_lifetime)
        self._R_fd = np.ascontiguousarray(device_rotation, dtype=float)
        self._seen_at: list[float] = []
        self._finger_map: list[int] = []  # world finger index of each input finger (−1: not yet seen)
        self._goals = np.zeros((0, 3))
        self._Rs: list[np.ndarray] = []
        self._objects: dict[int, tuple] = {}
        self._held: set[int] = set()  # moved objects whose extrapolation has ended and that are placed there
        from origami_haptics.haptics.rendering import Box, Sphere

        # what each grounded object is, once: the bridge moves objects every tick
        self._kind = [1 if isinstance(o, Box) else (2 if isinstance(o, Sphere) else 0) for o in world.grounded]

    def warm_up(self) -> None:
        """Run the rendering kernels once on a throwaway world of the same grounded objects (the first call
        compiles or loads them, far longer than a tick: it must not happen inside the real-time loop)."""
        from origami_haptics.haptics.bodies import World

        try:
            w = World(self.world.grounded)
            w.add_finger([0.0, 0.0, 1e3], radius=self.radius, rate=self.rate)
            w.tick(np.array([[0.0, 0.0, 1e3]]), [np.eye(3)], dt=self.period)
        except ValueError:  # a scene that fills the space: nothing to warm up with
            pass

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
        if not self._kind[index]:
            raise InputError(f"object {index} is a {type(w.grounded[index]).__name__}: only boxes and spheres move")
        p = np.array(pose, dtype=float).reshape(7)  # a copy: the caller's array is not kept
        v = np.zeros(6) if velocity is None else np.array(velocity, dtype=float).reshape(6)
        vals = p.tolist() + v.tolist()  # plain floats: this runs every tick for a streamed object
        n = math.sqrt(vals[3] * vals[3] + vals[4] * vals[4] + vals[5] * vals[5] + vals[6] * vals[6])
        if not (all(map(math.isfinite, vals)) and n > 1e-9):
            raise InputError(f"object pose must be finite with a non-zero quaternion, got {pose!r} / {velocity!r}")
        p[3:] /= n
        self._objects[index] = (p, v, t, self._kind[index] == 1)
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
        while len(self._finger_map) < n:
            self._finger_map.append(-1)
            self._seen_at.append(-math.inf)
        for i in self._objects:
            self._place(i, t)
        for i in range(n):
            row = f[i]
            if not np.all(np.isfinite(row)):
                continue
            k = self._finger_map[i]
            if k < 0:
                try:
                    w.add_finger(row[:3], radius=self.radius, rate=self.rate)
                except ValueError:  # it starts inside an object: no proxy yet, no force, until it comes out
                    continue
                k = self._finger_map[i] = len(w.fingers) - 1
                self._goals = np.vstack([self._goals, row[None, :3]])
                self._Rs.append(np.eye(3))
            self._goals[k] = row[:3]
            self._Rs[k] = quat_to_matrix(row[3:])
            self._seen_at[i] = t
        age = t - self._seen_at[0] if n else math.inf
        wrench[:] = 0.0
        if not w.fingers:
            return age
        out = w.tick(self._goals, self._Rs, dt=self.period)
        k0 = self._finger_map[0] if n else -1
        if k0 >= 0:
            o = out[k0]
            Rd = self._Rs[k0] @ self._R_fd  # world_R_device
            wrench[0:3] = Rd.T @ o[0:3]
            wrench[3] = (Rd.T @ (o[3] * o[4:7]))[2]
        return age

    def _place(self, index: int, t: float) -> None:
        """Write moved object ``index``'s pose at time ``t`` (extrapolated with its twist) into the world; the world
        carries the fingers touching it (:meth:`haptics.bodies.World.move_object`)."""
        if index in self._held:
            return  # extrapolated to its end and placed there: nothing moves until the next update
        p, v, t0, is_box = self._objects[index]
        dt = min(max(t - t0, 0.0), self.object_lifetime)
        if dt >= self.object_lifetime or not v.any():
            self._held.add(index)
        R = None
        if is_box:  # the rotation by the twist over dt, then the last pose's: exp(ω dt / 2) ⊗ q
            w = v[3:] * dt
            R = quat_to_matrix(np.array(qmul(qexp(float(w[0]), float(w[1]), float(w[2])), tuple(map(float, p[3:])))))
        self.world.move_object(index, p[0:3] + v[0:3] * dt, R)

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
        n = len(self._finger_map)
        finger = np.full((n, 3), np.nan)
        proxy = np.full((n, 3), np.nan)
        contact = np.zeros(n, dtype=np.int64)
        twist = np.zeros(n, dtype=bool)
        wrench = np.zeros((n, 6))
        for i, k in enumerate(self._finger_map):
            if k >= 0:
                o = w.output(k)
                finger[i] = self._goals[k]
                proxy[i] = o.proxy
                contact[i] = CONTACT_FREE if not o.in_contact else (CONTACT_SLIP if o.sliding else CONTACT_STICK)
                twist[i] = o.in_contact and o.twist_sliding
                wrench[i, 0:3], wrench[i, 3:6] = o.force, o.torque_normal * o.normal
        bodies = np.array([b.state[0:7] for b in w.bodies]).reshape(-1, 7)
        return finger, proxy, contact, twist, wrench, bodies
