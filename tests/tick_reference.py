"""The numpy forms of the per-tick code before it was rewritten in plain floats and compiled kernels (commit 086c5a2),
kept as references: tests/test_tick_equivalence.py holds the new forms to them (identical where only the
arithmetic's packaging changed, equal to rounding where a 3 × 3 or 4 × 4 product moved out of BLAS)."""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.rotations import qexp, qmul, quat_conjugate, quat_multiply, rotvec_from_quat
from origami_haptics.control.safety import Rule, SafetySupervisor
from origami_haptics.control.tick import CONTACT_FREE, CONTACT_SLIP, CONTACT_STICK
from origami_haptics.errors import InputError
from origami_haptics.haptics import _kernels as RK


class NumpySupervisor(SafetySupervisor):
    """The supervisor's rules as they were written on numpy arrays (the reference for the float form)."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self._last = np.zeros(4)
        self._sat_start = np.zeros(4)
        self._sat_mid = np.zeros(4)
        self._sat_sign = np.zeros(4)
        self._sat_n = np.zeros(4, dtype=np.int64)
        self._scratch = np.zeros(4)
        self.reset()

    def reset(self):
        # the supervisor's own history moved into the compiled check's TickData record (issue 22): the reference
        # keeps its history here, as the float form before it did; the rules below are unchanged
        super().reset()
        self._has_last = False
        self._t_last = math.nan
        self._track_n = 0
        self._in_box = False
        if isinstance(getattr(self, "_sat_n", None), np.ndarray):
            self._sat_n[:] = 0
            self._sat_sign[:] = 0.0

    def trip(self, rule, reason):
        if self.reason is None:
            self.rule, self.reason = rule, reason
        return self.reason

    def check(self, t, angles, pose, target, candidate, backend_fault, assembled=True, ramping=False):
        if self.reason is not None:
            return self.reason
        gap = t - self._t_last
        self._t_last = t
        if gap > self.limits.max_gap:
            return self.trip(Rule.GAP, f"{gap * 1e3:.1f} ms since the last write (limit {self.limits.max_gap * 1e3:.1f} ms): "
                                       "the loop was starved or blocked")
        if not (math.isfinite(angles.sum()) and math.isfinite(pose.sum()) and math.isfinite(target.sum())
                and math.isfinite(candidate.sum())):
            return self.trip(Rule.NON_FINITE, "non-finite value in encoder angles, pose, target or candidate currents")
        if not assembled:
            return self.trip(Rule.ASSEMBLY, f"the encoders read motor angles {np.degrees(angles).round(2)}° at which "
                                            "the mechanism cannot be assembled (encoder fault or wrong calibration)")
        d = self._scratch
        if self._has_last:
            np.subtract(angles, self._last, out=d)
            np.abs(d, out=d)
            k = int(np.argmax(d))
            if d[k] > self.max_step:
                return self.trip(Rule.SPEED, (
                    f"leg {k + 1}'s encoder moved {math.degrees(d[k]):.3g}° in one tick, faster than the motor can "
                    f"turn (limit {math.degrees(self.max_step):.3g}°): lost counts, a glitch or a runaway"))
        self._last[:] = angles
        self._has_last = True
        if backend_fault:
            return self.trip(Rule.BACKEND, f"hardware fault: {backend_fault}")
        np.abs(candidate, out=d)
        k = int(np.argmax(d))
        if d[k] > self._i_max:
            return self.trip(Rule.CURRENT, f"candidate current {candidate[k]:.4g} A on leg {k + 1} beyond the limit "
                                           f"{self.current_limit:.4g} A")
        r = self._stall(angles, candidate)
        if r is not None:
            return r
        np.subtract(pose, target, out=d)
        np.abs(d, out=d)
        if not ramping and np.any(d > self._track):
            self._track_n += 1
            if self._track_n >= self._track_ticks:
                k = int(np.argmax(d / self._track))
                unit, f = ("°", math.degrees(1)) if k == 3 else ("mm", 1e3)
                return self.trip(Rule.TRACKING, (
                    f"the pose has been off its target by {d[k] * f:.3g} {unit} along {'xyzθ'[k]} for "
                    f"{self._track_n * self.period * 1e3:.1f} ms (limit {self._track[k] * f:.3g} {unit} for "
                    f"{self.limits.tracking_window * 1e3:.1f} ms)"))
        else:
            self._track_n = 0
        inside = bool(np.all(pose >= self._lo) and np.all(pose <= self._hi))
        if inside:
            self._in_box = True
        elif self._in_box:
            return self.trip(Rule.BOX, f"the pose {np.round(pose[:3] * 1e3, 2)} mm, {math.degrees(pose[3]):.2f}° left "
                                       "the task box and its margin")
        return None

    def _stall(self, angles, candidate):
        for i in range(4):
            c = candidate[i]
            s = 1.0 if c >= self._i_sat else (-1.0 if c <= -self._i_sat else 0.0)
            if s == 0.0 or s != self._sat_sign[i]:
                self._sat_sign[i] = s
                self._sat_n[i] = 0
                self._sat_start[i] = angles[i]
                if s == 0.0:
                    continue
            self._sat_n[i] += 1
            if self._sat_n[i] == (self._stall_ticks + 1) // 2:
                self._sat_mid[i] = angles[i]
            if self._sat_n[i] >= self._stall_ticks:
                moved = s * (angles[i] - self._sat_start[i])
                first, second = s * (self._sat_mid[i] - self._sat_start[i]), s * (angles[i] - self._sat_mid[i])
                wrong_way = moved <= -self._stall_move and second <= first + self._count
                frozen = False
                if not wrong_way and abs(moved) < self._stall_move:
                    hold = 0.0 if self.load is None else float(self.load()[i])
                    frozen = s * hold < self.limits.load_fraction * abs(c)
                if wrong_way or frozen:
                    counts = moved / self._stall_move * self.limits.stall_counts
                    why = "moves against it (flipped encoder or motor sign)" if wrong_way else \
                        "stays still with no load at the measured pose that would hold it (frozen encoder or jam)"
                    return self.trip(Rule.STALL, (
                        f"leg {i + 1}: current saturated at {c:+.3g} A for {self._sat_n[i] * self.period * 1e3:.1f} ms "
                        f"and its encoder moved {counts:+.0f} counts along it: it {why}"))
                self._sat_n[i] = 0
                self._sat_start[i] = angles[i]
                self._sat_mid[i] = angles[i]
        return None


def numpy_command(pipe, w_des, gain, cmd_pose, target):
    """The pipeline's clip → skin model (or direct pose) → box → rate limit on numpy arrays; returns
    (w_cmd, new target, inside)."""
    out = np.empty(4)
    np.negative(pipe.limits, out=out)
    np.maximum(w_des, out, out=out)
    np.minimum(out, pipe.limits, out=out)
    tau = np.dot(pipe._JT_scaled, out)
    over = max(map(abs, tau.tolist()))
    if over > 1.0:
        out /= over
    out *= gain
    if cmd_pose is not None:
        goal = (cmd_pose - pipe.neutral) * gain
    else:
        goal = out / pipe._k_pad
    goal += pipe.neutral
    goal = np.minimum(np.maximum(goal, pipe._lo), pipe._hi)
    step = np.minimum(np.maximum(goal - target, pipe._dmin), pipe._dmax)
    tg = target + step
    lo, hi = pipe._lo, pipe._hi
    inside = bool(all(lo[i] <= tg[i] <= hi[i] for i in range(4)))
    return out, tg, inside, over


def numpy_device_wrench(R0, R_fd, o):
    """Finger 0's wrench in the device frame from its output row ``o`` and orientation ``R0``."""
    Rd = R0 @ R_fd
    return np.array([*(Rd.T @ o[0:3]), (Rd.T @ (o[3] * o[4:7]))[2]])


