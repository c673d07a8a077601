"""Compiled rigid-body dynamics of :mod:`bodies`: the ground contact, the step (semi-implicit Euler for the centre,
a symplectic splitting of the free rotation), the fingertips'
reactions, and one world tick (render every fingertip, step every body, carry the stuck fingers along)."""

from __future__ import annotations

import math

import numpy as np

from origami_haptics._util.jit import jit as _jit
from origami_haptics.haptics.kinds import ShapeKind
from origami_haptics.haptics import _kernels as RK

__all__: list[str] = []  # private kernels, imported by name

# body state: position (0:3), quaternion w x y z (3:7), velocity (7:10), angular velocity, world (10:13)
NB_STATE = 13
# parameters: mass, principal inertia (1:4), kind (ShapeKind.BOX or ShapeKind.SPHERE), half extents / radius (5:8),
# ground stiffness, damping, friction, angular damping, damping of the fingertips' stuck contacts
_MASS, _I, _KIND, _SIZE, _KG, _CG, _MUG, _DANG, _CD = 0, 1, 4, 5, 8, 9, 10, 11, 12
_BOX = float(ShapeKind.BOX)  # par[_KIND] of a box (else a sphere), the project's one shape-kind code
NB_PAR = 13


@_jit
def _quat_matrix(q, R):
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0], R[0, 1], R[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    R[1, 0], R[1, 1], R[1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    R[2, 0], R[2, 1], R[2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)


@_jit
def _ground(par, planes, st, R, dt, F, tau):
    """Penalty contact with every grounded plane (rows n0 n1 n2 d: n·x = d on the surface), added into F, tau.

    The Coulomb friction at a contact point is capped at what would stop that point's sliding within the step,
    shared among the points in contact: the impulse that stops a point is its speed times its effective mass
    1 / (1/m + (r × t)·I⁻¹(r × t)) along the sliding direction t (the lever arm makes a corner lighter than the
    body). Without the cap the explicit step overshoots into a two-step limit cycle instead of sticking.
    """
    m = par[_MASS]
    pts = np.empty((8, 3))
    npts = _corners(par, st, R, pts)
    n_in = 0
    for j in range(planes.shape[0]):
        for i in range(npts if par[_KIND] == _BOX else 1):
            if par[_KIND] == _BOX:
                h = pts[i, 0] * planes[j, 0] + pts[i, 1] * planes[j, 1] + pts[i, 2] * planes[j, 2]
            else:
                h = st[0] * planes[j, 0] + st[1] * planes[j, 1] + st[2] * planes[j, 2] - par[_SIZE]
            if h < planes[j, 3]:
                n_in += 1
    if n_in == 0:
        return
    for j in range(planes.shape[0]):
        n0, n1, n2, d = planes[j, 0], planes[j, 1], planes[j, 2], planes[j, 3]
        if par[_KIND] != _BOX:  # sphere: its point nearest the plane
            npts = 1
            rad = par[_SIZE]
            pts[0, 0], pts[0, 1], pts[0, 2] = st[0] - rad * n0, st[1] - rad * n1, st[2] - rad * n2
        for i in range(npts):
            pen = d - (pts[i, 0] * n0 + pts[i, 1] * n1 + pts[i, 2] * n2)
            if pen <= 0.0:
                continue
            r0, r1, r2 = pts[i, 0] - st[0], pts[i, 1] - st[1], pts[i, 2] - st[2]
            w0, w1, w2 = st[10], st[11], st[12]
            v0 = st[7] + w1 * r2 - w2 * r1
            v1 = st[8] + w2 * r0 - w0 * r2
            v2 = st[9] + w0 * r1 - w1 * r0
            vn = v0 * n0 + v1 * n1 + v2 * n2
            fn = max(par[_KG] * pen - par[_CG] * vn, 0.0)
            t0, t1, t2 = v0 - vn * n0, v1 - vn * n1, v2 - vn * n2
            speed = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            f0, f1, f2 = fn * n0, fn * n1, fn * n2
            if speed > 0.0:
                u0, u1, u2 = t0 / speed, t1 / speed, t2 / speed
                c0, c1, c2 = r1 * u2 - r2 * u1, r2 * u0 - r0 * u2, r0 * u1 - r1 * u0  # r × t
                k_inv = 1.0 / m
                for a in range(3):  # (r × t)·I⁻¹(r × t) through the body axes
                    cb = R[0, a] * c0 + R[1, a] * c1 + R[2, a] * c2
                    k_inv += cb * cb / par[_I + a]
                ft = min(par[_MUG] * fn, speed / (k_inv * n_in * dt))
                f0 -= ft * u0
                f1 -= ft * u1
                f2 -= ft * u2
            F[0] += f0
            F[1] += f1
            F[2] += f2
            tau[0] += r1 * f2 - r2 * f1
            tau[1] += r2 * f0 - r0 * f2
            tau[2] += r0 * f1 - r1 * f0


@_jit
def _corners(par, st, R, pts):
    """A box's eight corners (world) into ``pts``; returns how many points (0 for a sphere)."""
    if par[_KIND] != _BOX:
        return 0
    n = 0
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            for sz in (-1.0, 1.0):
                lx, ly, lz = sx * par[_SIZE], sy * par[_SIZE + 1], sz * par[_SIZE + 2]
                for k in range(3):
                    pts[n, k] = st[k] + R[k, 0] * lx + R[k, 1] * ly + R[k, 2] * lz
                n += 1
    return n


@_jit
def _mechanical_energy(par, planes, st, gravity):
    """Kinetic + gravitational (m g z) + elastic energy of the ground's penalty springs [J]; and whether any
    point touches the ground."""
    R = np.empty((3, 3))
    _quat_matrix(st[3:7], R)
    m = par[_MASS]
    e = 0.5 * m * (st[7] * st[7] + st[8] * st[8] + st[9] * st[9]) + m * gravity * st[2]
    for a in range(3):
        wb = R[0, a] * st[10] + R[1, a] * st[11] + R[2, a] * st[12]
        e += 0.5 * par[_I + a] * wb * wb
    pts = np.empty((8, 3))
    n = _corners(par, st, R, pts)
    touching = False
    for j in range(planes.shape[0]):
        n0, n1, n2, d = planes[j, 0], planes[j, 1], planes[j, 2], planes[j, 3]
        if n == 0:
            pen = d - (st[0] * n0 + st[1] * n1 + st[2] * n2 - par[_SIZE])
            if pen > 0.0:
                e += 0.5 * par[_KG] * pen * pen
                touching = True
        for i in range(n):
            pen = d - (pts[i, 0] * n0 + pts[i, 1] * n1 + pts[i, 2] * n2)
            if pen > 0.0:
                e += 0.5 * par[_KG] * pen * pen
                touching = True
    return e, touching


@_jit
def _rotate_free(par, q, Lb, dt):
    """Torque-free rotation over dt by the symmetric splitting of H = Σ L_i²/(2 I_i) into its three axes
    (McLachlan 1993; Touma & Wisdom 1994): each part turns the body about one principal axis by θ = L_i h / I_i
    (exactly: q ← q ⊗ (cos θ/2, sin θ/2 e_i)) and the body-frame momentum the other way (L_b ← Rot(e_i, −θ) L_b),
    in the order 1 2 3 2 1 with half, half, full, half, half steps. Each part conserves the world's angular
    momentum R L_b exactly and |L_b|; the composition is symplectic and second order, so the energy error stays
    bounded (no drift), unlike explicit Euler on Euler's equations (+0.82 % in 2 s)."""
    for step in range(5):
        i = (0, 1, 2, 1, 0)[step]
        h = dt if step == 2 else 0.5 * dt
        th = h * Lb[i] / par[_I + i]
        c, s = math.cos(th), math.sin(th)
        j, k = (i + 1) % 3, (i + 2) % 3
        lj, lk = Lb[j], Lb[k]
        Lb[j], Lb[k] = c * lj + s * lk, -s * lj + c * lk  # Rot(e_i, −θ) on the body-frame momentum
        ch, sh = math.cos(0.5 * th), math.sin(0.5 * th)
        r = np.zeros(4)
        r[0], r[1 + i] = ch, sh
        qw, qx, qy, qz = q[0], q[1], q[2], q[3]
        q[0] = qw * r[0] - qx * r[1] - qy * r[2] - qz * r[3]
        q[1] = qw * r[1] + qx * r[0] + qy * r[3] - qz * r[2]
        q[2] = qw * r[2] - qx * r[3] + qy * r[0] + qz * r[1]
        q[3] = qw * r[3] + qx * r[2] - qy * r[1] + qz * r[0]
    s = 1.0 / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for a in range(4):
        q[a] *= s


@_jit
def body_step(par, planes, st, force, torque, gravity, dt):
    """Advance body state ``st`` by dt [s] under an external force [N] (at the centre) and torque [N·m].

    Kick then drift (semi-implicit Euler for the centre; for the rotation the world angular momentum L = R I ω
    takes the torque's impulse, then :func:`_rotate_free`). Angular damping c [1/s] scales L by exp(−c dt), the
    exact solution of L̇ = −c L. While the body touches the ground, the step may not add energy beyond the
    external (fingers') work: entering and leaving a penalty spring between samples can gain energy (up to 1.9 %
    of a bounce); any such gain is taken off the kinetic energy."""
    R = np.empty((3, 3))
    _quat_matrix(st[3:7], R)
    m = par[_MASS]
    e0, touch0 = _mechanical_energy(par, planes, st, gravity)
    F = np.empty(3)
    tau = np.empty(3)
    for k in range(3):
        F[k] = force[k]
        tau[k] = torque[k]
    F[2] -= m * gravity
    _ground(par, planes, st, R, dt, F, tau)
    w_old = st[10:13].copy()
    for k in range(3):
        st[7 + k] += dt * F[k] / m
        st[k] += dt * st[7 + k]
    # L in the world takes the impulse; then into body axes (I_b L_b = ω_b)
    Lw = np.empty(3)
    for k in range(3):
        Lw[k] = 0.0
        for a in range(3):
            wb = R[0, a] * st[10] + R[1, a] * st[11] + R[2, a] * st[12]
            Lw[k] += R[k, a] * par[_I + a] * wb
        Lw[k] += dt * tau[k]
    damp = math.exp(-dt * par[_DANG])
    Lb = np.empty(3)
    for a in range(3):
        Lb[a] = (R[0, a] * Lw[0] + R[1, a] * Lw[1] + R[2, a] * Lw[2]) * damp
    _rotate_free(par, st[3:7], Lb, dt)
    _quat_matrix(st[3:7], R)
    for k in range(3):
        st[10 + k] = R[k, 0] * Lb[0] / par[_I] + R[k, 1] * Lb[1] / par[_I + 1] + R[k, 2] * Lb[2] / par[_I + 2]
    e1, touch1 = _mechanical_energy(par, planes, st, gravity)
    if touch0 or touch1:
        work = dt * (force[0] * st[7] + force[1] * st[8] + force[2] * st[9])
        for k in range(3):
            work += dt * torque[k] * 0.5 * (w_old[k] + st[10 + k])
        excess = e1 - (e0 + work)
        if excess > 0.0:
            ke = 0.5 * m * (st[7] * st[7] + st[8] * st[8] + st[9] * st[9])
            for a in range(3):
                ke += 0.5 * Lb[a] * Lb[a] / par[_I + a]
            sc = math.sqrt(max(ke - excess, 0.0) / ke) if ke > 0.0 else 0.0
            for k in range(3):
                st[7 + k] *= sc
                st[10 + k] *= sc


@_jit
def add_reaction(centre, proxy, normal, radius, force, torque_normal, F, tau):
    """Add a fingertip's reaction on a body into F, tau: −force at the contact point proxy − r n, and −torsion
    about the normal."""
    r0 = proxy[0] - radius * normal[0] - centre[0]
    r1 = proxy[1] - radius * normal[1] - centre[1]
    r2 = proxy[2] - radius * normal[2] - centre[2]
    f0, f1, f2 = -force[0], -force[1], -force[2]
    F[0] += f0
    F[1] += f1
    F[2] += f2
    tau[0] += r1 * f2 - r2 * f1 - torque_normal * normal[0]
    tau[1] += r2 * f0 - r0 * f2 - torque_normal * normal[1]
    tau[2] += r0 * f1 - r1 * f0 - torque_normal * normal[2]


@_jit
def world_tick(kinds, P, M, T, fstate, goals, Rs, has_r, fpar, out, bpar, bstate, planes, first_body, gravity, dt):
    """One tick of a world: render every fingertip, then step every body under the fingers' reactions, carry the
    fingers stuck to it, and write its new pose into the packed scene (P rows first_body + b)."""
    nf = fstate.shape[0]
    sv = np.empty(3)
    sw = np.empty(3)
    for f in range(nf):
        # the body this finger touched last tick: its velocity at the contact point damps a stuck contact
        sv[:] = 0.0
        sw[:] = 0.0
        c = 0.0
        b = int(out[f, RK.O_OBJECT]) - first_body
        if out[f, RK.O_CONTACT] != 0.0 and 0 <= b < bstate.shape[0]:
            st = bstate[b]
            rr = np.empty(3)
            for i in range(3):
                rr[i] = out[f, RK.O_PROXY + i] - fpar[f, 0] * out[f, RK.O_NORMAL + i] - st[i]
            sv[0] = st[7] + st[11] * rr[2] - st[12] * rr[1]
            sv[1] = st[8] + st[12] * rr[0] - st[10] * rr[2]
            sv[2] = st[9] + st[10] * rr[1] - st[11] * rr[0]
            sw[:] = st[10:13]
            c = bpar[b, _CD]
        RK.render_tick(kinds, P, M, T, fstate[f], goals[f], Rs[f], has_r[f], fpar[f, 0], fpar[f, 1], fpar[f, 2],
                       fpar[f, 3] != 0.0, dt, fpar[f, 4] != 0.0, sv, sw, c, fpar[f, 5], out[f])
    F = np.empty(3)
    tau = np.empty(3)
    R_old = np.empty((3, 3))
    R_new = np.empty((3, 3))
    R_delta = np.empty((3, 3))
    c_old = np.empty(3)
    for b in range(bstate.shape[0]):
        st = bstate[b]
        F[:] = 0.0
        tau[:] = 0.0
        for f in range(nf):
            if out[f, RK.O_CONTACT] != 0.0 and int(out[f, RK.O_OBJECT]) == first_body + b:
                # the body feels the contact's own wrench: the passivity controller acts on the device's port only
                add_reaction(st, out[f, RK.O_PROXY:RK.O_PROXY + 3], out[f, RK.O_NORMAL:RK.O_NORMAL + 3], fpar[f, 0],
                             out[f, RK.O_VE_FORCE:RK.O_VE_FORCE + 3], out[f, RK.O_VE_TORQUE], F, tau)
        c_old[:] = st[0:3]
        _quat_matrix(st[3:7], R_old)
        body_step(bpar[b], planes, st, F, tau, gravity, dt)
        _quat_matrix(st[3:7], R_new)
        for i in range(3):
            for j in range(3):
                R_delta[i, j] = R_new[i, 0] * R_old[j, 0] + R_new[i, 1] * R_old[j, 1] + R_new[i, 2] * R_old[j, 2]
        for f in range(nf):
            if out[f, RK.O_CONTACT] != 0.0 and int(out[f, RK.O_OBJECT]) == first_body + b:
                n = out[f, RK.O_NORMAL:RK.O_NORMAL + 3]
                RK.carry_state(fstate[f], c_old, st[0:3], R_delta, RK.twist_about(R_delta, n[0], n[1], n[2]))
        row = P[first_body + b]
        row[0:3] = st[0:3]
        if bpar[b, _KIND] == _BOX:  # a box: its rotation too (a sphere's row is centre and radius)
            for i in range(3):
                for j in range(3):
                    row[6 + 3 * i + j] = R_new[i, j]


@_jit
def move_grounded(P, index, pose, has_rotation, out, fstate):
    """Move grounded object ``index`` (row ``index`` of the packed scene P) to the centre ``pose[0:3]`` [m] and,
    with ``has_rotation``, a box to the rotation ``pose[3:12]`` (row by row), carrying the fingers whose last tick
    touched it as :func:`world_tick` carries those on a body (proxy rotated by R_new R_oldᵀ about the old centre,
    then translated to the new one; torsional proxy turned by the twist about the contact normal). Returns the
    number of fingers carried (0 when none touches it or it did not move)."""
    row = P[index]
    nf = min(fstate.shape[0], out.shape[0])
    touching = False
    for f in range(nf):
        if out[f, RK.O_CONTACT] != 0.0 and int(out[f, RK.O_OBJECT]) == index:
            touching = True
    c_old = np.empty(3)
    R_old = np.empty((3, 3))
    changed = False
    for i in range(3):
        c_old[i] = row[i]
        changed |= pose[i] != row[i]
        row[i] = pose[i]
    for i in range(3):
        for j in range(3):
            R_old[i, j] = row[6 + 3 * i + j]
    if has_rotation:
        for i in range(9):
            changed |= pose[3 + i] != row[6 + i]
            row[6 + i] = pose[3 + i]
    if not touching or not changed:
        return 0
    R_delta = np.eye(3)
    if has_rotation:
        for i in range(3):
            for j in range(3):
                R_delta[i, j] = (row[6 + 3 * i] * R_old[j, 0] + row[7 + 3 * i] * R_old[j, 1]
                                 + row[8 + 3 * i] * R_old[j, 2])
    c_new = row[0:3].copy()
    carried = 0
    for f in range(nf):
        if out[f, RK.O_CONTACT] != 0.0 and int(out[f, RK.O_OBJECT]) == index:
            n = out[f, RK.O_NORMAL:RK.O_NORMAL + 3]
            RK.carry_state(fstate[f], c_old, c_new, R_delta, RK.twist_about(R_delta, n[0], n[1], n[2]))
            carried += 1
    return carried


@_jit
def move_grounded_rows(P, objects, rows, has_rotation, moved, out, fstate):
    """:func:`move_grounded` for each object ``objects[k]`` with ``moved[k]``, to ``rows[k]`` (centre, then its
    rotation row by row when ``has_rotation[k]``): the moved objects of one tick in one call. Returns the number of
    fingers carried."""
    carried = 0
    for k in range(objects.shape[0]):
        if moved[k]:
            carried += move_grounded(P, objects[k], rows[k], has_rotation[k], out, fstate)
    return carried
