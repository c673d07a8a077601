"""Sessions with a lifetime (app B feels nothing of app A), teleports that break contact, the scene acknowledgement,
and the bad inputs of issue 23 item 3 that the core and the schema answer — tick by tick through BridgeCore, on the
loop's clock (no threads, no wall clock)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from origami_haptics.bridge import schema
from origami_haptics.control.fingers import TELEPORT_DISTANCE
from origami_haptics.errors import BridgeProtocolError

from tests.test_bridge import CID, Driver, msg

A, B = 1, 2
PRESS = [0.0, 0.0, 0.006, 1, 0, 0, 0]  # fingertip centre 6 mm up: 2 mm into the ground (r = 8 mm)


def _send(d, cid, m):
    d.core.apply(cid, d.core.prepare(msg(m)), d.now)


def _hold(d, cid, n):
    """n ticks with a heartbeat every 10 ms (the application stays alive)."""
    for _ in range(n // 19):
        d.tick(19)
        _send(d, cid, {"type": "heartbeat"})
    d.tick(n % 19 or 1)


def _force(snap):
    """The force the device applies (the state message's ``wrench``: zero when idle or stopped)."""
    if snap.record is None or snap.state in ("idle", "fault"):
        return 0.0
    return float(np.linalg.norm(snap.record.wrench_command[:3]))


def test_app_b_feels_nothing_of_app_a(model):
    d = Driver(model)  # app A (client 1) said hello
    _send(d, A, {"type": "scene", "objects": [{"id": "ground", "type": "plane", "stiffness": 500.0}]})
    _send(d, A, {"type": "fingers", "fingers": [[0.0, 0.0, 0.012, 1, 0, 0, 0]]})
    d.tick(10)
    _send(d, A, {"type": "fingers", "fingers": [PRESS]})
    _hold(d, A, 1500)
    assert _force(d.records[-1]) > 0.5  # A feels its press
    session_a = d.records[-1].session
    # A sends a last scene, which the builder prepares while A says bye: it is applied after A has left
    late = d.core.prepare(msg({"type": "scene", "objects": [{"id": "g2", "type": "plane", "stiffness": 900.0}]}))
    d.core.apply(A, None, d.now)  # bye
    d.core.apply(A, late, d.now)
    d.tick(400)
    _send(d, B, {"type": "hello", "version": 1})
    for _ in range(100):  # B: hello and heartbeats only, for 1 s
        d.tick(19)
        _send(d, B, {"type": "heartbeat"})
    b = d.records[-1900:]
    assert all(s.session == session_a + 1 for s in b)
    assert all(_force(s) == 0.0 and s.record is None for s in b)  # no scene, no pipeline: zero current
    assert all(np.isnan(s.fingers).all() for s in b)  # nor A's fingers
    assert d.core.built is None
    # B's own scene renders B's own press
    _send(d, B, {"type": "scene", "objects": [{"id": "ground", "type": "plane", "stiffness": 500.0}]})
    _send(d, B, {"type": "fingers", "fingers": [[0.0, 0.0, 0.012, 1, 0, 0, 0]]})
    d.tick(10)
    _send(d, B, {"type": "fingers", "fingers": [PRESS]})
    _hold(d, B, 1500)
    assert _force(d.records[-1]) > 0.5


def test_a_heartbeat_lapse_ends_the_fingers_and_the_state_names_the_session(model):
    d = Driver(model, heartbeat=0.05)
    _send(d, CID, {"type": "scene", "objects": [{"id": "ground", "type": "plane", "stiffness": 500.0}]})
    _send(d, CID, {"type": "fingers", "fingers": [[0.0, 0.0, 0.012, 1, 0, 0, 0]]})
    d.tick(10)
    _send(d, CID, {"type": "fingers", "fingers": [PRESS]})
    d.tick(int(0.04 * d.rate))
    d.tick(int(0.5 * d.rate))  # lapsed and faded
    _send(d, CID, {"type": "heartbeat"})  # back, without fingers: nothing is pressed
    d.tick(400)
    assert _force(d.records[-1]) == 0.0 and np.isnan(d.records[-1].fingers).all()
    state = d.core.state_message(d.records[-1], 1, {})
    assert state["session"] == d.records[-1].session == 1


def _touched_box(model):
    """A kinematic box whose top (z = 0.03) the finger presses 2 mm into."""
    d = Driver(model)
    d.send({"type": "scene", "objects": [{"id": "box", "type": "box", "motion": "kinematic", "centre": [0, 0, 0.02],
                                          "half_extents": [0.02, 0.02, 0.01], "stiffness": 500.0}]})
    d.send({"type": "fingers", "fingers": [[0.0, 0.0, 0.045, 1, 0, 0, 0]]})
    d.tick(10)
    d.send({"type": "fingers", "fingers": [[0.0, 0.0, 0.036, 1, 0, 0, 0]]})
    _hold(d, CID, 1200)
    rec = d.records[-1].record
    assert rec.contact[0] != 0 and rec.wrench_desired[2] == pytest.approx(500.0 * 0.002, rel=0.05)
    return d


def _inside_box(p, centre, half=(0.02, 0.02, 0.01), r=0.008):
    """Whether a sphere of radius r at p overlaps the box (independent of the renderer: clamp to the box)."""
    q = np.clip(np.asarray(p) - centre, -np.array(half), np.array(half)) + centre
    return np.linalg.norm(np.asarray(p) - q) < r


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(direction=st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1),
       distance=st.floats(0.0, 0.5), marked=st.booleans(), turn=st.floats(-math.pi, math.pi))
