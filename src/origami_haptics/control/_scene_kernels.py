"""The rendered side of a tick as one compiled call (:func:`render_tick`): the tracked fingers into the world
(centres and orientations), the world's step (``haptics._body_kernels.world_tick``: every fingertip contact, the
dynamic bodies), and finger 0's wrench into the device frame. It is the common tick of
:meth:`~origami_haptics.control.fingers.FingerScene.render`: every finger seen is already in the world and none is
held clear after a teleport. Anything else (a finger seen for the first time, which must be tested clear of every
object and added; a finger parked inside an object; a zero quaternion, which must raise) returns :data:`PYTHON`
before the world steps, and the scene does the tick in Python, as before.

Why: written in Python with plain floats, the rendering side cost about 30 µs of a tick on the project's 2-core VM
(``sum(range(1000))`` 28 µs), of which the world's kernel was 5; most of it was per-finger glue.
"""

from __future__ import annotations

import math

from origami_haptics._util import rotations as _rot
from origami_haptics._util.jit import jit as _jit
from origami_haptics.haptics._body_kernels import world_tick

__all__: list[str] = []  # private kernels, imported by name

#: :func:`render_tick`'s answer when the scene must do the tick in Python (module docstring)
PYTHON = 1

_unit_rows = _jit(_rot.unit_rows)


@_jit
def fingers_in(f, fmap, goals, centres, Rflat, seen, t):
    """Each finite row of ``f`` (n, 7: x, y, z [m], quaternion) into its world finger ``fmap[i]``'s goal, last
    centre and rotation (row by row, the quaternion normalised as ``rotations.matrix_rows`` does), and ``seen[i]``
    = ``t``; a row with a NaN or inf keeps the last. Returns :data:`PYTHON` at the first row the kernel cannot take
    (a finger not in the world, a zero or non-finite quaternion norm), else 0; what it wrote before is what the
    Python form writes too."""
    for i in range(f.shape[0]):
        finite = True
        for j in range(7):
            if not math.isfinite(f[i, j]):
                finite = False
        if not finite:
            continue
        k = fmap[i]
        if k < 0:
            return PYTHON
        w, x, y, z = f[i, 3], f[i, 4], f[i, 5], f[i, 6]
        n = math.sqrt(w * w + x * x + y * y + z * z)
        if not n >= 1e-9 or not math.isfinite(n):
            return PYTHON
        for j in range(3):
            goals[k, j] = centres[k, j] = f[i, j]
        r = _unit_rows(w / n, x / n, y / n, z / n)
        for j in range(9):
            Rflat[k, j] = r[j]
        seen[i] = t
    return 0


@_jit
def device_wrench(o, r, a, wrench):
    """The wrench ON the finger into the device frame: ``wrench`` = (Rdᵀ F, (Rdᵀ n)_z τn) with Rd = R0 R_fd, as
    R_fdᵀ (R0ᵀ ·); ``o`` is the world's output row (force [N], torque about the normal [N·m], normal), ``r`` the
    finger's rotation R0 and ``a`` the ``fingertip_from_device`` rotation R_fd, both row by row."""
    fx, fy, fz, tn, nx, ny, nz = o[0], o[1], o[2], o[3], o[4], o[5], o[6]
    gx = r[0] * fx + r[3] * fy + r[6] * fz
    gy = r[1] * fx + r[4] * fy + r[7] * fz
    gz = r[2] * fx + r[5] * fy + r[8] * fz
    hx = r[0] * nx + r[3] * ny + r[6] * nz  # R0ᵀ n: the torque is tn n, only its device-z part is rendered
    hy = r[1] * nx + r[4] * ny + r[7] * nz
    hz = r[2] * nx + r[5] * ny + r[8] * nz
    wrench[0] = a[0] * gx + a[3] * gy + a[6] * gz
    wrench[1] = a[1] * gx + a[4] * gy + a[7] * gz
    wrench[2] = a[2] * gx + a[5] * gy + a[8] * gz
    wrench[3] = tn * (a[2] * hx + a[5] * hy + a[8] * hz)


@_jit
def render_tick(f, fmap, centres, seen, t, goals, Rflat, fd, wrench,
                kinds, P, M, T, fstate, wgoals, wRs, has_r, fpar, out, bpar, bstate, planes, n_grounded, gravity, dt):
    """The common tick of ``FingerScene.render`` (module docstring): :func:`fingers_in`, the world's goals and
    rotations from the scene's (as ``World.tick`` copies them), ``world_tick``, then :func:`device_wrench` of input
    finger 0 (zero when it is not in the world). Returns :data:`PYTHON` (nothing stepped) or 0."""
    if fingers_in(f, fmap, goals, centres, Rflat, seen, t) != 0:
        return PYTHON
    nf = fstate.shape[0]
    for k in range(nf):
        has_r[k] = True
        for j in range(3):
            wgoals[k, j] = goals[k, j]
        for a in range(3):
            for b in range(3):
                wRs[k, a, b] = Rflat[k, 3 * a + b]
    world_tick(kinds, P, M, T, fstate, wgoals, wRs, has_r, fpar, out, bpar, bstate, planes, n_grounded, gravity, dt)
    k0 = fmap[0] if f.shape[0] > 0 else -1
    if k0 < 0:
        for j in range(4):
            wrench[j] = 0.0
    else:
        device_wrench(out[k0], Rflat[k0], fd, wrench)
    return 0
