"""The safety rules of :mod:`origami_haptics.control.safety`, compiled: one function per rule over the tick's record
(:class:`~origami_haptics.control.tickdata.TickData` fields ``sup_*``, ``sat_*``, ``track_n``, ``in_box``) and
the supervisor's constants (:data:`~origami_haptics.control.tickdata.SAFETY_FIELDS`), applied in the order of an
array of rule codes made from ``safety.RULES`` (so the table is the order). A rule that fires writes its code,
the leg or axis and the numbers its reason quotes; Python turns them into words (``safety.explain``).

Each function does exactly what the float form in the table's order did (the reference in tests/tick_reference.py
holds it to the numpy form bit for bit): the same comparisons, the first of equal maxima, sums left to right.
"""

from __future__ import annotations

import math

from origami_haptics._util.jit import jit as _jit

__all__: list[str] = []  # private kernels, imported by name

# rule codes (0: none); safety.RULE_CODES maps each Rule to one of these, the order is the RULES table's
GAP, NON_FINITE, ASSEMBLY, SPEED, BACKEND, CURRENT, STALL, TRACKING, BOX, STOP, ERROR = range(1, 12)


@_jit
def _gap(d, c, t):
    gap = t - d.sup_t_last
    d.sup_t_last = t
    if gap > c.max_gap:  # NaN on the first tick compares False
        d.trip_value[0] = gap
        return True
    return False


@_jit
def _finite4(v):
    """The sum of four left to right is finite (numpy's sum of four: a NaN or an infinity anywhere gives False)."""
    return math.isfinite(v[0] + v[1] + v[2] + v[3])


@_jit
def _non_finite(angles, pose, target, cand):
    return not (_finite4(angles) and _finite4(pose) and _finite4(target) and _finite4(cand))


@_jit
def _speed(d, c, angles):
    if d.sup_has_last:
        m, k = -1.0, 0
        for i in range(4):
            x = abs(angles[i] - d.sup_last[i])
            if x > m:  # the first of equal maxima, as Python's max and numpy's argmax
                m, k = x, i
        if m > c.max_step:
            d.trip_leg, d.trip_value[0] = k, m
            return True
    for i in range(4):
        d.sup_last[i] = angles[i]
    d.sup_has_last = 1
    return False


@_jit
def _current(d, c, cand):
    m, k = -1.0, 0
    for i in range(4):
        if abs(cand[i]) > m:
            m, k = abs(cand[i]), i
    if m > c.i_max:
        d.trip_leg, d.trip_value[0] = k, cand[k]
        return True
    return False


@_jit
def _window_end(d, c, i, a, cur):
    """For motor ``i`` at angle ``a`` with candidate ``cur``: (saturation sign, ticks in the window after this one,
    window start, window middle), as the stall rule will see them, without changing anything."""
    s = 1.0 if cur >= c.i_sat else (-1.0 if cur <= -c.i_sat else 0.0)
    reset = s == 0.0 or s != d.sat_sign[i]
    n = 1 if reset else d.sat_n[i] + 1
    start = a if reset else d.sat_start[i]
    mid = a if n == (c.stall_ticks + 1) // 2 else d.sat_mid[i]
    return s, n, start, mid


@_jit
def _wrong_way(c, s, a, start, mid):
    # against the current AND not slowing down: a flipped sign accelerates the wrong way, while a motor braking a
    # fast move (full current against its speed, legitimately) slows down over the window
    moved = s * (a - start)
    first, second = s * (mid - start), s * (a - mid)
    return moved <= -c.stall_move and second <= first + c.count


@_jit
def stall_needs_load(d, c, angles, cand):
    """Whether this tick's stall rule will ask for the load at the measured pose (a saturated motor still at the
    end of its window): the caller computes the load only then. Changes nothing."""
    for i in range(4):
        s, n, start, mid = _window_end(d, c, i, angles[i], cand[i])
        if s != 0.0 and n >= c.stall_ticks and not _wrong_way(c, s, angles[i], start, mid) \
                and abs(s * (angles[i] - start)) < c.stall_move:
            return True
    return False


@_jit
def _stall(d, c, angles, cand, load):
    """A saturated motor must move along its current, unless a load holds it (a finger pressing harder than the
    device can push is a legitimate stall): it trips when its encoder moves against its current (a flipped sign),
    or stays still although the load at the measured pose needs far less current (a frozen encoder)."""
    for i in range(4):
        a, cur = angles[i], cand[i]
        s, n, start, mid = _window_end(d, c, i, a, cur)
        d.sat_sign[i] = s
        if s == 0.0:
            d.sat_n[i], d.sat_start[i] = 0, a
            continue
        d.sat_n[i], d.sat_start[i], d.sat_mid[i] = n, start, mid
        if n >= c.stall_ticks:
            moved = s * (a - start)
            wrong = _wrong_way(c, s, a, start, mid)
            frozen = False
            if not wrong and abs(moved) < c.stall_move:  # still: braking moves, a frozen one does not
                frozen = s * load[i] < c.load_fraction * abs(cur)  # only a load that needs that current explains it
            if wrong or frozen:
                d.trip_leg = i
                d.trip_value[0], d.trip_value[1], d.trip_value[2] = cur, n, moved
                d.trip_vec[0] = 1.0 if wrong else 0.0
                return True
            d.sat_n[i] = 0  # judge the next window from here
            d.sat_start[i] = a
            d.sat_mid[i] = a
    return False


@_jit
def _tracking(d, c, pose, target, ramping):
    off = False
    for i in range(4):
        if abs(pose[i] - target[i]) > c.track[i]:
            off = True
    if not ramping and off:
        d.track_n += 1
        if d.track_n >= c.track_ticks:
            m, k = -1.0, 0
            for i in range(4):
                r = abs(pose[i] - target[i]) / c.track[i]
                if r > m:
                    m, k = r, i
            d.trip_leg = k
            d.trip_value[0], d.trip_value[1] = abs(pose[k] - target[k]), d.track_n
            return True
    else:
        d.track_n = 0
    return False


@_jit
def _box(d, c, pose):
    inside = True
    for i in range(4):
        if not (c.lo[i] <= pose[i] <= c.hi[i]):
            inside = False
    if inside:
        d.in_box = 1
    elif d.in_box:
        for i in range(4):
            d.trip_vec[i] = pose[i]
        return True
    return False


@_jit
def check_rules(rec, crec, order, t, angles, pose, target, cand, backend_fault, assembled, ramping, load):
    """The rules in the order of ``order`` (rule codes); the first that fires latches its code in ``rule`` and is
    returned. 0: the candidate ``cand`` [A] may be written. ``load`` [A] is read only by the stall rule (compute it
    when :func:`stall_needs_load` says so)."""
    d, c = rec[0], crec[0]
    if d.rule != 0:
        return d.rule
    for j in range(order.shape[0]):
        code = order[j]
        if code == GAP:
            fired = _gap(d, c, t)
        elif code == NON_FINITE:
            fired = _non_finite(angles, pose, target, cand)
        elif code == ASSEMBLY:
            fired = not assembled
            if fired:
                for i in range(4):
                    d.trip_vec[i] = angles[i]
        elif code == SPEED:
            fired = _speed(d, c, angles)
        elif code == BACKEND:
            fired = backend_fault
        elif code == CURRENT:
            fired = _current(d, c, cand)
        elif code == STALL:
            fired = _stall(d, c, angles, cand, load)
        elif code == TRACKING:
            fired = _tracking(d, c, pose, target, ramping)
        elif code == BOX:
            fired = _box(d, c, pose)
        else:
            fired = False
        if fired:
            d.rule = code
            return code
    return 0
