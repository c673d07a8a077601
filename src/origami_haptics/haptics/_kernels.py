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
from origami_haptics.haptics.contact import disc_torsion, disc_torsion_arm, limit_surface_return

__all__: list[str] = []  # private kernels, imported by name


# contact state: proxy (0:3), sliding, in contact, twist proxy, twist sliding, previous finger position (7:10) and
# whether there is one; for the passivity observer: the wrench displayed over the last tick (force 11:14, torque
# about the normal 14, that normal 15:18), the previous finger rotation (18:27) and whether there is one, the energy
# the port has taken in from the finger [J], the finger's last twist increment about the normal [rad], and the
# finger's displacement (30:33) and twist increment (33) over the tick before
S_PROXY, S_SLIDING, S_CONTACT, S_TWIST, S_TWIST_SLIDING, S_PREV, S_HAS_PREV = 0, 3, 4, 5, 6, 7, 10
S_PREV_F, S_PREV_TAU, S_PREV_N, S_PREV_R, S_HAS_PREV_R, S_ENERGY, S_DPHI = 11, 14, 15, 18, 27, 28, 29
S_PREV_D, S_PREV_DPHI = 30, 33
NSTATE = 34
# output: force (0:3), torque about the normal, normal (4:7), proxy (7:10), depth, sliding, twist sliding,
# in contact, object index; the virtual environment's side of the contact before the passivity controller (force
# 15:18, torque 18: what a dynamic body feels), the controller's scale factor (19) and the port energy (20) [J]
O_FORCE, O_TORQUE, O_NORMAL, O_PROXY, O_DEPTH, O_SLIDING, O_TWIST_SLIDING, O_CONTACT, O_OBJECT = 0, 3, 4, 7, 10, 11, 12, 13, 14
O_VE_FORCE, O_VE_TORQUE, O_PC_SCALE, O_ENERGY = 15, 18, 19, 20
NOUT = 21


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
def _observe(state, goal, R, has_rotation):
    """Passivity observer (Hannaford & Ryu 2002), exact for a zero-order hold: the energy the finger put into the
    port over the tick that just ended, −(F·Δx + τ Δφ) with the wrench held over it and the finger's real motion,
    is added to ``state[S_ENERGY]``. Returns the finger's displacement over that tick (for the prediction)."""
    d0, d1, d2 = goal[0] - state[S_PREV], goal[1] - state[S_PREV + 1], goal[2] - state[S_PREV + 2]
    dphi = 0.0
    if has_rotation and state[S_HAS_PREV_R] != 0.0:
        # the finger's twist over the tick about the normal the torque was displayed about: R_k R_{k−1}ᵀ
        Rp = state[S_PREV_R:S_PREV_R + 9]
        D = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                D[i, j] = R[i, 0] * Rp[3 * j] + R[i, 1] * Rp[3 * j + 1] + R[i, 2] * Rp[3 * j + 2]
        dphi = twist_about(D, state[S_PREV_N], state[S_PREV_N + 1], state[S_PREV_N + 2])
    work = (state[S_PREV_F] * d0 + state[S_PREV_F + 1] * d1 + state[S_PREV_F + 2] * d2 + state[S_PREV_TAU] * dphi)
    state[S_ENERGY] -= work
    state[S_PREV_DPHI] = state[S_DPHI]
    state[S_DPHI] = dphi
    return d0, d1, d2


