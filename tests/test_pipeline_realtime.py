"""The hot path of the pipeline keeps nothing per tick (tracemalloc over 1,000 ticks), and the real-time settings
report what they got."""

import tracemalloc

import numpy as np


def test_no_memory_kept_per_tick_in_the_hot_path(model):
    from origami_haptics.haptics.rendering import Box, Material, Scene
    from origami_haptics.sim import simulated_pipeline

    scene = Scene((Box((0.0, 0.0, -0.02), (0.06, 0.06, 0.02), material=Material(stiffness=500.0)),))
    pipe = simulated_pipeline(model, scene)
    finger = np.array([[0.0, 0.0, 0.0085, 1.0, 0.0, 0.0, 0.0]])
    for _ in range(200):  # warm up: first calls, caches
        pipe.step(finger, record=False)
    tracemalloc.start()
    try:
        base, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        for k in range(1000):
            finger[0, 2] = 0.0085 - 1e-6 * (k % 100)
            pipe.step(finger, record=False)
        now, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert pipe.fault is None
    # nothing is kept per tick (the simulated backend's call log is a preallocated ring; it used to grow 228 B a
    # tick) and no tick needs more than a few small temporaries
    assert now - base < 4096, (now - base)
    assert peak - base < 16384, (peak - base)


def test_realtime_reports_what_it_got():
    import os

    from origami_haptics.device.loop import realtime

    aff = os.sched_getaffinity(0)
    try:
        rep = realtime(priority=None, cpu=-1, lock_memory=False)
        assert rep.cpu == max(aff) and os.sched_getaffinity(0) == {max(aff)} and not rep.fifo
    finally:
        os.sched_setaffinity(0, aff)
    import pytest

    with pytest.raises(ValueError, match="priority"):
        realtime(priority=0)