def test_a_teleported_box_releases_the_finger_within_one_tick(model, direction, distance, marked, turn):
    d = _touched_box(model)
    u = np.asarray(direction) / np.linalg.norm(direction)
    if not marked:
        distance = max(distance, 1.01 * TELEPORT_DISTANCE)  # unmarked: a jump beyond the documented bound
    centre = np.array([0.0, 0.0, 0.02]) + distance * u
    q = [math.cos(turn / 2), 0.0, 0.0, math.sin(turn / 2)]
    update = {"id": "box", "pose": [*centre, *q]}
    if marked:
        update["teleport"] = True
    d.send({"type": "pose", "objects": [update]})
    d.tick(1)
    finger = np.array([0.0, 0.0, 0.036])
    yaw_half = np.abs([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]]) @ [0.02, 0.02]
    if not _inside_box(finger, centre, (*yaw_half, 0.01)):
        # the finger is in free air after the jump: no force from the first tick on, and none follows the box
        for k in range(200):
            assert np.linalg.norm(d.records[-1].record.wrench_desired[:3]) == 0.0
            d.tick(1)
            if k % 19 == 0:
                d.send({"type": "heartbeat"})
    else:
        # the box jumped onto the finger: no contact is carried, and none starts until the finger has come out
        for k in range(200):
            assert np.linalg.norm(d.records[-1].record.wrench_desired[:3]) == 0.0
            d.tick(1)
            if k % 19 == 0:
                d.send({"type": "heartbeat"})


def test_a_small_move_carries_the_contact_and_a_teleport_back_renders_again(model):
    d = _touched_box(model)
    d.send({"type": "pose", "objects": [{"id": "box", "pose": [0.0, 0.0, 0.021, 1, 0, 0, 0]}]})  # 1 mm up
    _hold(d, CID, 200)
    assert d.records[-1].record.wrench_desired[2] == pytest.approx(500.0 * 0.003, rel=0.05)
    d.send({"type": "pose", "objects": [{"id": "box", "pose": [0.0, 0.0, 0.32, 1, 0, 0, 0]}]})  # the jump
    d.tick(1)
    assert d.records[-1].record.wrench_desired[2] == 0.0
    d.send({"type": "fingers", "fingers": [None]})
    _hold(d, CID, 600)
    d.send({"type": "pose", "objects": [{"id": "box", "pose": [0.0, 0.0, 0.02, 1, 0, 0, 0], "teleport": True}]})
    d.send({"type": "fingers", "fingers": [[0.0, 0.0, 0.045, 1, 0, 0, 0]]})  # back above it
    d.tick(10)
    d.send({"type": "fingers", "fingers": [[0.0, 0.0, 0.036, 1, 0, 0, 0]]})  # and in
    _hold(d, CID, 1200)
    assert d.records[-1].record.wrench_desired[2] == pytest.approx(500.0 * 0.002, rel=0.05)


