"""The bridge on the simulated device: interpolation of kinematic objects (no force steps from a 60 Hz stream), the
heartbeat as a command lifetime, disconnects, direct wrench mode — driven tick by tick through BridgeCore with
the loop's clock given explicitly (no threads, no wall clock)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_haptics.bridge import schema
from origami_haptics.bridge.simulated import simulated_core

RATE = 1900.0
CID = 1


def msg(d):
    return schema.decode(json.dumps(d))


class Driver:
    """A core and an application talking to it on the loop's clock."""

    def __init__(self, model, heartbeat=0.25, **kw):
        self.core = simulated_core(model, **kw)
        self.rate = self.core.rate
        self.k = 0
        self.records = []
        self.send({"type": "hello", "version": 1, "heartbeat": heartbeat})

    @property
    def now(self):
        return self.k / self.rate

    def send(self, d, at=None):
        m = self.core.prepare(msg(d))
        self.core.apply(CID, m, self.now if at is None else at)

    def tick(self, n=1):
        for _ in range(n):
            self.k += 1
            snap = self.core.tick(self.now)
            self.records.append(snap)
        return snap

    def series(self, attr, i=None):
        out = np.array([getattr(s.record, attr) for s in self.records if s.record is not None])
        return out if i is None else out[:, i]


FINGER_UP = [0.0, 0.0, 0.05, 1.0, 0.0, 0.0, 0.0]  # fingertip centre 5 cm up, device frame = world frame


def box_scene(z0):
    return {"type": "scene", "objects": [
        {"id": "box", "type": "box", "motion": "kinematic", "centre": [0.0, 0.0, z0],
         "half_extents": [0.02, 0.015, 0.02], "stiffness": 500.0}]}


def box_pose(z):
    return [0.0, 0.0, z, 1.0, 0.0, 0.0, 0.0]


def run_rising_box(model, every, *, velocity=True, jitter=0.0, seed=0, seconds=0.16):
    """A box rising at 0.1 m/s into a fixed finger, its pose sent every ``every`` ticks (arriving ``jitter``
    seconds early or late at random); returns the rendered Fz per tick."""
    rng = np.random.default_rng(seed)
    d = Driver(model)
    z0, v = 0.012, 0.1
    d.send(box_scene(z0))
    d.send({"type": "fingers", "fingers": [FINGER_UP]})
    n = int(seconds * d.rate)
    pending = []
    for k in range(1, n + 1):
        t_app = k / d.rate
        if k % every == 0:
            arrival = t_app + (rng.uniform(-jitter, jitter) if jitter else 0.0)
            u = {"id": "box", "pose": box_pose(z0 + v * t_app)}
            if velocity:
                u["velocity"] = [0, 0, v, 0, 0, 0]
            pending.append((max(arrival, (k - 1) / d.rate), {"type": "pose", "t": t_app, "objects": [u]}))
        d.k = k
        for item in [p for p in pending if p[0] <= d.now]:
            d.send(item[1], at=item[0])
            pending.remove(item)
        d.k = k - 1
        d.tick()
    return d.series("wrench_desired", 2)


def max_step(f):
    return float(np.max(np.abs(np.diff(f))))


def test_a_60_hz_stream_never_steps_the_force_more_than_continuous_motion(model):
    every = int(round(RATE / 60))  # 32 ticks: 59.4 Hz
    cont = run_rising_box(model, 1)
    # independent check of the continuous case: a spring of 500 N/m pushed at 0.1 m/s rises 500 × 0.1 / 1900 N per
    # tick, and the box does reach the finger (top at 0.012 + 0.02 + 0.1 t passes the fingertip at 0.05 − 0.008)
    k_v_dt = 500.0 * 0.1 / RATE
    assert cont.max() > 1.0
    assert max_step(cont) == pytest.approx(k_v_dt, rel=1e-6)
    with_v = run_rising_box(model, every)
    assert max_step(with_v) <= max_step(cont) * (1 + 1e-9)
    np.testing.assert_allclose(with_v, cont, atol=1e-9)  # exact stamps and velocities: the continuous force
    no_v = run_rising_box(model, every, velocity=False)  # velocities estimated from successive poses
    assert max_step(no_v) <= max_step(cont) * 1.01
    jittered = run_rising_box(model, every, jitter=0.002)  # ±2 ms arrival jitter
    assert max_step(jittered) <= max_step(cont) * 1.5


