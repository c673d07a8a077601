"""The compiled moved-object track (control._track_kernels behind control.fingers.KinematicTrack) against its Python
form before it was compiled (tests/tick_reference.PythonKinematicTrack), over random update streams: updates with and
without a twist, with and without the sender's stamps, jumps, late and early samples, the horizon running out."""

from __future__ import annotations

import copy

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_haptics._util.rotations import quat_from_rotvec
from origami_haptics.control.fingers import KinematicTrack
from tests.tick_reference import PythonKinematicTrack


def _pose(rng):
    return np.concatenate([rng.uniform(-0.05, 0.05, 3), quat_from_rotvec(rng.uniform(-2.0, 2.0, 3))])


def _same(a, b, what):
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=what)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), horizon=st.sampled_from([0.02, 0.25, 1.0]),
       twist_given=st.floats(0.0, 1.0), stamped=st.booleans())
def test_the_compiled_track_is_the_python_track(seed, horizon, twist_given, stamped):
    rng = np.random.default_rng(seed)
    start = _pose(rng)
    new, ref = KinematicTrack(start, 0.0, horizon=horizon), PythonKinematicTrack(start, 0.0, horizon=horizon)
    t = 0.0
    for _ in range(25):
        t += float(rng.choice([0.0, 1 / 1900, 1 / 90, 0.05, 0.4]))  # repeats, ticks, a stream, gaps past the horizon
        for s in rng.uniform(-0.01, 0.03, 3):  # samples before, at and after the update time
            a, ta = new.sample(t + s)
            b, tb = ref.sample(t + s)
            _same(a, b, "pose")
            _same(ta, tb, "twist")
            assert new.resting(t + s) == ref.resting(t + s)
            _same(new.sample(t + s, correction=False)[0], ref.sample(t + s, correction=False)[0], "plain pose")
        p = _pose(rng) if rng.random() < 0.3 else np.concatenate([ref.sample(t)[0][:3] + rng.normal(0, 1e-3, 3),
                                                                  ref.sample(t)[0][3:]])
        p[3:] /= np.linalg.norm(p[3:])
        _same(new.offset(p, t), ref.offset(p, t), "offset")
        v = rng.normal(0, 0.2, 6) if rng.random() < twist_given else None
        stamp = t + float(rng.normal(0, 1e-3)) if stamped else None
        jump = bool(rng.random() < 0.1)
        new.update(p, v, t, stamp, jump=jump)
        ref.update(p, v, t, stamp, jump=jump)
        assert new.updates == ref.updates
        assert abs(new.interval - ref.interval) <= 1e-15


def test_a_deep_copied_scene_track_stays_in_the_copied_store():
    # a scene keeps its tracks' rows in one store; the warm-up runs on a deep copy of the scene, whose tracks must
    # write the copy's store (which its per-tick call reads), never the live scene's
    store = np.zeros((2, KinematicTrack(np.array([0, 0, 0, 1.0, 0, 0, 0]), 0.0).state.size))
    tr = KinematicTrack(np.array([0, 0, 0, 1.0, 0, 0, 0]), 0.0, store=store, row=1)
    holder = {"store": store, "track": tr}
    twin = copy.deepcopy(holder)
    twin["track"].update(np.array([0.01, 0, 0, 1.0, 0, 0, 0]), None, 0.1, jump=True)
    assert twin["store"][1, 0] == 0.01 and store[1, 0] == 0.0
    assert tr.sample(0.1)[0][0] == 0.0
