"""Warm start of the real-time core (issue 22): after the pipeline's warm-up (run at ``open``, before the watchdog is
armed and before enable), no tick compiles or loads a kernel and no tick keeps memory, for every kind of world.

Regression: ``ohd run --backend sim --realtime --scene examples/scene.toml`` stopped on its second tick with "5.6 ms
since the last write": the first tick loaded the command and PID kernels from the disk cache and the first contact
the rendering's. Nothing here reads the wall clock: what is checked is the numba dispatchers' signatures (a kernel
compiled or loaded inside a tick adds one) and tracemalloc's count of memory kept.
"""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest

import origami_haptics as oh
from origami_haptics._util.jit import dispatchers, signature_counts
from origami_haptics.haptics.bodies import RigidBody, World, load_world
from origami_haptics.haptics.rendering import Box, Mesh, Plane, Scene, Sphere
from origami_haptics.sim import simulated_pipeline

R = 0.008  # the pipeline's default fingertip radius [m]


def _tetra_mesh(centre: tuple, size: float) -> Mesh:
    c = np.asarray(centre, dtype=float)
    v = c + size * np.array([[0.0, 0.0, 1.0], [1.0, 0.0, -0.5], [-0.5, 0.87, -0.5], [-0.5, -0.87, -0.5]])
    f = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    return Mesh(v, f)


# a new world (a World holds its fingers: one per pipeline), the point to press (the finger comes down on it from
# above), objects to move each tick
WORLDS = {
    "plane": (lambda: Scene((Plane(),)), (0.0, 0.0, 0.0), ()),
    "box": (lambda: Scene((Box((0.0, 0.0, 0.01), (0.02, 0.02, 0.01)),)), (0.0, 0.0, 0.02), ()),
    "sphere": (lambda: Scene((Sphere((0.0, 0.0, 0.0), 0.02),)), (0.0, 0.0, 0.02), ()),
    "mesh": (lambda: Scene((_tetra_mesh((0.0, 0.0, 0.0), 0.03),)), (0.0, 0.0, 0.03), ()),
    "dynamic": (lambda: World([Plane()], [RigidBody(Box((0.0, 0.0, 0.01), (0.015, 0.015, 0.01)), mass=0.05)]),
                (0.0, 0.0, 0.02), ()),
    "moving": (lambda: Scene((Plane(), Box((0.0, 0.0, 0.03), (0.02, 0.02, 0.01)), Sphere((0.1, 0.0, 0.02), 0.01))),
               (0.0, 0.0, 0.04), (1, 2)),
    "scene file": (lambda: load_world("examples/scene.toml"), (0.0, 0.0, 0.0), ()),
}


def _fingers(k: int, top: tuple, n_fingers: int) -> np.ndarray:
    """Finger 0 comes down onto ``top`` from 3 mm above, presses 1 mm in, shears and twists; the others wander
    far above (and are unseen for the first ticks)."""
    depth = min(k, 500) / 500 * 0.004  # 3 mm above → 1 mm in over the first 500 ticks
    shear = 0.001 * math.sin(2 * math.pi * k / 700)
    ang = 0.1 * math.sin(2 * math.pi * k / 900)
    f = np.full((n_fingers, 7), np.nan)
    f[0] = [top[0] + shear, top[1], top[2] + R + 0.003 - depth, math.cos(ang / 2), 0.0, 0.0, math.sin(ang / 2)]
    if k > 50:
        f[1:] = [0.5, 0.5, 0.5 + 1e-4 * k, 1.0, 0.0, 0.0, 0.0]
    return f


def _ticks(pipe: object, top: tuple, moving: tuple, n: int, start: int, n_fingers: int) -> None:
    for k in range(start, start + n):
        for i in moving:
            c = np.array(pipe.world.grounded[i].centre, dtype=float)
            pipe.set_object_pose(i, np.array([c[0] + 1e-3 * math.sin(k / 300), c[1], c[2], 1.0, 0.0, 0.0, 0.0]),
                                 np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.05]))
        pipe.step(_fingers(k, top, n_fingers), record=False)
        if k % 97 == 0:
            pipe.snapshot()  # what a live view or a bridge takes between ticks