def test_without_interpolation_the_same_stream_would_step_the_force(model):
    # the test above can fail: moving the object only when an update comes steps the force by k v / 60 Hz
    from origami_haptics.bridge.scene import build_scene
    from origami_haptics.sim import simulated_pipeline

    built = build_scene(msg(box_scene(0.012)))
    p = simulated_pipeline(model, built.world)
    f = []
    for k in range(1, int(0.16 * RATE)):
        if k % 32 == 0:  # the world's own move, bypassing the pipeline's KinematicTrack
            p.world.move_object(0, np.array([0.0, 0.0, 0.012 + 0.1 * k / RATE]))
        f.append(p.step(np.array([FINGER_UP])).wrench_desired[2])
    assert max_step(np.array(f)) > 20 * 500.0 * 0.1 / RATE


def press_plane(model, heartbeat):
    """A finger pressing 2 mm into the ground (1 N at 500 N/m), held with heartbeats for 0.7 s."""
    d = Driver(model, heartbeat=heartbeat)
    d.send({"type": "scene", "objects": [{"id": "ground", "type": "plane", "stiffness": 500.0}]})
    d.send({"type": "fingers", "fingers": [[0.0, 0.0, 0.012, 1, 0, 0, 0]]})
    d.tick(10)
    d.send({"type": "fingers", "fingers": [[0.0, 0.0, 0.006, 1, 0, 0, 0]]})
    for _ in range(70):
        d.tick(19)
        d.send({"type": "heartbeat"})
    return d


def fade_checks(d, t_last, lifetime):
    """After the last message at t_last, the force is on for ``lifetime`` (the heartbeat, or 0 for a disconnect),
    fades without a step, and the current is zero within lifetime + hold + fade (+ 2 ticks)."""
    p = d.core.pipeline
    hold, fade = p.hold, p.fade
    start = len(d.records)
    d.tick(int((lifetime + hold + fade + 0.05) * d.rate))
    recs = d.records[start - 1:]
    t = np.array([s.t for s in recs])
    fz = np.array([s.record.wrench_command[2] for s in recs])
    cur = np.array([s.record.currents for s in recs])
    on = fz[0]
    assert on == pytest.approx(1.0, rel=0.01)  # 2 mm at 500 N/m before the lapse
    assert np.all(fz[t < t_last + lifetime] == pytest.approx(on))
    # the fade is a ramp: no step larger than the full force over the fade time, per tick
    assert max_step(fz) <= on / (fade * d.rate) * 1.01
    done = t > t_last + lifetime + hold + fade + 2.0 / d.rate
    assert np.all(fz[done] == 0.0) and np.all(cur[done] == 0.0)
    assert recs[-1].state == "idle"


def test_a_lapsed_heartbeat_fades_the_force_to_zero_current(model):
    d = press_plane(model, heartbeat=0.1)
    fade_checks(d, d.now, 0.1)


def test_a_disconnect_fades_at_once_whatever_the_heartbeat(model):
    d = press_plane(model, heartbeat=2.0)
    d.core.apply(CID, None, d.now)
    fade_checks(d, d.now, 0.0)
    # a new application starts from an empty world (tests/test_bridge_sessions.py), and gets the device back
    # with its own scene (soft start from zero, no jump)
    d.send({"type": "hello", "version": 1, "heartbeat": 2.0})
    d.send({"type": "scene", "objects": [{"id": "ground", "type": "plane", "stiffness": 500.0}]})
    d.send({"type": "fingers", "fingers": [[0.0, 0.0, 0.012, 1, 0, 0, 0]]})
    d.tick(10)
    d.send({"type": "fingers", "fingers": [[0.0, 0.0, 0.006, 1, 0, 0, 0]]})
    d.tick(1000)
    assert d.records[-1].state == "running" and d.records[-1].record.wrench_command[2] > 0.5


def test_messages_refresh_the_heartbeat_and_silence_does_not(model):
    d = press_plane(model, heartbeat=0.1)
    for _ in range(30):  # 0.3 s of pose-less heartbeats: three lifetimes, always refreshed
        d.tick(19)
        d.send({"type": "heartbeat"})
    assert all(s.state == "running" for s in d.records[-500:])