def test_a_scene_is_acknowledged_with_its_seq_and_the_force_is_full_by_the_stated_time(model):
    d = Driver(model)
    acks = []
    d.core.on_ack = lambda a, t: acks.append((a, t))
    d.send({"type": "scene", "seq": 7, "objects": [{"id": "ground", "type": "plane", "stiffness": 500.0}]})
    d.send({"type": "fingers", "fingers": [PRESS]})  # starts inside the plane: no proxy until it comes out
    d.send({"type": "fingers", "fingers": [[0.0, 0.0, 0.012, 1, 0, 0, 0]]})
    d.tick(1)
    (ack,), t_swap = acks[0]
    cid, seq, session, scene, fade_in = ack
    assert (cid, seq, session, scene) == (CID, 7, 1, 1) and fade_in > 0
    assert d.records[-1].acks == (ack,)
    from origami_haptics.bridge.snapshot import ack_message

    m = ack_message(ack, t_swap)
    assert m["type"] == "scene_ack" and m["full_at"] == pytest.approx(t_swap + fade_in)
    d.send({"type": "fingers", "fingers": [PRESS]})
    end = int(math.ceil((t_swap + fade_in) * d.rate))
    _hold(d, CID, end - d.k)
    # the force on the finger is the motors' (the soft start scales their currents, not the wrench asked for)
    cur = [np.linalg.norm(r.record.currents) for r in d.records]
    i_full = cur[-1]
    _hold(d, CID, 1000)
    assert _force(d.records[-1]) > 0.5
    # the ramp is over by then; the mechanism's own settling (the PID on the plant) is within 10 % of steady
    assert i_full == pytest.approx(np.linalg.norm(d.records[-1].record.currents), rel=0.1)
    # and not long before: the stated fade-in is the one that happens (half way it is still ramping)
    assert cur[int((t_swap + fade_in / 2) * d.rate) - 1] < 0.9 * i_full


# --------------------------------------------------------------------------------------- bad inputs (item 3)


def test_a_ping_with_an_integer_of_5000_digits_is_an_error_not_a_crash():
    with pytest.raises(BridgeProtocolError) as e:
        schema.decode('{"type": "ping", "id": ' + "9" * 5000 + "}")
    assert e.value.code == "bad_value"
    with pytest.raises(BridgeProtocolError) as e:
        schema.decode('{"type": "ping", "id": ' + "9" * 400 + "}")
    assert e.value.code == "bad_value" and "digits" in str(e.value) and len(str(e.value)) < 200
    with pytest.raises(BridgeProtocolError) as e:
        schema.decode(json.dumps({"type": "fingers", "fingers": [[10 ** 400, 0, 0, 1, 0, 0, 0]]}))
    assert e.value.code == "bad_value"


@pytest.mark.parametrize("kind,mass", [("box", 0.001), ("box", 1e-300), ("box", 0.01), ("sphere", 0.001)])
def test_dynamic_bodies_lighter_than_the_stable_bound_are_refused_with_the_reason(model, kind, mass):
    from origami_haptics.bridge.scene import min_mass

    geo = {"half_extents": [0.01, 0.01, 0.01]} if kind == "box" else {"radius": 0.01}
    d = Driver(model)
    m = msg({"type": "scene", "objects": [{"id": "ground", "type": "plane"},
                                          {"id": "b", "type": kind, "motion": "dynamic", "mass": mass,
                                           "centre": [0, 0, 0.01], **geo}]})
    with pytest.raises(BridgeProtocolError, match="below .* the lightest .* stabl") as e:
        d.core.prepare(m)
    assert e.value.code == "bad_value" and f"{mass:g} kg" in str(e.value)
    assert min_mass(kind, d.rate) > mass


