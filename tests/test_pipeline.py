"""The one haptic pipeline: the demos and `ohd run --backend sim` are the same object and give the same currents."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st


def test_demo_and_ohd_run_give_bit_identical_currents(model, tmp_path, capsys):
    """Same finger input, same scene, same start → the very same currents, tick by tick (float64 in the log)."""
    import pyarrow.parquet as pq

    from origami_haptics.cli.main import main
    from origami_haptics.experiments.demos import run_surface_demo, surface_script

    rate = model.controller.rate
    t, pos, rot, *_ = surface_script(rate)
    n = int(1.5 * rate)  # touch and the start of the shear
    # ohd run has no feed-forward (the pipeline's default, safe on hardware without a finger in the device); the
    # demo's default has it since issue 26 item 13
    res = run_surface_demo(model, trajectory=(t[:n], pos[:n], rot[:n]), feedforward=False)
    f = res.finger_poses[:, 0, :]
    track = tmp_path / "finger.csv"
    track.write_text("t,x,y,z,qw,qx,qy,qz\n" + "\n".join(",".join(repr(float(v)) for v in (tk, *row))
                                                         for tk, row in zip(res.t, f)) + "\n")
    scene = tmp_path / "block.toml"
    scene.write_text('[[objects]]\ntype = "box"\ncentre = [0.0, 0.0, -0.02]\nhalf_extents = [0.06, 0.06, 0.02]\n'
                     'stiffness = 500.0\nstatic_friction = 2.0\ndynamic_friction = 1.8\nname = "block"\n')
    out = tmp_path / "run"
    code = main(["run", "--backend", "sim", "--clock", "sim", "--sim-start", "neutral", "--scene", str(scene),
                 "--tracker", str(track), "--duration", str(n / rate), "--out", str(out), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0, data
    log = pq.read_table(out / "log").to_pandas().sort_values("t_s")
    cur = log[["i1_A", "i2_A", "i3_A", "i4_A"]].to_numpy()
    assert cur.shape == res.currents.shape == (n, 4)
    assert np.max(np.abs(res.currents)) > 0.01  # something was rendered and driven
    assert np.array_equal(cur, res.currents)  # bit for bit
    assert np.array_equal(log["t_s"].to_numpy(), res.t)


def test_pipeline_contract_names_and_record(model):
    from origami_haptics.control.haptic import TickRecord
    from origami_haptics.haptics.rendering import Box, Material, Scene
    from origami_haptics.sim import simulated_pipeline

    scene = Scene((Box((0.0, 0.0, -0.02), (0.06, 0.06, 0.02), material=Material(stiffness=500.0)),))
    pipe = simulated_pipeline(model, scene)
    inside = np.array([[0.0, 0.0, 0.006, 1.0, 0.0, 0.0, 0.0]])  # 2 mm into the block (radius 8 mm)
    r = pipe.step(inside)  # a finger that appears inside an object gets no force until it has come out
    assert np.all(r.wrench_desired == 0) and r.fault is None
    for z in np.linspace(0.010, 0.006, 200):  # from above, down into the block
        r = pipe.step(np.array([[0.0, 0.0, z, 1.0, 0.0, 0.0, 0.0]]))
    for _ in range(200):
        r = pipe.step(inside)
    assert isinstance(r, TickRecord) and r.fault is None
    assert r.wrench_desired[2] == pytest.approx(500.0 * 0.002, rel=1e-6)  # k × depth, on the finger, +z
    assert r.contact[0] == 1 and r.bodies.shape == (0, 7) and r.finger.shape == (1, 3)
    assert np.all(np.abs(r.wrench_command) <= pipe.limits)
    r.currents[:] = 99.0  # a copy: the pipeline's state is not touched
    assert np.all(np.abs(pipe.backend.currents) <= model.amplifier.current_limit)
    # the finger disappears: the heartbeat holds, then fades the force to zero
    lost = np.full((1, 7), np.nan)
    for _ in range(int((pipe.hold + pipe.fade) * pipe.rate) + 2):
        r = pipe.step(lost)
    assert np.all(r.wrench_command == 0) and r.fault is None
    pipe.stop()
    assert np.all(pipe.backend.currents == 0)


def test_set_object_pose_moves_a_kinematic_object_and_extrapolates_it(model):
    """The bridge's call: a grounded box moved up into a resting finger pushes on it; its twist carries it on for
    object_lifetime, then it holds."""
    from origami_haptics.haptics.rendering import Box, Material, Scene
    from origami_haptics.sim import simulated_pipeline

    scene = Scene((Box((0.0, 0.0, -0.03), (0.02, 0.02, 0.02), material=Material(stiffness=400.0)),))
    pipe = simulated_pipeline(model, scene, object_lifetime=0.01)
    finger = np.array([[0.0, 0.0, -0.0015, 1.0, 0.0, 0.0, 0.0]])  # 0.5 mm above the top (z = −0.01), r = 8 mm
    r = pipe.step(finger)
    assert r.wrench_desired[2] == 0
    pipe.set_object_pose(0, [0.0, 0.0, -0.0275, 1.0, 0.0, 0.0, 0.0])  # top up to z = −7.5 mm: 2 mm deep
    for _ in range(50):
        r = pipe.step(finger)
    assert r.wrench_desired[2] == pytest.approx(400.0 * 0.002, rel=1e-3)
    pipe.set_object_pose(0, [0.0, 0.0, -0.0275, 1.0, 0.0, 0.0, 0.0], velocity=[0, 0, 0.1, 0, 0, 0])
    for _ in range(100):  # 0.1 m/s for at most 10 ms: 1 mm more, then held
        r = pipe.step(finger)
    assert r.wrench_desired[2] == pytest.approx(400.0 * 0.003, rel=1e-2)
    with pytest.raises(ValueError, match="object index"):
        pipe.set_object_pose(3, [0, 0, 0, 1, 0, 0, 0])


def test_the_loop_hands_records_to_a_view(model):
    import queue

    from origami_haptics.control.haptic import TickRecord
    from origami_haptics.control.safety import SafetyLimits
    from origami_haptics.device.loop import RealTimeLoop
    from origami_haptics.sim import simulated_pipeline

    pipe = simulated_pipeline(model, None, safety=SafetyLimits(max_gap=float("inf")))
    pipe.command_wrench([0.0, 0.0, 0.5, 0.0])
    q = queue.Queue()
    stats = RealTimeLoop(pipe, clock="sim", on_record=q.put_nowait, record_every=10).run(0.1)
    recs = [q.get_nowait() for _ in range(q.qsize())]
    assert len(recs) == (stats.ticks + 9) // 10 and all(isinstance(r, TickRecord) for r in recs)
    assert np.all(np.diff([r.t for r in recs]) > 0)


def test_set_world_swaps_the_scene_without_rehoming_and_fades_the_force_in(model):
    """An application's new scene: rendered from the next tick, the encoder zero kept, no fault, the commanded
    force never stepping by more than the fade ramp allows, and the new material's k × depth once settled."""
    from origami_haptics.errors import DeviceStateError, InputError
    from origami_haptics.haptics.rendering import Box, Material, Scene
    from origami_haptics.sim import simulated_pipeline

    old = Scene((Box((0.0, 0.0, -0.02), (0.06, 0.06, 0.02), material=Material(stiffness=500.0)),))
    new = Scene((Box((0.0, 0.0, -0.02), (0.06, 0.06, 0.02), material=Material(stiffness=300.0)),))
    pipe = simulated_pipeline(model, old)
    zero = pipe._zero_counts.copy()  # noqa: SLF001 - the homing result must survive the swap
    finger = lambda z: np.array([[0.0, 0.0, z, 1.0, 0.0, 0.0, 0.0]])  # noqa: E731
    for z in np.linspace(0.010, 0.006, 200):
        pipe.step(finger(z))
    r = pipe.step(finger(0.006))
    assert r.wrench_desired[2] == pytest.approx(500.0 * 0.002, rel=1e-6)
    pipe.set_world(new)
    ramp = pipe.limits * pipe.period / pipe.fade  # the most the fade-in adds per tick
    prev = r.wrench_command.copy()
    records = []
    for z in np.concatenate([np.linspace(0.006, 0.010, 100), np.linspace(0.010, 0.006, 200), np.full(300, 0.006)]):
        r = pipe.step(finger(z))
        records.append(r)
        # down: the fade-in ramp, and the finger's own motion (at most 4 mm / 200 ticks of a 500 N/m pad)
        assert np.all(r.wrench_command - prev <= ramp + 500.0 * 0.004 / 200 + 1e-9)
        prev = r.wrench_command.copy()
    assert all(x.fault is None for x in records) and pipe.state.value == "enabled"
    assert np.array_equal(pipe._zero_counts, zero)  # noqa: SLF001
    assert r.wrench_desired[2] == pytest.approx(300.0 * 0.002, rel=1e-6)  # the new scene's stiffness
    assert pipe.world.grounded[0].material.stiffness == 300.0
    with pytest.raises(InputError, match="None"):
        pipe.set_world(None)
    direct = simulated_pipeline(model, None)
    with pytest.raises(DeviceStateError, match="no world"):
        direct.set_world(new)