@pytest.mark.parametrize("name", list(WORLDS))
def test_no_tick_compiles_or_loads_a_kernel_after_warm_up(name: str) -> None:
    make, top, moving = WORLDS[name]
    pipe = simulated_pipeline(oh.default_model(), make())
    try:
        before, n_kernels = signature_counts(), len(dispatchers())
        _ticks(pipe, top, moving, 2000, 0, 3)
        assert pipe.fault is None, pipe.fault
        after = signature_counts()
        added = {k: after[k] - before.get(k, 0) for k in after if after[k] != before.get(k, 0)}
        assert not added and len(dispatchers()) == n_kernels, f"kernels compiled or loaded inside ticks: {added}"
        # the finger really touched something: the warm-up covered the contact paths, not only free space
        assert pipe.render_seconds > 0
    finally:
        pipe.close()


@pytest.mark.parametrize("name", ["box", "dynamic", "moving", "mesh"])
def test_ticks_keep_no_memory_after_warm_up(name: str) -> None:
    make, top, moving = WORLDS[name]
    pipe = simulated_pipeline(oh.default_model(), make())
    try:
        _ticks(pipe, top, moving, 600, 0, 2)  # the fingers are seen, in contact, their arrays grown
        tracemalloc.start()
        try:
            # both pictures taken while tracing: state the ticks replace like for like (a moved object's track)
            # is then counted in both, and only what grows with the number of ticks remains
            _ticks(pipe, top, moving, 300, 600, 2)
            first = tracemalloc.take_snapshot()
            _ticks(pipe, top, moving, 2000, 900, 2)
            second = tracemalloc.take_snapshot()
        finally:
            tracemalloc.stop()
        kept = [s for s in second.compare_to(first, "lineno") if s.size_diff > 0]
        grown = sum(s.size_diff for s in kept)
        # anything kept per tick is an object of ≥ 16 B: 2000 ticks would keep ≥ 32 kB. What remains is noise
        # independent of the tick count (small objects alive at the moment of the picture, interpreter caches)
        assert grown < 8192, "memory kept by the ticks:\n" + "\n".join(str(s) for s in kept[:10])
    finally:
        pipe.close()


def test_warm_up_leaves_the_pipeline_state_untouched() -> None:
    """The warm-up runs the command path on the pipeline's own arrays: it must put every one back."""
    m = oh.default_model()
    a = simulated_pipeline(m, WORLDS["box"][0]())
    try:
        pid0, tgt0, gain0 = a.pid.state_copy(), a._target.copy(), a.gain
        a._warm_tick()
        np.testing.assert_array_equal(a.pid.state_copy(), pid0)
        np.testing.assert_array_equal(a._target, tgt0)
        assert a.gain == gain0 and a.fault is None and a.supervisor.reason is None
    finally:
        a.close()


def test_a_world_rendered_by_another_pipeline_is_refused_up_front() -> None:
    """Regression: a second pipeline on the same World crashed with an IndexError at its finger's first sight."""
    from origami_haptics.errors import InputError

    w = WORLDS["box"][0]()
    world = World(w.objects)
    a = simulated_pipeline(oh.default_model(), world)
    try:
        a.step(_fingers(0, (0.0, 0.0, 0.02), 1), record=False)  # its finger is now in the world
        with pytest.raises(InputError, match="World of its own"):
            simulated_pipeline(oh.default_model(), world)
    finally:
        a.close()


def test_a_finger_that_starts_inside_is_tested_without_making_a_contact_each_tick(monkeypatch) -> None:
    """Regression: a finger first seen inside an object made (and had refused) a new fingertip contact on every
    tick it stayed there (~170 µs a tick: the loop ran at a fraction of its rate while a tracked finger rested
    in the table). Now only the clearance is tested; the contact is made once, when the finger comes out."""
    made = []
    real = World.add_finger
    monkeypatch.setattr(World, "add_finger", lambda self, *a, **k: made.append(1) or real(self, *a, **k))
    pipe = simulated_pipeline(oh.default_model(), Scene((Plane(),)))
    made.clear()  # (the warm-up's fingers, on its copy of the world)
    try:
        inside = np.array([[0.0, 0.0, R - 0.001, 1.0, 0.0, 0.0, 0.0]])
        for _ in range(50):
            pipe.step(inside, record=False)
        assert made == [] and not pipe.snapshot().contact.any()
        pipe.step(np.array([[0.0, 0.0, R + 0.002, 1.0, 0.0, 0.0, 0.0]]), record=False)  # out: now it is added
        assert made == [1]
        for _ in range(50):  # and pressed in again from outside: it touches
            pipe.step(inside, record=False)
        assert made == [1] and pipe.snapshot().contact[0] != 0
    finally:
        pipe.close()
