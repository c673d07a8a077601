"""The bridge's message schema: checks, error codes, the JSON Schema file, scene building, interpolation."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from origami_haptics.bridge import schema
from origami_haptics._util.rotations import quat_from_rotvec, quat_multiply, rotvec_from_quat
from origami_haptics.control.fingers import KinematicTrack
from origami_haptics.bridge.scene import build_scene
from origami_haptics.errors import BridgeProtocolError

ROOT = Path(__file__).resolve().parent.parent

VALID = [
    {"type": "hello", "version": 1, "client": "unity", "rate": 90, "heartbeat": 0.2},
    {"type": "scene", "objects": [{"id": "ground", "type": "plane"},
                                  {"id": "block", "type": "box", "motion": "kinematic", "centre": [0, 0, 0.02],
                                   "half_extents": [0.02, 0.015, 0.02], "stiffness": 500}]},
    {"type": "pose", "objects": [{"id": "block", "pose": [0, 0, 0.3, 1, 0, 0, 0], "teleport": True}]},
    {"type": "pose", "t": 1.5, "objects": [{"id": "block", "pose": [0, 0, 0.02, 1, 0, 0, 0],
                                            "velocity": [0, 0.1, 0, 0, 0, 0]}]},
    {"type": "fingers", "fingers": [[0, 0, 0.05, 1, 0, 0, 0], None]},
    {"type": "frame", "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "translation": [0.1, 0, 0]},
    {"type": "mode", "mode": "wrench"},
    {"type": "wrench", "wrench": [0, 0, 0.5, 0]},
    {"type": "heartbeat"},
    {"type": "ping", "id": 7},
    {"type": "bye"},
]


def code_of(frame, limits=schema.Limits()):
    with pytest.raises(BridgeProtocolError) as e:
        schema.decode(frame, limits)
    return e.value.code


@pytest.mark.parametrize("msg", VALID, ids=[m["type"] for m in VALID])
def test_valid_messages_decode_and_validate_against_the_schema_file(msg):
    jsonschema = pytest.importorskip("jsonschema")
    schema.decode(json.dumps(msg))
    doc = json.loads((ROOT / "docs" / "bridge-schema.json").read_text())
    jsonschema.validate(msg, doc)


def test_schema_file_names_the_version_and_every_message_type():
    doc = json.loads((ROOT / "docs" / "bridge-schema.json").read_text())
    assert doc["x-schema-version"] == schema.SCHEMA_VERSION
    text = json.dumps(doc)
    for kind in ("hello", "scene", "pose", "fingers", "frame", "mode", "wrench", "heartbeat", "ping", "bye",
                 "welcome", "state", "error", "pong", "scene_ack"):
        assert f'"const": "{kind}"' in text, kind
    for code in schema.ErrorCode:
        assert code.value in text, code


@pytest.mark.parametrize("frame,code", [
    ("{not json", "truncated"),           # an unclosed object: cut off
    ("not json at all", "malformed"),
    ("[1, 2]", "malformed"),              # JSON, but not an object
    ('{"version": 1}', "malformed"),      # no type
    ('{"type": "hello", "version": 2}', "unknown_version"),
    ('{"type": "hello", "version": "1"}', "malformed"),
    ('{"type": "teleport"}', "unknown_type"),
    ('{"type": "wrench", "wrench": [0, 0, NaN, 0]}', "bad_value"),
    ('{"type": "wrench", "wrench": [0, 0, 1e999, 0]}', "bad_value"),
    ('{"type": "wrench", "wrench": [0, 0, 1]}', "bad_value"),
    ('{"type": "fingers", "fingers": [[1e200, 0, 0, 1, 0, 0, 0]]}', "bad_value"),  # no overflow downstream
    ('{"type": "heartbeat", "extra": 1}', "bad_value"),
    ('{"type": "hello", "version": 1, "rate": 5000}', "bad_value"),
    ('{"type": "hello", "version": 1, "heartbeat": 0}', "bad_value"),
    ('{"type": "pose", "objects": [{"id": "b", "pose": [0, 0, 0, 0, 0, 0, 0]}]}', "bad_value"),  # zero quaternion
    ('{"type": "scene", "objects": [{"id": "m", "type": "mesh", "motion": "kinematic", "vertices": [[0,0,0]], '
     '"faces": [[0,0,0]]}]}', "bad_value"),
    ('{"type": "scene", "objects": [{"id": "a", "type": "plane"}, {"id": "a", "type": "plane"}]}', "bad_value"),
    ('{"type": "scene", "objects": [{"id": "b", "type": "box", "centre": [0,0,0]}]}', "bad_value"),
])
def test_bad_messages_get_their_error_code(frame, code):
    assert code_of(frame) == code


def test_oversized_frames_are_refused_before_parsing():
    lim = schema.Limits(max_message_bytes=100)
    assert code_of('{"type": "heartbeat"}' + " " * 100, lim) == "oversized"
    assert isinstance(schema.decode('{"type": "heartbeat"}' + " " * 70, lim), schema.Heartbeat)


def test_scene_limits_bound_objects_and_triangles():
    lim = schema.Limits(max_objects=2, max_triangles=3)
    three = {"type": "scene", "objects": [{"id": str(i), "type": "plane"} for i in range(3)]}
    assert code_of(json.dumps(three), lim) == "bad_value"
    tet = _tetrahedron()
    assert code_of(json.dumps({"type": "scene", "objects": [tet]}), lim) == "bad_value"  # 4 triangles > 3
    schema.decode(json.dumps({"type": "scene", "objects": [tet]}), schema.Limits(max_triangles=4))


@given(st.integers(1, 10_000))
def test_every_cut_off_valid_message_is_truncated(cut):
    text = json.dumps(VALID[1])
    cut = 1 + cut % (len(text) - 1)
    assert code_of(text[:cut]) == "truncated"


@given(st.binary(max_size=200))
def test_random_bytes_never_escape_as_anything_but_a_protocol_error(data):
    try:
        schema.decode(data)
    except BridgeProtocolError as exc:
        assert exc.code in {c.value for c in schema.ErrorCode}


json_values = st.recursive(st.none() | st.booleans() | st.floats(allow_nan=False) | st.integers() | st.text(max_size=8),
                           lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=8), kids,
                                                                                    max_size=4), max_leaves=20)


@given(st.sampled_from([m["type"] for m in VALID]), st.dictionaries(
    st.sampled_from(["version", "objects", "fingers", "wrench", "mode", "id", "pose", "rate", "t", "rotation"]),
    json_values, max_size=4))
def test_random_fields_never_escape_as_anything_but_a_protocol_error(kind, fields):
    try:
        schema.decode(json.dumps({"type": kind, **fields}))
    except BridgeProtocolError as exc:
        assert exc.code in {c.value for c in schema.ErrorCode}


def test_error_reply_counts_and_echoes_the_sequence_number():
    e = schema.error_message("malformed", "bad", 3, seq=12)
    assert e == {"type": "error", "code": "malformed", "message": "bad", "count": 3, "seq": 12}
    assert "seq" not in schema.error_message("malformed", "bad", 3, seq=True)


def test_limits_are_checked():
    with pytest.raises(ValueError, match="max_message_bytes"):
        schema.Limits(max_message_bytes=0)
    with pytest.raises(ValueError, match="max_rate"):
        schema.Limits(max_rate=math.inf)


# ------------------------------------------------------------------------------------------------ scenes


def _tetrahedron():
    v = [[0, 0, 0], [0.02, 0, 0], [0, 0.02, 0], [0, 0, 0.02]]
    f = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
    return {"id": "tet", "type": "mesh", "vertices": v, "faces": f, "stiffness": 300}


def test_scene_message_builds_the_haptics_objects_with_ids_in_render_order():
    from origami_haptics.haptics.bodies import World
    from origami_haptics.haptics.rendering import Box, Mesh, Plane

    msg = schema.decode(json.dumps({"type": "scene", "gravity": 9.0, "objects": [
        {"id": "falling", "type": "box", "motion": "dynamic", "mass": 0.05, "centre": [0.1, 0, 0.05],
         "half_extents": [0.01, 0.01, 0.01]},
        {"id": "ground", "type": "plane", "static_friction": 1.0, "dynamic_friction": 0.5},
        _tetrahedron(),
        {"id": "block", "type": "box", "motion": "kinematic", "centre": [0, 0, 0.02], "half_extents": [0.02, 0.015, 0.02],
         "yaw": 0.3}]}))
    b = build_scene(msg)
    assert isinstance(b.world, World) and b.world.gravity == 9.0
    # grounded objects in message order, then the bodies (World's layout)
    assert b.index == {"ground": 0, "tet": 1, "block": 2, "falling": 3}
    assert isinstance(b.world.grounded[0], Plane) and b.world.grounded[0].material.static_friction == 1.0
    assert isinstance(b.world.grounded[1], Mesh) and b.world.grounded[1].material.stiffness == 300
    assert isinstance(b.world.grounded[2], Box)
    assert b.kinematic == ("block",) and b.dynamic == ("falling",)
    # the starting pose of the kinematic block: its centre and its yaw as a quaternion about z
    np.testing.assert_allclose(b.initial["block"], [0, 0, 0.02, math.cos(0.15), 0, 0, math.sin(0.15)], atol=1e-12)
    assert b.world.bodies[0].mass == 0.05


def test_scene_that_the_haptics_loader_refuses_is_a_bad_value():
    msg = schema.decode(json.dumps({"type": "scene", "objects": [
        {"id": "b", "type": "box", "centre": [0, 0, 0], "half_extents": [0.01, -0.01, 0.01]}]}))
    with pytest.raises(BridgeProtocolError, match="half extents") as e:
        build_scene(msg)
    assert e.value.code == "bad_value"
    msg = schema.decode(json.dumps({"type": "scene", "objects": [
        {"id": "p", "type": "plane", "static_friction": 1.0, "dynamic_friction": 2.0}]}))
    with pytest.raises(BridgeProtocolError, match="dynamic friction"):
        build_scene(msg)


# ------------------------------------------------------------------------------------------------ interpolation


@given(st.lists(st.floats(-1.8, 1.8), min_size=3, max_size=3))  # |r| < π: the shorter way round is r itself
def test_quaternion_rotation_vector_round_trip(r):
    r = np.array(r)
    np.testing.assert_allclose(rotvec_from_quat(quat_from_rotvec(r)), r, atol=1e-9)
    q = quat_from_rotvec(r)
    np.testing.assert_allclose(quat_multiply(q, q * [1, -1, -1, -1]), [1, 0, 0, 0], atol=1e-12)


def _motion(t):
    """A box moving at 0.1 m/s along y and turning at 0.5 rad/s about z."""
    p = np.array([0.0, 0.1 * t, 0.02])
    return np.concatenate([p, quat_from_rotvec(np.array([0, 0, 0.5 * t]))])


def test_track_reproduces_constant_motion_exactly_between_60_hz_updates():
    tr = KinematicTrack(_motion(0.0), 0.0)
    twist = [0, 0.1, 0, 0, 0, 0.5]
    worst = 0.0
    for k in range(1, 1900 // 2):
        t = k / 1900
        if k % 32 == 0:  # about 60 Hz
            tr.update(_motion(t), twist, t)
        pose, _ = tr.sample(t)
        if k >= 64:  # the first update corrects the track's start at rest over one interval; from then on, exact
            worst = max(worst, np.max(np.abs(pose - _motion(t))))
    assert worst < 1e-12


def test_track_without_velocities_estimates_them_and_never_jumps():
    tr = KinematicTrack(_motion(0.0), 0.0)
    prev = tr.sample(0.0)[0]
    steps = []
    for k in range(1, 1900):
        t = k / 1900
        if k % 32 == 0:
            tr.update(_motion(t), None, t)
        pose, _ = tr.sample(t)
        steps.append(np.linalg.norm(pose[:3] - prev[:3]))
        prev = pose
    # continuous motion moves 0.1 m/s / 1900 Hz = 53 µm per tick; stepping at 60 Hz would jump 1.7 mm
    assert max(steps) < 2.5 * 0.1 / 1900
    assert max(steps[32 * 3:]) < 1.01 * 0.1 / 1900  # once two updates have given the velocity, exact


def test_track_holds_the_pose_after_the_horizon():
    tr = KinematicTrack(_motion(0.0), 0.0, horizon=0.1)
    tr.update(_motion(0.0), [0, 0.1, 0, 0, 0, 0], 0.0)
    a, tw = tr.sample(0.5)
    assert a[1] == pytest.approx(0.1 * 0.1) and not np.any(tw)