def test_direct_wrench_mode_applies_the_wrench_for_one_lifetime(model):
    d = Driver(model, heartbeat=0.05)
    with pytest.raises(schema.BridgeProtocolError, match="direct mode"):
        d.core.prepare(msg({"type": "wrench", "wrench": [0, 0, 0.5, 0]}))
    d.send({"type": "mode", "mode": "wrench"})
    for _ in range(40):
        d.send({"type": "wrench", "wrench": [0.0, 0.2, 0.5, 0.0]})
        d.tick(19)
    s = d.records[-1]
    assert s.mode == "wrench" and s.state == "running"
    np.testing.assert_allclose(s.record.wrench_command, [0.0, 0.2, 0.5, 0.0], atol=1e-12)
    d.tick(int(0.3 * d.rate))  # no more wrenches: it fades, then zero current
    assert d.records[-1].record.wrench_command[2] == 0.0 and not np.any(d.records[-1].record.currents)


def test_a_disconnect_in_wrench_mode_fades_at_once_without_a_step(model):
    d = Driver(model, heartbeat=2.0)
    d.send({"type": "mode", "mode": "wrench"})
    for _ in range(40):
        d.send({"type": "wrench", "wrench": [0.0, 0.0, 0.5, 0.0]})
        d.tick(19)
    start = len(d.records)
    d.core.apply(CID, None, d.now)  # long before the 2 s lifetime runs out
    d.tick(int(0.3 * d.rate))
    fz = np.array([s.record.wrench_command[2] for s in d.records[start - 1:]])
    fade = d.core.pipeline.fade if d.core.pipeline is not None else 0.1
    assert fz[0] == pytest.approx(0.5)
    assert max_step(fz) <= 0.5 / (fade * d.rate) * 1.01
    assert fz[-1] == 0.0 and d.records[-1].state == "idle" and not np.any(d.records[-1].record.currents)


def test_pose_updates_for_unknown_or_static_objects_are_refused(model):
    d = Driver(model)
    d.send({"type": "scene", "objects": [{"id": "ground", "type": "plane"},
                                         {"id": "box", "type": "box", "centre": [0, 0, 0.02], "half_extents": [0.01] * 3}]})
    for oid, what in (("nope", "unknown object"), ("box", "not kinematic")):
        with pytest.raises(schema.BridgeProtocolError, match=what):
            d.core.prepare(msg({"type": "pose", "objects": [{"id": oid, "pose": box_pose(0.02)}]}))