def numpy_move_object(world, index, centre, rotation=None):
    """World.move_object as it was (numpy rows, one jitted call per finger carried)."""
    row = world._P[index]
    out = world.out
    touching = [f for f in range(min(len(world.fingers), out.shape[0])) if out[f, RK.O_CONTACT] != 0.0
                and int(out[f, RK.O_OBJECT]) == index]
    c_old, R_old = row[0:3].copy(), row[6:15].reshape(3, 3).copy()
    row[0:3] = centre
    if rotation is not None:
        row[6:15] = np.asarray(rotation, dtype=float).ravel()
    if not touching or ((row[0:3] == c_old).all() and (rotation is None or (row[6:15] == R_old.ravel()).all())):
        return
    R_delta = np.eye(3) if rotation is None else np.ascontiguousarray(row[6:15].reshape(3, 3) @ R_old.T)
    c_new = row[0:3].copy()
    for f in touching:
        n = out[f, RK.O_NORMAL:RK.O_NORMAL + 3]
        RK.carry_state(world.fingers[f]._state, c_old, c_new, R_delta, RK.twist_about(R_delta, n[0], n[1], n[2]))


def numpy_record(scene):
    """FingerScene.record as it was: one RenderOutput per finger (World.output)."""
    w = scene.world
    n = len(scene._fmap)  # (the scene's finger map became an array, _fmap, when its tick was compiled)
    finger = np.full((n, 3), np.nan)
    proxy = np.full((n, 3), np.nan)
    contact = np.zeros(n, dtype=np.int64)
    twist = np.zeros(n, dtype=bool)
    wrench = np.zeros((n, 6))
    for i, k in enumerate(scene._fmap.tolist()):
        if k >= 0:
            o = w.output(k)
            finger[i] = scene._goals[k]
            proxy[i] = o.proxy
            contact[i] = CONTACT_FREE if not o.in_contact else (CONTACT_SLIP if o.sliding else CONTACT_STICK)
            twist[i] = o.in_contact and o.twist_sliding
            wrench[i, 0:3], wrench[i, 3:6] = o.force, o.torque_normal * o.normal
    bodies = np.array([b.state[0:7] for b in w.bodies]).reshape(-1, 7)
    return finger, proxy, contact, twist, wrench, bodies