def test_snapshot_is_the_record_step_would_return(model):
    from dataclasses import fields

    from origami_haptics.haptics.rendering import Box, Material, Scene
    from origami_haptics.sim import simulated_pipeline

    scene = Scene((Box((0.0, 0.0, -0.02), (0.06, 0.06, 0.02), material=Material(stiffness=500.0)),))
    pipe = simulated_pipeline(model, scene)
    for z in np.linspace(0.010, 0.006, 100):
        r = pipe.step(np.array([[0.001, 0.0, z, 1.0, 0.0, 0.0, 0.0]]))
    s = pipe.snapshot()
    for f in fields(r):
        a, b = getattr(r, f.name), getattr(s, f.name)
        assert (a == b if not isinstance(a, np.ndarray) else np.array_equal(a, b, equal_nan=True)), f.name
    assert pipe.step(np.array([[0.001, 0.0, 0.006, 1.0, 0.0, 0.0, 0.0]]), record=False) is None
    assert pipe.snapshot().t == pytest.approx(r.t + pipe.period)


def test_record_has_every_fingers_wrench_and_torsional_slip(model):
    """Two fingers on a block: each finger's world-frame wrench is in the record; finger 0's, turned into the device
    frame, is what drives the device; a twist past the torsional friction bound shows as torsional slip."""
    from origami_haptics._util.rotations import quat_from_rotvec, quat_to_matrix
    from origami_haptics.haptics.rendering import Box, Material, Scene
    from origami_haptics.sim import simulated_pipeline

    scene = Scene((Box((0.0, 0.0, -0.02), (0.06, 0.06, 0.02), material=Material(stiffness=500.0)),))
    pipe = simulated_pipeline(model, scene)

    def fingers(z: float, twist: float) -> np.ndarray:
        q = quat_from_rotvec(np.array([0.0, 0.0, twist]))
        return np.array([[0.0, 0.0, z, *q], [0.03, 0.0, z + 0.001, 1.0, 0.0, 0.0, 0.0]])

    for z in np.linspace(0.010, 0.006, 200):
        r = pipe.step(fingers(z, 0.0))
    assert r.finger_wrench.shape == (2, 6) and r.torsion_slip.shape == (2,)
    np.testing.assert_allclose(r.finger_wrench[:, 2], [500.0 * 0.002, 500.0 * 0.001], rtol=1e-6)
    assert not r.torsion_slip.any()
    Rd = quat_to_matrix(fingers(0.006, 0.0)[0, 3:]) @ pipe.frames.fingertip_from_device.R
    np.testing.assert_allclose(Rd.T @ r.finger_wrench[0, :3], r.wrench_desired[:3], atol=1e-12)
    slipped = False
    for a in np.linspace(0.0, 1.5, 400):  # twist finger 0 by 1.5 rad: far past (2/3) μ a F_n / k_twist
        r = pipe.step(fingers(0.006, a))
        slipped |= bool(r.torsion_slip[0])
    assert slipped and not r.torsion_slip[1]
    assert abs(r.finger_wrench[0, 5]) > 0 and r.finger_wrench[1, 5] == 0  # torque about +z on the twisted finger