@_jit
def _damp_stuck(out, torque, n0, n1, n2, v0, v1, v2, spin_f, sv, sw, c, a, a_fric, limit, coupled):
    """Damping of a stuck contact's relative motion (finger against the object it touches): −c v_rel, and
    −(c a²/2) (ω_f − ω_o)·n about the normal (the torsional counterpart of a uniform disc, :mod:`contact`, as
    k_θ = k a²/2), added into ``out``'s force;
    returns the torque. The normal part never pulls the finger in, and the tangential and torsional parts are
    scaled back (by β ≤ 1) so the wrench stays inside the static cone or limit surface ``limit`` = μ_s F_n (with
    the torsional bound of a contact disc of radius ``a_fric``).

    Without it a body held between stuck fingertips rings on their tangential springs: nothing else dissipates
    (the friction proxy is lossless while stuck and the body integrator nearly conserves energy)."""
    r0, r1, r2 = v0 - sv[0], v1 - sv[1], v2 - sv[2]
    rn = r0 * n0 + r1 * n1 + r2 * n2
    fs = out[0] * n0 + out[1] * n1 + out[2] * n2
    fdn = max(-c * rn, -fs)
    b0, b1, b2 = -c * (r0 - rn * n0), -c * (r1 - rn * n1), -c * (r2 - rn * n2)
    tau_d = -disc_torsion(c, a) * (spin_f - (sw[0] * n0 + sw[1] * n1 + sw[2] * n2))
    # β: the largest step along the damping that stays inside |(F_t, τ/ca)| ≤ limit (quadratic in β)
    ca = disc_torsion_arm(a_fric)
    t0, t1, t2 = out[0] - fs * n0, out[1] - fs * n1, out[2] - fs * n2
    wa = torque / ca if coupled else 0.0
    wb = tau_d / ca if coupled else 0.0
    AA = t0 * t0 + t1 * t1 + t2 * t2 + wa * wa
    AB = t0 * b0 + t1 * b1 + t2 * b2 + wa * wb
    BB = b0 * b0 + b1 * b1 + b2 * b2 + wb * wb
    beta = 1.0
    if BB > 0.0 and AA + 2.0 * AB + BB > limit * limit:
        disc = AB * AB - BB * (AA - limit * limit)
        beta = max(0.0, (-AB + math.sqrt(max(disc, 0.0))) / BB)
        beta = min(beta, 1.0)
    out[0] += beta * b0 + fdn * n0
    out[1] += beta * b1 + fdn * n1
    out[2] += beta * b2 + fdn * n2
    return torque + beta * tau_d