def test_a_dynamic_box_at_the_bound_rests_and_one_below_it_would_launch():
    """The bound's reason, checked on the world itself: at the bound a box dropped rocking settles; at a tenth of
    it a box resting on the ground gains energy."""
    from origami_haptics.bridge.scene import min_mass
    from origami_haptics.haptics.bodies import RigidBody, World
    from origami_haptics.haptics.rendering import Box, Plane

    def run(m, spin):
        w = World([Plane()], [RigidBody(Box((0, 0, 0.0105), (0.01, 0.01, 0.01)), mass=m,
                                        angular_velocity=np.array(spin))])
        top = 0.0
        for _ in range(1900):
            w.step(1 / 1900)
            top = max(top, w.bodies[0].state[2])
        return top

    m0 = min_mass("box", 1900.0)
    assert run(m0, [3.0, 2.0, 1.0]) < 0.02  # settles (it starts 0.5 mm up; a launch goes metres)
    # at a tenth of it a box at rest leaves the ground (it rests at 10.5 mm): centimetres since the bodies'
    # integrator takes back the energy a ground step adds (metres before), still the instability the bound avoids
    assert run(m0 / 10, [0.0, 0.0, 0.0]) > 0.03


def _mesh(faces):
    return {"type": "scene", "objects": [{"id": "m", "type": "mesh", "vertices": [[0, 0, 0], [0.02, 0, 0],
                                                                                  [0, 0.02, 0], [0, 0, 0.02]],
                                          "faces": faces}]}


@pytest.mark.parametrize("faces,why", [
    ([[0, 2, 1], [0, 1, 3], [0, 3, 2]], "open"),                      # a face missing
    ([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]], "inward"),         # every face reversed
    ([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 3, 2]], "inconsistently"),  # one face reversed
])
def test_open_or_inward_meshes_are_refused(model, faces, why):
    d = Driver(model)
    with pytest.raises(BridgeProtocolError, match=why) as e:
        d.core.prepare(msg(_mesh(faces)))
    assert e.value.code == "bad_value"
    d.core.prepare(msg(_mesh([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])))  # the closed, outward one builds


def test_a_box_teleported_onto_the_finger_is_felt_only_after_the_finger_came_out(model):
    d = _touched_box(model)
    # the box jumps 5 mm up, marked: the finger (centre 36 mm, box top now 35 mm) is 9 mm deep inside it
    d.send({"type": "pose", "objects": [{"id": "box", "pose": [0.0, 0.0, 0.025, 1, 0, 0, 0], "teleport": True}]})
    for k in range(300):
        d.tick(1)
        if k % 19 == 0:
            d.send({"type": "heartbeat"})
        assert d.records[-1].record.wrench_desired[2] == 0.0  # no contact carried, none started inside
    d.send({"type": "fingers", "fingers": [[0.0, 0.0, 0.050, 1, 0, 0, 0]]})  # out (top 35 + r 8 = 43 mm)
    _hold(d, CID, 100)
    d.send({"type": "fingers", "fingers": [[0.0, 0.0, 0.041, 1, 0, 0, 0]]})  # and 2 mm in again
    _hold(d, CID, 1200)
    assert d.records[-1].record.wrench_desired[2] == pytest.approx(500.0 * 0.002, rel=0.05)


def test_pings_alone_keep_the_applications_heartbeat_alive(model):
    # docs/bridge.md: any accepted message refreshes the lifetime; pings used to be answered without it, so an
    # application timing round trips with pings alone saw its session go idle after one heartbeat
    d = Driver(model)
    _send(d, CID, {"type": "scene", "objects": [{"id": "ground", "type": "plane", "stiffness": 500.0}]})
    _send(d, CID, {"type": "fingers", "fingers": [[0.0, 0.0, 0.012, 1, 0, 0, 0]]})  # above, then pressing in
    d.tick(10)
    _send(d, CID, {"type": "fingers", "fingers": [PRESS]})
    _hold(d, CID, 1500)
    assert _force(d.records[-1]) > 0.1
    for i in range(100):  # 1 s of pings only, every 10 ms: four heartbeats long
        d.tick(19)
        _send(d, CID, {"type": "ping", "id": i})
    assert d.core.alive(d.now) and d.records[-1].state == "running" and _force(d.records[-1]) > 0.1
    d.tick(int(0.6 * d.rate))  # then silence: the heartbeat lapses as before
    assert not d.core.alive(d.now) and _force(d.records[-1]) == 0.0