_w = st.floats(-3.0, 3.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.tuples(_w, _w, _w, st.floats(-0.03, 0.03, allow_nan=False)))
def test_the_clip_rule_keeps_every_command_holdable_by_the_four_motors(clip_pipe, wrench):
    """Wrenches of any size: what is commanded never exceeds a component limit, lies inside the friction-aware
    capability polytope at the neutral pose (leg torques and limits derived in the fixture, not taken from the
    pipeline or statics), on its surface when it had to be scaled (not shrunk further), points the same way as the
    clipped request, and a wrench already inside is passed unchanged."""
    pipe, cap, leg_torques = clip_pipe
    w = np.array(wrench)
    c = pipe.clip_wrench(w)
    assert np.all(np.abs(c) <= pipe.limits * (1 + 1e-12))
    assert np.all(np.abs(leg_torques(c)) <= cap * (1 + 1e-6))
    clipped = np.clip(w, -pipe.limits, pipe.limits)
    if np.linalg.norm(clipped) > 1e-9:
        cos = c @ clipped / (np.linalg.norm(c) * np.linalg.norm(clipped))
        assert cos == pytest.approx(1.0, abs=1e-12)  # scaled along its own direction, not bent
    if np.all(np.abs(leg_torques(clipped)) <= cap * (1 - 1e-6)):
        np.testing.assert_allclose(c, clipped, rtol=1e-12, atol=1e-15)
    elif np.any(np.abs(leg_torques(clipped)) > cap * (1 + 1e-6)):
        assert np.max(np.abs(leg_torques(c)) / cap) == pytest.approx(1.0, abs=1e-6)  # on the polytope's surface


