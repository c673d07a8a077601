"""Compiled rendering tick: god-object proxy, friction (cone and limit surface), torsional proxy, and the
passivity observer/controller of the rendering port. :mod:`rendering` calls these; the geometry is in
:mod:`_geometry`, the proxy search in :mod:`_godobject`.

Scalar arithmetic throughout: these are called thousands of times per second on 3-vectors, where numpy's
per-call overhead would dominate.
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.jit import jit as _jit
from origami_haptics.haptics._geometry import BOX, MESH, NO_HIT, PLANE, SPHERE, enter, first_hit, nearest, sdf  # noqa: F401
from origami_haptics.haptics._godobject import god_object, push_out


# contact state: proxy (0:3), sliding, in contact, twist proxy, twist sliding, previous finger position (7:10), and
# whether there is one
S_PROXY, S_SLIDING, S_CONTACT, S_TWIST, S_TWIST_SLIDING, S_PREV, S_HAS_PREV = 0, 3, 4, 5, 6, 7, 10
NSTATE = 11
# output: force (0:3), torque about the normal, normal (4:7), proxy (7:10), depth, sliding, twist sliding,
# in contact, object index
O_FORCE, O_TORQUE, O_NORMAL, O_PROXY, O_DEPTH, O_SLIDING, O_TWIST_SLIDING, O_CONTACT, O_OBJECT = 0, 3, 4, 7, 10, 11, 12, 13, 14
NOUT = 15


@_jit
def twist_about(R, a0, a1, a2):
    """Twist angle [rad] of rotation R about the unit axis a (swing-twist decomposition of its quaternion)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        w = 0.25 * s
        v0, v1, v2 = (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        s = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2.0
        w = (R[2, 1] - R[1, 2]) / s
        v0, v1, v2 = 0.25 * s, (R[1, 0] + R[0, 1]) / s, (R[2, 0] + R[0, 2]) / s
    elif R[1, 1] >= R[2, 2]:
        s = math.sqrt(1.0 + R[1, 1] - R[2, 2] - R[0, 0]) * 2.0
        w = (R[0, 2] - R[2, 0]) / s
        v0, v1, v2 = (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[2, 1] + R[1, 2]) / s
    else:
        s = math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2.0
        w = (R[1, 0] - R[0, 1]) / s
        v0, v1, v2 = (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s
    if w < 0.0:
        w, v0, v1, v2 = -w, -v0, -v1, -v2
    return 2.0 * math.atan2(v0 * a0 + v1 * a1 + v2 * a2, w)


@_jit
def _wrap(a):
    """a wrapped to [−π, π]."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


@_jit
def render_tick(kinds, P, M, T, state, goal, R, has_rotation, radius, contact_radius, k_twist, torsion_slip, dt, out):
    """One rendering tick for a spherical fingertip at ``goal`` (rotation R if ``has_rotation``).

    Frictionless proxy by the god object, then the friction cone (Harwin & Melder 2002): the proxy sticks while
    the tangential pull k·|stuck − free| stays within μ_s k·depth, slides at the dynamic cone's edge μ_d once it
    breaks away, and sticks again when the pull falls within the dynamic cone (hysteresis). The torsional proxy
    about the contact normal is the soft-finger model (Barbagli et al. 2004) with the torsional friction bound of a
    Hertzian contact disc of radius a, (3π/16) μ a F_n (Howe & Cutkosky), with the same stick/slip rule and a switch
    to disable slip. ``k_twist`` < 0 means the default k a². The material's damping b adds −b v_n along the normal,
    v_n the finger's velocity into the surface over the tick ``dt`` [s], limited so that the normal force never
    pulls the finger in (friction bounds stay those of the spring force). ``state`` (NSTATE) is updated, ``out``
    (NOUT) filled.
    """
    v0 = v1 = v2 = 0.0
    if state[S_HAS_PREV] != 0.0 and dt > 0.0:
        v0, v1, v2 = (goal[0] - state[S_PREV]) / dt, (goal[1] - state[S_PREV + 1]) / dt, (goal[2] - state[S_PREV + 2]) / dt
    state[S_PREV], state[S_PREV + 1], state[S_PREV + 2] = goal[0], goal[1], goal[2]
    state[S_HAS_PREV] = 1.0
    free = np.empty(3)
    god_object(kinds, P, T, state[0:3], goal, radius, free)
    push_out(kinds, P, T, free, radius)
    d, n0, n1, n2, idx = nearest(kinds, P, T, free[0], free[1], free[2])
    g0, g1, g2 = free[0] - goal[0], free[1] - goal[1], free[2] - goal[2]
    depth2 = g0 * g0 + g1 * g1 + g2 * g2
    out[:] = 0.0
    out[O_OBJECT] = idx
    if depth2 <= 1e-24:  # nothing holds the proxy back: free space
        state[0:3] = free
        state[S_CONTACT] = 0.0
        state[S_SLIDING] = 0.0
        out[O_NORMAL], out[O_NORMAL + 1], out[O_NORMAL + 2] = n0, n1, n2
        out[O_PROXY : O_PROXY + 3] = free
        return
    k, mus, mud = M[idx, 0], M[idx, 1], M[idx, 2]
    # The frictionless force k (free − goal) defines the contact normal for friction (at an edge or corner it is
    # not any single face's normal), and its length the depth: then F_n = k·depth and F_t = k·|proxy − free|.
    depth = math.sqrt(depth2)
    if depth > 1e-15:
        n0, n1, n2 = g0 / depth, g1 / depth, g2 / depth
    if state[S_CONTACT] == 0.0:
        state[0:3] = free
        state[S_SLIDING] = 0.0
        if has_rotation:
            state[S_TWIST] = twist_about(R, n0, n1, n2)
    # the stuck proxy stays where it was, moved into the plane through the frictionless proxy normal to n
    s = (state[0] - free[0]) * n0 + (state[1] - free[1]) * n1 + (state[2] - free[2]) * n2
    st0, st1, st2 = state[0] - s * n0, state[1] - s * n1, state[2] - s * n2
    t0, t1, t2 = st0 - free[0], st1 - free[1], st2 - free[2]
    t_len = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    limit_s, limit_d = mus * depth, mud * depth
    target = np.empty(3)
    if state[S_SLIDING] != 0.0 and t_len <= limit_d:
        state[S_SLIDING] = 0.0
    elif state[S_SLIDING] == 0.0 and t_len > limit_s:
        state[S_SLIDING] = 1.0
    if state[S_SLIDING] == 0.0:
        target[0], target[1], target[2] = st0, st1, st2
    else:
        f = limit_d / t_len
        target[0], target[1], target[2] = free[0] + f * t0, free[1] + f * t1, free[2] + f * t2
    # move from the frictionless proxy toward the friction target without entering anything
    x = np.empty(3)
    nn = np.empty(3)
    proxy = x if first_hit(kinds, P, T, free, target, radius, x, nn) else target
    push_out(kinds, P, T, proxy, radius)
    state[0:3] = proxy
    state[S_CONTACT] = 1.0
    for i in range(3):
        out[O_FORCE + i] = k * (proxy[i] - goal[i])
    b = M[idx, 3]
    if b > 0.0:
        fs = out[0] * n0 + out[1] * n1 + out[2] * n2
        fd = max(-b * (v0 * n0 + v1 * n1 + v2 * n2), -fs)  # pushes back on a finger moving in, never pulls
        out[0] += fd * n0
        out[1] += fd * n1
        out[2] += fd * n2
    torque = 0.0
    if has_rotation:
        kt = k_twist if k_twist >= 0.0 else k * contact_radius * contact_radius
        phi_f = twist_about(R, n0, n1, n2)
        fn = max(out[0] * n0 + out[1] * n1 + out[2] * n2, 0.0)
        mu = mud if state[S_TWIST_SLIDING] != 0.0 else mus
        tmax = 3.0 * math.pi / 16.0 * mu * contact_radius * fn
        diff = _wrap(state[S_TWIST] - phi_f)
        if torsion_slip and kt * abs(diff) > tmax:
            state[S_TWIST_SLIDING] = 1.0
            tmax_d = 3.0 * math.pi / 16.0 * mud * contact_radius * fn
            diff = math.copysign(tmax_d / kt, diff) if kt > 0.0 else 0.0
            state[S_TWIST] = phi_f + diff
        else:
            state[S_TWIST_SLIDING] = 0.0
        torque = kt * diff
    out[O_TORQUE] = torque
    out[O_NORMAL], out[O_NORMAL + 1], out[O_NORMAL + 2] = n0, n1, n2
    out[O_PROXY : O_PROXY + 3] = proxy
    out[O_DEPTH] = depth
    out[O_SLIDING] = state[S_SLIDING]
    out[O_TWIST_SLIDING] = state[S_TWIST_SLIDING]
    out[O_CONTACT] = 1.0


@_jit
def carry_state(state, c_old, c_new, R_delta, twist_delta):
    """Move a stuck contact with the object it touches: the proxy rides along (rotated by R_delta about the
    object's old centre, then translated to the new one) and the torsional proxy turns by twist_delta."""
    if state[S_CONTACT] == 0.0:
        return
    d0, d1, d2 = state[0] - c_old[0], state[1] - c_old[1], state[2] - c_old[2]
    for k in range(3):
        state[k] = R_delta[k, 0] * d0 + R_delta[k, 1] * d1 + R_delta[k, 2] * d2 + c_new[k]
    state[S_TWIST] += twist_delta