def test_world_from_tracker_frame_places_the_fingers(model):
    d = Driver(model)
    d.send({"type": "scene", "objects": [{"id": "ground", "type": "plane"}]})
    # the tracker sits 10 cm along world x, turned 90° about z
    d.send({"type": "frame", "rotation": [[0, -1, 0], [1, 0, 0], [0, 0, 1]], "translation": [0.1, 0, 0]})
    d.send({"type": "fingers", "fingers": [[0.01, 0.0, 0.02, 1, 0, 0, 0]]})
    s = d.tick()
    np.testing.assert_allclose(s.fingers[0, :3], [0.1, 0.01, 0.02], atol=1e-12)
    np.testing.assert_allclose(s.fingers[0, 3:], [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-12)
    with pytest.raises(schema.BridgeProtocolError, match="orthonormal"):
        d.core.prepare(msg({"type": "frame", "rotation": [[2, 0, 0], [0, 1, 0], [0, 0, 1]]}))


def test_dynamic_bodies_come_back_in_the_state(model):
    d = Driver(model)
    d.send({"type": "scene", "objects": [
        {"id": "ground", "type": "plane"},
        {"id": "cube", "type": "box", "motion": "dynamic", "mass": 0.05, "centre": [0.1, 0, 0.05],
         "half_extents": [0.01, 0.01, 0.01]}]})
    d.send({"type": "fingers", "fingers": [FINGER_UP]})
    s = d.tick(int(0.2 * d.rate))
    m = d.core.state_message(s, 1, {})
    (body,) = m["bodies"]
    assert body["id"] == "cube" and body["pose"][2] < 0.05 - 0.5 * 9.81 * 0.05 ** 2  # it has fallen
    json.dumps(m, allow_nan=False)  # and the whole state is valid JSON


def test_state_and_welcome_messages_follow_the_schema_file(model):
    jsonschema = pytest.importorskip("jsonschema")
    from pathlib import Path

    from origami_haptics.bridge.netproc import NetServer, _Conn
    from origami_haptics.bridge.server import BridgeServer

    doc = json.loads((Path(__file__).resolve().parent.parent / "docs" / "bridge-schema.json").read_text())
    out = {**doc, "oneOf": [{"$ref": "#/$defs/device_to_app"}]}
    d = press_plane(model, heartbeat=0.25)
    state = json.loads(schema.encode(d.core.state_message(d.records[-1], 7, {"malformed": 1})))
    jsonschema.validate(state, out)
    assert state["device"]["state"] == "running" and state["contact"] == [1]
    srv = NetServer(BridgeServer(d.core).net_config())
    c = _Conn(1, hello=schema.Hello(1))
    jsonschema.validate(json.loads(schema.encode(srv._welcome(c, True))), out)
    jsonschema.validate(schema.error_message("malformed", "x", 1), out)
    from origami_haptics.bridge.snapshot import ack_message

    jsonschema.validate(ack_message((1, 3, 1, 1, 0.5), 2.0), out)
    jsonschema.validate(ack_message((1, None, 1, 1, 0.5), 2.0), out)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({**state, "device": {"state": "exploded"}}, out)


finite = st.floats(-0.05, 0.05)
app_messages = st.one_of(
    st.builds(lambda x, y, z: {"type": "fingers", "fingers": [[x, y, z + 0.03, 1, 0, 0, 0]]}, finite, finite, finite),
    st.builds(lambda z, v: {"type": "pose", "objects": [{"id": "box", "pose": box_pose(z),
                                                        "velocity": [0, 0, v, 0, 0, 0]}]}, finite, st.floats(-1, 1)),
    st.just({"type": "heartbeat"}),
    st.just({"type": "mode", "mode": "wrench"}),
    st.just({"type": "mode", "mode": "render"}),
    st.builds(lambda f: {"type": "wrench", "wrench": [0, 0, f, 0]}, st.floats(-5, 5)),
    st.builds(lambda a: {"type": "frame", "rotation": [[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]],
                         "translation": [0, 0, 0]}, st.floats(-3, 3)),
)


@settings(max_examples=12)
@given(st.lists(st.tuples(app_messages, st.integers(1, 400)), min_size=1, max_size=12))
def test_whatever_the_application_sends_a_disconnect_ends_at_zero_current(model, session):
    d = Driver(model, heartbeat=0.5)
    d.send(box_scene(0.0))
    for m, ticks in session:
        try:
            d.send(m)
        except schema.BridgeProtocolError:
            pass  # refused (e.g. a wrench outside direct mode): no effect
        d.tick(ticks)
        rec = d.records[-1].record
        assert np.all(np.isfinite(rec.currents))
        assert np.all(np.abs(rec.currents) <= model.amplifier.current_limit + 1e-12)
    d.core.apply(CID, None, d.now)
    d.tick(int(0.25 * d.rate))
    last = d.records[-1]
    assert last.state in ("idle", "fault") and not np.any(last.record.currents)


def test_every_fingers_world_wrench_and_torsional_slip_are_in_the_state(model):
    jsonschema = pytest.importorskip("jsonschema")
    from pathlib import Path

    # two fingers on one box (k = 500 N/m): finger 0 pressing 1 mm on its top, finger 1 pressing 2 mm on its +x
    # face, with a frame that turns the tracker 90° about z (the wrenches come back in the world frame)
    d = Driver(model, n_fingers=2)
    d.send({"type": "scene", "objects": [{"id": "box", "type": "box", "centre": [0.0, 0.0, 0.0],
                                          "half_extents": [0.02, 0.02, 0.02], "stiffness": 500.0}]})
    d.send({"type": "frame", "rotation": [[0, -1, 0], [1, 0, 0], [0, 0, 1]], "translation": [0, 0, 0]})
    r = 0.008
    # in the tracker frame: world (x, y, z) = (−y_t, x_t, z_t)
    start = [[0.0, 0.0, 0.02 + r + 0.005, 1, 0, 0, 0], [0.0, -(0.02 + r + 0.005), 0.0, 1, 0, 0, 0]]
    d.send({"type": "fingers", "fingers": start})
    d.tick(5)
    end = [[0.0, 0.0, 0.02 + r - 0.001, 1, 0, 0, 0], [0.0, -(0.02 + r - 0.002), 0.0, 1, 0, 0, 0]]
    for k in range(1, 41):  # in slowly (a proxy follows a finger that comes from outside)
        d.send({"type": "fingers", "fingers": [list(np.array(a) + (np.array(b) - np.array(a)) * k / 40)
                                               for a, b in zip(start, end)]})
        d.tick(2)
    d.tick(10)
    m = json.loads(schema.encode(d.core.state_message(d.records[-1], 1, {})))
    np.testing.assert_allclose(m["finger_wrench"][0], [0, 0, 500.0 * 0.001, 0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(m["finger_wrench"][1], [500.0 * 0.002, 0, 0, 0, 0, 0], atol=1e-9)
    assert m["contact"] == [1, 1] and m["torsion_slip"] == [False, False]
    # finger 0 wears the device: its wrench is the rendered one (identity fingertip frames: world z = device z)
    assert m["wrench_desired"][2] == pytest.approx(m["finger_wrench"][0][2], rel=1e-9)
    doc = json.loads((Path(__file__).resolve().parent.parent / "docs" / "bridge-schema.json").read_text())
    out = {**doc, "oneOf": [{"$ref": "#/$defs/device_to_app"}]}
    jsonschema.validate(m, out)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({**m, "finger_wrench": [[0.0] * 4]}, out)
    # a finger that is not yet in the world has no wrench row: null, not zeros
    d2 = Driver(model, n_fingers=2)
    d2.send({"type": "scene", "objects": [{"id": "ground", "type": "plane"}]})
    d2.send({"type": "fingers", "fingers": [FINGER_UP, None]})
    d2.tick(3)
    m2 = d2.core.state_message(d2.records[-1], 1, {})
    assert m2["finger_wrench"][0] == [0.0] * 6 and m2["finger_wrench"][1:] in ([], [None])


def test_a_kinematic_box_moved_under_a_sticking_finger_drags_it(model):
    # a finger pressing 1 mm into the top of a kinematic box (k = 500 N/m, high friction: it sticks), held still;
    # the application slides the box 0.5 mm along +x under it, with its velocity, at 90 Hz
    d = Driver(model)
    k, top, dx = 500.0, 0.0, 0.0005
    d.send({"type": "scene", "objects": [{"id": "box", "type": "box", "motion": "kinematic",
                                          "centre": [0.0, 0.0, top - 0.02], "half_extents": [0.04, 0.04, 0.02],
                                          "stiffness": k, "static_friction": 2.0, "dynamic_friction": 1.8}]})
    r = 0.008
    for z in np.linspace(top + r + 0.004, top + r - 0.001, 40):  # down from above, straight (no shear)
        d.send({"type": "fingers", "fingers": [[0.0, 0.0, float(z), 1, 0, 0, 0]]})
        d.tick(2)
    d.tick(20)
    before = d.core.state_message(d.records[-1], 1, {})
    assert before["contact"] == [1] and abs(before["finger_wrench"][0][0]) < 1e-9
    v, frames = 0.01, 5  # 10 mm/s for 5 frames of 1/90 s: 0.56 mm ... stop at dx
    x = 0.0
    for _ in range(frames):
        x = min(dx, x + v / 90.0)
        d.send({"type": "pose", "objects": [{"id": "box", "pose": [x, 0.0, top - 0.02, 1, 0, 0, 0],
                                             "velocity": [v if x < dx else 0.0, 0, 0, 0, 0, 0]}]})
        d.tick(int(round(d.rate / 90.0)))
    d.tick(int(0.1 * d.rate))  # the box at rest at dx (the interpolation's correction done)
    after = d.core.state_message(d.records[-1], 1, {})
    fx, fy, fz = after["finger_wrench"][0][:3]
    # the proxy rode with the surface: the finger is pulled along +x by the spring k · dx, inside the friction cone
    assert after["contact"] == [1]  # still sticking
    assert after["proxy"][0][0] == pytest.approx(dx, rel=0.02)
    assert fx == pytest.approx(k * dx, rel=0.02) and abs(fy) < 1e-9
    assert fz == pytest.approx(k * 0.001, rel=0.02)