@pytest.fixture(scope="module")
def clip_pipe(model):
    import origami_haptics as oh
    from origami_haptics.sim import simulated_pipeline

    pipe = simulated_pipeline(model, None)
    # derived here, not from the pipeline or statics: the leg torques of a wrench by virtual work (w·dp = τ·dq, so
    # τ = Jᵀ w with J = dp/dq), and each leg's friction-aware continuous limit from the data-sheet figures: the output
    # torque N η (k_t i − τ_c) (the dry friction acts before the gear) for the amplifier's and the motor's current limits and the gearhead's rating, the
    # smallest, times the four-bar ratio |dψ/dq| (finite differences of the four-bar)
    n = np.array(model.limits.neutral_pose)
    q = oh.ik(model, n)
    h = 1e-7
    rate = np.array([(oh.motor_angles(model, q + h * e) - oh.motor_angles(model, q - h * e))[k] / (2 * h)
                     for k, e in enumerate(np.eye(4))])
    gear, fr = model.gearhead.ratio * model.gearhead.efficiency * model.motor.torque_constant, \
        model.gearhead.ratio * model.gearhead.efficiency * model.motor.coulomb_friction
    out = min(gear * model.amplifier.current_limit - fr, gear * model.motor.max_continuous_current - fr,
              model.gearhead.max_continuous_torque)
    cap = out * np.abs(rate)
    J = oh.jacobian(model, n)
    return pipe, cap, (lambda w: J.T @ w)


def test_a_moved_box_is_extrapolated_with_its_twist_as_scipy_composes_it(model):
    """Between updates a box turns by exp(ω dt) after its last rotation (checked against scipy's composition),
    for at most object_lifetime."""
    from scipy.spatial.transform import Rotation

    from origami_haptics.haptics.rendering import Box, Material, Scene
    from origami_haptics.sim import simulated_pipeline

    pipe = simulated_pipeline(model, Scene((Box((0.0, 0.05, 0.0), (0.01, 0.01, 0.01), material=Material()),)),
                              object_lifetime=0.02)
    q0 = Rotation.from_rotvec([0.1, -0.2, 0.3])
    x, y, z, w = q0.as_quat()
    omega = np.array([1.0, 2.0, -3.0])
    far = np.array([[0.0, -0.05, 0.0, 1.0, 0.0, 0.0, 0.0]])  # a finger nowhere near the box
    pipe.step(far)
    t0 = pipe.t
    pipe.set_object_pose(0, [0.0, 0.05, 0.0, w, x, y, z], velocity=[0.0, 0.0, 0.0, *omega])
    for _ in range(19):
        pipe.step(far)
    dt = min(pipe.t - t0, 0.02)
    want = (Rotation.from_rotvec(omega * dt) * q0).as_matrix()
    np.testing.assert_allclose(pipe.world._P[0][6:15].reshape(3, 3), want, atol=1e-12)  # noqa: SLF001
    for _ in range(60):  # past the lifetime: held
        pipe.step(far)
    want = (Rotation.from_rotvec(omega * 0.02) * q0).as_matrix()
    np.testing.assert_allclose(pipe.world._P[0][6:15].reshape(3, 3), want, atol=1e-12)  # noqa: SLF001