def python_step(pipe, enc, fingers=None):
    """The pipeline's tick as it was before it became one compiled call over its TickData (commit 7f9b4a8): sense
    through mechanism's checked EncoderPose, then the rendering, the command path (``HapticPipeline._command``, the
    general path the compiled tick hands back to) and the supervisor's check, each its own call. ``enc`` is an
    EncoderPose made at the pipeline's encoder zero. Returns the currents written."""
    from origami_haptics.control.haptic import PipelineState

    pipe.t = t = pipe.t + pipe.period
    pipe.ticks += 1
    r = enc.step(pipe.backend.read_counts())
    pipe.last_angles[:] = enc.psi
    pipe.pose[:] = enc.pose
    assembled = r >= 0
    enabled = pipe.state == PipelineState.ENABLED
    try:
        scene = pipe._scene
        if scene is not None:
            pipe._render(scene, fingers, t)
        else:
            pipe._direct(t)
        if pipe._masked is not None:
            pipe._w_des[pipe._masked] = 0.0
        cur = pipe._command(t) if enabled else pipe._zero
    except (ValueError, FloatingPointError, ArithmeticError) as exc:
        pipe.supervisor.trip(Rule.ERROR, f"error in the tick: {type(exc).__name__}: {exc}")
        cur = pipe._zero
    if enabled:
        reason = pipe.supervisor.check(t, pipe.last_angles, pipe.pose, pipe._target, cur,
                                       getattr(pipe.backend, "fault", None), assembled,
                                       ramping=pipe._enabled_ticks < pipe.soft_start_ticks)
        if reason is not None:
            cur = pipe._zero
            pipe.fault = reason
            pipe.state = PipelineState.HOMED
    out = np.array(cur)
    pipe.backend.write_currents(cur)
    pipe.backend.feed_watchdog()
    pipe.backend.tick()
    return out