@_jit
def render_tick(kinds, P, M, T, state, goal, R, has_rotation, radius, contact_radius, k_twist, torsion_slip, dt,
                passivity, surface_v, surface_w, coupling_damping, hertz_load, out):
    """One rendering tick for a spherical fingertip at ``goal`` (rotation R if ``has_rotation``).

    Frictionless proxy by the god object, then friction. Without torsion (no rotation given, or ``torsion_slip``
    off, as in the paper) it is the friction cone (Harwin & Melder 2002): the proxy sticks while the tangential
    pull k·|stuck − free| stays within μ_s k·depth, slides at the dynamic cone's edge μ_d once it breaks away, and
    sticks again when the pull falls within the dynamic cone (hysteresis). With torsion the linear and torsional
    proxies slip together on the elliptical limit surface of a soft finger (Howe & Cutkosky 1996; device-facts §4
    soft.limit): (F_t/(μF_n))² + (τ/τ_max)² ≤ 1 with τ_max = (2/3) μ a F_n (uniform disc, :mod:`contact`); a trial wrench outside
    the static ellipse starts the slip, and while sliding both proxies return onto the dynamic ellipse along its
    normal (maximum dissipation: the slip is normal to the limit surface at the returned wrench). The
    torsional proxy is the soft-finger model (Barbagli et al. 2004). ``k_twist`` < 0 means the default k a²/2
    (:func:`contact.disc_torsion`).

    The material's damping b adds −b v_n along the normal, v_n the finger's velocity into the surface over the tick
    ``dt`` [s], limited so that the normal force never pulls the finger in. F_n for the friction bounds is the
    spring's, k·depth.

    ``passivity``: the passivity observer and controller on the port to the finger. The observer sums the exact
    zero-order-hold energy of past ticks; the controller scales the wrench to be displayed by α ∈ [0, 1] so that,
    with the finger moving on as in the last tick, the port will not have put out more energy than it took in.
    Scaling (rather than Hannaford & Ryu's added damper) keeps the wrench inside the friction cone and limit
    surface and never pulls the finger. Energy taken in during a contact that has ended is dropped (a debt is
    kept). The virtual environment's side (O_VE_*) is the wrench before scaling. Why not virtual damping: Colgate
    & Schenkel's condition for a sampled wall, b > K T/2 + |B|, asks for physical damping b of the device (0.13
    N·s/m at the fingertip for K = 500 N/m at 1900 Hz) and counts virtual damping B against it; the model has no
    viscous term to rely on, so the guarantee here is the energy bookkeeping of the port itself.

    ``hertz_load`` [N] > 0 lets the contact radius for the friction bounds grow with the load as Hertz contact of
    a sphere does, a = ``contact_radius`` (F_n / ``hertz_load``)^⅓ (so τ_max ∝ F_n^(4/3)); ≤ 0 keeps it constant.
    k_θ stays k a²/2 at the nominal radius (a load-dependent stiffness would make the torsional spring
    non-conservative).

    ``coupling_damping`` c [N·s/m] > 0 (a dynamic body's contact, see :func:`_damp_stuck`) damps a stuck contact's
    relative motion; ``surface_v``, ``surface_w`` are the touched object's velocity at the contact and its angular
    velocity (zero for grounded objects). ``state`` (NSTATE) is updated, ``out`` (NOUT) filled.
    """
    v0 = v1 = v2 = 0.0
    d0 = d1 = d2 = 0.0
    if state[S_HAS_PREV] != 0.0:
        d0, d1, d2 = _observe(state, goal, R, has_rotation)
        if dt > 0.0:
            v0, v1, v2 = d0 / dt, d1 / dt, d2 / dt
    state[S_PREV], state[S_PREV + 1], state[S_PREV + 2] = goal[0], goal[1], goal[2]
    state[S_HAS_PREV] = 1.0
    p0, p1, p2 = state[S_PREV_D], state[S_PREV_D + 1], state[S_PREV_D + 2]  # the step before (for the controller)
    state[S_PREV_D], state[S_PREV_D + 1], state[S_PREV_D + 2] = d0, d1, d2
    if has_rotation:
        for i in range(3):
            for j in range(3):
                state[S_PREV_R + 3 * i + j] = R[i, j]
    state[S_HAS_PREV_R] = 1.0 if has_rotation else 0.0
    free = np.empty(3)
    god_object(kinds, P, T, state[0:3], goal, radius, free)
    push_out(kinds, P, T, free, radius)
    d, n0, n1, n2, idx = nearest(kinds, P, T, free[0], free[1], free[2])
    g0, g1, g2 = free[0] - goal[0], free[1] - goal[1], free[2] - goal[2]
    depth2 = g0 * g0 + g1 * g1 + g2 * g2
    out[:] = 0.0
    out[O_OBJECT] = idx
    out[O_PC_SCALE] = 1.0
    if depth2 <= 1e-24:  # nothing holds the proxy back: free space
        state[0:3] = free
        state[S_CONTACT] = 0.0
        state[S_SLIDING] = 0.0
        state[S_TWIST_SLIDING] = 0.0
        state[S_ENERGY] = min(state[S_ENERGY], 0.0)
        state[S_PREV_F], state[S_PREV_F + 1], state[S_PREV_F + 2], state[S_PREV_TAU] = 0.0, 0.0, 0.0, 0.0
        out[O_NORMAL], out[O_NORMAL + 1], out[O_NORMAL + 2] = n0, n1, n2
        out[O_PROXY : O_PROXY + 3] = free
        out[O_ENERGY] = state[S_ENERGY]
        return
    k, mus, mud = M[idx, 0], M[idx, 1], M[idx, 2]
    # The frictionless force k (free − goal) defines the contact normal for friction (at an edge or corner it is
    # not any single face's normal), and its length the depth: then F_n = k·depth and F_t = k·|proxy − free|.
    depth = math.sqrt(depth2)
    if depth > 1e-15:
        n0, n1, n2 = g0 / depth, g1 / depth, g2 / depth
    phi_f = twist_about(R, n0, n1, n2) if has_rotation else 0.0
    if state[S_CONTACT] == 0.0:
        state[0:3] = free
        state[S_SLIDING] = 0.0
        state[S_TWIST_SLIDING] = 0.0
        state[S_TWIST] = phi_f
    # the stuck proxy stays where it was, moved into the plane through the frictionless proxy normal to n
    s = (state[0] - free[0]) * n0 + (state[1] - free[1]) * n1 + (state[2] - free[2]) * n2
    st0, st1, st2 = state[0] - s * n0, state[1] - s * n1, state[2] - s * n2
    t0, t1, t2 = st0 - free[0], st1 - free[1], st2 - free[2]
    t_len = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    kt = k_twist if k_twist >= 0.0 else disc_torsion(k, contact_radius)
    diff = _wrap(state[S_TWIST] - phi_f) if has_rotation else 0.0
    fn = k * depth
    coupled = has_rotation and torsion_slip
    # squared size of the trial wrench in units of the friction limit for μ = 1: the cone alone, or the ellipse
    a_fric = contact_radius * (fn / hertz_load) ** (1.0 / 3.0) if hertz_load > 0.0 else contact_radius
    ca = disc_torsion_arm(a_fric)
    size2 = (k * t_len) ** 2 + ((kt * diff / ca) ** 2 if coupled else 0.0)
    lim2 = fn * fn
    # a sliding proxy is left exactly on the dynamic cone: a finger that then stops lies on that boundary to within
    # rounding, and the contact must stick (it did in one form and slid in another by 4e-15: issue 22), so the
    # boundary counts as inside by a relative 1e-9 (far below the ~1e-4 a moving finger puts between them per tick)
    if state[S_SLIDING] != 0.0 and size2 <= mud * mud * lim2 * (1.0 + 1e-9):
        state[S_SLIDING] = 0.0
    elif state[S_SLIDING] == 0.0 and size2 > mus * mus * lim2:
        state[S_SLIDING] = 1.0
    target = np.empty(3)
    if state[S_SLIDING] == 0.0:
        target[0], target[1], target[2] = st0, st1, st2
    else:
        if coupled:  # onto the dynamic ellipse along its normal (maximum dissipation, contact.limit_surface_return)
            f, fth = limit_surface_return(k * t_len, kt * diff, mud * fn, mud * ca * fn, k, kt)
            diff *= fth
            state[S_TWIST] = phi_f + diff
        else:  # onto the dynamic cone, radially (the same thing for the cone alone)
            f = mud * fn / math.sqrt(size2)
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
        if coupled:
            state[S_TWIST_SLIDING] = state[S_SLIDING]
        else:
            state[S_TWIST_SLIDING] = 0.0
        torque = kt * diff
    if coupling_damping > 0.0 and state[S_SLIDING] == 0.0 and dt > 0.0:
        torque = _damp_stuck(out, torque, n0, n1, n2, v0, v1, v2, state[S_DPHI] / dt if has_rotation else 0.0,
                             surface_v, surface_w, coupling_damping, contact_radius, a_fric, mus * fn, coupled)
    out[O_VE_FORCE], out[O_VE_FORCE + 1], out[O_VE_FORCE + 2], out[O_VE_TORQUE] = out[0], out[1], out[2], torque
    if passivity:
        # the work the port would do on the finger over the next tick if the finger moved on with the same
        # acceleration, plus a margin for the change of its step (so a smooth reversal is not underestimated)
        e0, e1, e2 = d0 - p0, d1 - p1, d2 - p2
        ephi = state[S_DPHI] - state[S_PREV_DPHI]
        predicted = (out[0] * (d0 + e0) + out[1] * (d1 + e1) + out[2] * (d2 + e2) + torque * (state[S_DPHI] + ephi)
                     + math.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2])
                     * math.sqrt(e0 * e0 + e1 * e1 + e2 * e2) + abs(torque * ephi))
        if predicted > 0.0 and predicted > state[S_ENERGY]:
            alpha = max(state[S_ENERGY], 0.0) / predicted
            out[0] *= alpha
            out[1] *= alpha
            out[2] *= alpha
            torque *= alpha
            out[O_PC_SCALE] = alpha
    state[S_PREV_F], state[S_PREV_F + 1], state[S_PREV_F + 2], state[S_PREV_TAU] = out[0], out[1], out[2], torque
    state[S_PREV_N], state[S_PREV_N + 1], state[S_PREV_N + 2] = n0, n1, n2
    out[O_TORQUE] = torque
    out[O_NORMAL], out[O_NORMAL + 1], out[O_NORMAL + 2] = n0, n1, n2
    out[O_PROXY : O_PROXY + 3] = proxy
    out[O_DEPTH] = depth
    out[O_SLIDING] = state[S_SLIDING]
    out[O_TWIST_SLIDING] = state[S_TWIST_SLIDING]
    out[O_CONTACT] = 1.0
    out[O_ENERGY] = state[S_ENERGY]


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
