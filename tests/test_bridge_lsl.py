"""Lab Streaming Layer outlets (the optional [lab] extra): a local inlet receives what the bridge pushed."""

from __future__ import annotations

import numpy as np
import pytest

pylsl = pytest.importorskip("pylsl", reason="the [lab] extra (pylsl with its liblsl) is not installed")


def test_outlets_carry_fingers_wrench_device_and_events(model):
    from origami_haptics.bridge.core import Snapshot
    from origami_haptics.bridge.lsl import LabStreams
    from origami_haptics.control.haptic import TickRecord

    streams = LabStreams(n_fingers=1, source_id="ohd-test-lsl")
    rec = TickRecord(t=0.0, finger=np.zeros((1, 3)), proxy=np.zeros((1, 3)), wrench_desired=np.array([0, 0, 1.0, 0]),
                     wrench_command=np.array([0.1, 0.2, 1.0, 0.003]), pose_target=np.zeros(4),
                     pose_measured=np.array([0.0, 0.0, -0.0235, 0.1]), wrench_achieved=np.array([0, 0, 0.9, 0]),
                     currents=np.array([0.01, -0.02, 0.03, 0.0]), contact=np.array([1]), bodies=np.zeros((0, 7)),
                     fault=None)
    snap = Snapshot(1, 0.0, rec, np.array([[0.01, 0.02, 0.03, 1, 0, 0, 0]]), "running", "render", 1.0, (), (), {})
    found = {s.name(): s for s in pylsl.resolve_byprop("source_id", "ohd-test-lsl-ohd_wrench", timeout=10.0)}
    assert "ohd_wrench" in found, "the outlet is not visible to a local resolver"
    inlet = pylsl.StreamInlet(found["ohd_wrench"])
    inlet.open_stream(timeout=10.0)
    ev = pylsl.StreamInlet(pylsl.resolve_byprop("source_id", "ohd-test-lsl-ohd_events", timeout=10.0)[0])
    ev.open_stream(timeout=10.0)
    sample = None
    for _ in range(200):  # an inlet sees samples pushed after it connected: push until one arrives
        streams.push(snap)
        sample, _ = inlet.pull_sample(timeout=0.05)
        if sample is not None:
            break
    assert sample is not None
    np.testing.assert_allclose(sample, [0.1, 0.2, 1.0, 0.003, 0, 0, 0.9, 0], rtol=1e-6, atol=1e-7)
    streams.push(Snapshot(2, 0.0, rec, snap.fingers, "idle", "render", 0.0, (), (), {}))
    events = []
    for _ in range(50):
        e, _ = ev.pull_sample(timeout=0.1)
        if e is not None:
            events.append(e[0])
        if "idle" in events:
            break
    assert "idle" in events
    streams.push(Snapshot(3, 0.0, rec, snap.fingers, "idle", "render", 0.0, (), (), {}))
    s2, _ = inlet.pull_sample(timeout=2.0)
    while s2 is not None and s2[2] != 0.0:  # drain to the idle samples: a stopped device streams zero wrench
        s2, _ = inlet.pull_sample(timeout=2.0)
    assert s2 is not None and s2[:4] == [0.0, 0.0, 0.0, 0.0]