class PythonKinematicTrack:
    """The Python form of ``control.fingers.KinematicTrack`` before its formulas were compiled (issue 22: an update
    cost 220-310 µs of the 526 µs period on the project's VM): kept as the reference the compiled track is held
    equal to (to rounding: the norms moved from numpy to plain sums). The shown pose of one moved object between its
    updates: its twist carries it on for up to
    ``horizon`` seconds after an update, and an update's difference from the shown pose is a correction that decays
    linearly to zero over one update interval (an exponential average of the measured intervals), so the shown pose
    is continuous; for an object that moves as its updates say the correction is zero.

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
    """

    def __init__(self, pose: object, t: float, *, horizon: float = 0.25, interval: float = 1.0 / 60.0) -> None:
        p = np.asarray(pose, dtype=float)
        if p.shape != (7,) or not np.all(np.isfinite(p)):
            raise InputError(f"a pose is 7 finite numbers (x, y, z, qw, qx, qy, qz), got {pose!r}")
        if not (math.isfinite(horizon) and horizon > 0):
            raise InputError(f"extrapolation horizon must be > 0 s, got {horizon!r}")
        if not (math.isfinite(interval) and interval > 0):
            raise InputError(f"update interval must be > 0 s, got {interval!r}")
        self.horizon, self.interval = float(horizon), float(interval)
        self._p, self._q = p[:3].copy(), p[3:] / np.linalg.norm(p[3:])
        self._v, self._w = np.zeros(3), np.zeros(3)
        self._t = self._arrival = float(t)
        self._dp, self._dr = np.zeros(3), np.zeros(3)  # correction (shown − new; rotation vector), decaying to 0
        self._last: tuple | None = None  # the last update's stamp, position, quaternion (for the twist estimate)
        self.updates = 0
        self._cache()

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
        return (t - self._t >= self.interval and not (self._v.any() or self._w.any())) or t - self._t >= max(
            self.horizon, self.interval)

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
        pose : list of 7 floats
            x, y, z [m], qw, qx, qy, qz.
        twist : list of 6 floats
            [m/s, rad/s]; zero once the extrapolation is over.
        """
        # plain floats: this runs every haptic tick for every moving object (numpy's per-call cost would dominate)
        dt = min(max(t - self._t, 0.0), self.horizon)
        px, py, pz = self._pf
        vx, vy, vz = self._vf
        wx, wy, wz = self._wf
        px, py, pz = px + vx * dt, py + vy * dt, pz + vz * dt
        q = qmul(qexp(wx * dt, wy * dt, wz * dt), self._qf)
        s = max(0.0, 1.0 - (t - self._t) / self.interval) if correction else 0.0  # what is left of the correction
        if s > 0.0:
            dx, dy, dz = self._dpf
            px, py, pz = px + s * dx, py + s * dy, pz + s * dz
            rx, ry, rz = self._drf
            q = qmul(qexp(s * rx, s * ry, s * rz), q)
        twist = np.array([vx, vy, vz, wx, wy, wz]) if (t - self._t) < self.horizon else np.zeros(6)
        return np.array([px, py, pz, *q]), twist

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
        p = np.asarray(pose, dtype=float)
        shown, _ = self.sample(t)
        dq = quat_multiply(p[3:] / np.linalg.norm(p[3:]), quat_conjugate(shown[3:]))
        return float(np.linalg.norm(p[:3] - shown[:3])), float(2.0 * math.acos(min(1.0, abs(float(dq[0])))))

    def _cache(self) -> None:
        self._pf, self._qf = tuple(map(float, self._p)), tuple(map(float, self._q))
        self._vf, self._wf = tuple(map(float, self._v)), tuple(map(float, self._w))
        self._dpf, self._drf = tuple(map(float, self._dp)), tuple(map(float, self._dr))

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
        p = np.asarray(pose, dtype=float)
        shown, _ = self.sample(t)
        stamp = float(t if stamp is None else stamp)
        if jump:
            self._last = None
        if velocity is not None:
            tw = np.asarray(velocity, dtype=float)
            v, w = tw[:3].copy(), tw[3:].copy()
        elif self._last is not None and stamp > self._last[0]:
            t0, p0, q0 = self._last
            v = (p[:3] - p0) / (stamp - t0)
            w = rotvec_from_quat(quat_multiply(p[3:], quat_conjugate(q0))) / (stamp - t0)
        else:
            v, w = np.zeros(3), np.zeros(3)
        if self.updates and not jump and 0.0 < t - self._arrival < self.horizon:
            self.interval = 0.8 * self.interval + 0.2 * (t - self._arrival)  # exponential average of the interval
        self._arrival = float(t)
        self._last = (stamp, p[:3].copy(), p[3:].copy())
        self._p, self._q, self._v, self._w, self._t = p[:3].copy(), p[3:].copy(), v, w, float(t)
        if jump:
            self._dp, self._dr = np.zeros(3), np.zeros(3)
        else:
            self._dp = shown[:3] - self._p
            self._dr = rotvec_from_quat(quat_multiply(shown[3:], quat_conjugate(self._q)))
        self.updates += 1
        self._cache()

