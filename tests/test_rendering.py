"""Rendering: god-object proxy, friction cone, torsion; the surface demo through the whole stack."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from origami_haptics.experiments.demos import device_wrench_limits, run_surface_demo, write_log
from origami_haptics.haptics.frames import FingerFrames, Transform
from origami_haptics.haptics.rendering import Box, FingerContact, Material, Plane, Scene, Sphere, twist_about

R8 = 0.008
MAT = Material(stiffness=500.0, static_friction=2.0, dynamic_friction=1.8)


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


@pytest.mark.parametrize("shape", ["plane", "box", "sphere"])
@pytest.mark.parametrize("depth", [0.0005, 0.002, 0.004])
def test_penetration_force_is_stiffness_times_depth(shape, depth):
    objs = {
        "plane": Plane((0, 0, 0), (0, 0, 1), material=MAT),
        "box": Box((0, 0, -0.02), (0.05, 0.05, 0.02), material=MAT),
        "sphere": Sphere((0, 0, -0.05), 0.05, material=MAT),
    }
    fc = FingerContact(Scene((objs[shape],)), [0, 0, 0.03])
    out = None
    for z in np.linspace(0.03, R8 - depth, 50):
        out = fc.update([0, 0, z])
    assert out.in_contact
    assert out.force == pytest.approx([0, 0, 500.0 * depth], abs=1e-9)


def _fuzzed_path(seed, n=400):
    rng = np.random.default_rng(seed)
    steps = rng.normal(0, 0.002, (n, 3))  # up to several mm per tick: fast motion
    steps[:, 2] -= 0.0004
    return np.array([0, 0, 0.03]) + np.cumsum(steps, axis=0)


@given(st.integers(0, 10_000))
# Seeds 6016, 8669, 8702 broke the dynamic cone (F_t/F_n 1.8129, 1.8084, 1.8022 > 1.8): the friction target lay
# 0.32, 0.16, 0.05 mm inside the small box's rounded vertical edge, the box's entry test (sphere tracing) missed a
# grazing entry, and push_out moved the proxy off sideways. The entry test now uses Newton steps (_geometry.enter).
@example(6016)
@example(8669)
@example(8702)
@settings(max_examples=30)
def test_proxy_never_enters_an_object_and_friction_holds(seed):
    scene = Scene((
        Box((0, 0, -0.02), (0.03, 0.03, 0.02), material=MAT),
        Box((0.02, 0.0, 0.005), (0.006, 0.02, 0.005), yaw=0.4, material=MAT),
        Sphere((-0.02, 0.01, 0.0), 0.008, material=MAT),
    ))
    fc = FingerContact(scene, [0, 0, 0.03])
    for x in _fuzzed_path(seed):
        out = fc.update(x)
        d, _, _ = scene.nearest(out.proxy)
        assert d >= R8 - 1e-7  # the proxy's sphere is never inside anything
        if out.in_contact and out.normal_force > 0:
            mu = MAT.static_friction if not out.sliding else MAT.dynamic_friction
            assert out.tangential_force <= mu * out.normal_force * (1 + 1e-6) + 1e-9


def test_edges_and_corners_hold_the_proxy():
    fc = FingerContact(Scene((Box((0, 0, -0.02), (0.02, 0.02, 0.02), material=MAT),)), [0.03, 0.03, 0.03])
    # push diagonally into the top corner region: the proxy rests on the rounded corner, outside
    for s in np.linspace(0, 1, 100):
        out = fc.update(np.array([0.03, 0.03, 0.03]) * (1 - s) + np.array([0.018, 0.018, 0.004]) * s)
    d, _, _ = fc.scene.nearest(out.proxy)
    assert d >= R8 - 1e-7 and out.in_contact


def test_stick_slip_switch_at_the_cone_angles():
    fc = FingerContact(Scene((Plane(material=MAT),)), [0, 0, 0.02])
    depth = 0.002
    for z in np.linspace(0.02, R8 - depth, 20):
        fc.update([0, 0, z])
    ratios, slid = [], []
    for y in np.linspace(0, 0.006, 601):
        out = fc.update([0, y, R8 - depth])
        ratios.append(out.tangential_force / out.normal_force)
        slid.append(out.sliding)
    ratios, slid = np.array(ratios), np.array(slid)
    first = int(np.argmax(slid))
    assert slid.any() and ratios[first - 1] <= 2.0 + 1e-9 and ratios[first - 1] > 1.98  # sticks up to μs
    assert np.allclose(ratios[slid], 1.8)  # slides on the dynamic cone
    # back inside the dynamic cone: sticks again (hysteresis)
    out = fc.update([0, 0.006 - 0.0005, R8 - depth])
    assert not out.sliding


def test_torsion_sticks_below_its_bound_and_slips_above():
    a = 0.005
    # (twist steps of one tick: the friction law alone, without the passivity controller that would scale them)
    fc = FingerContact(Scene((Plane(material=MAT),)), [0, 0, 0.02], contact_radius=a, passivity=False)
    depth = 0.0005  # light enough that 3 × the bound's twist (0.8 rad) stays below π
    for z in np.linspace(0.02, R8 - depth, 20):
        fc.update([0, 0, z], _rz(0.0))
    fn = 500.0 * depth
    k = 500.0 * a * a / 2  # k a²/2, the uniform disc
    bound = 2 / 3 * 2.0 * a * fn
    small = 0.5 * bound / k
    out = fc.update([0, 0, R8 - depth], _rz(small))
    assert not out.twist_sliding and out.torque_normal == pytest.approx(-k * small, rel=1e-9)
    out = fc.update([0, 0, R8 - depth], _rz(3 * bound / k))
    assert out.twist_sliding
    assert abs(out.torque_normal) == pytest.approx(2 / 3 * 1.8 * a * fn, rel=1e-9)
    # without slip (as in the paper) the torque keeps growing
    fc2 = FingerContact(Scene((Plane(material=MAT),)), [0, 0, 0.02], contact_radius=a, torsion_slip=False,
                        passivity=False)
    for z in np.linspace(0.02, R8 - depth, 20):
        fc2.update([0, 0, z], _rz(0.0))
    out2 = fc2.update([0, 0, R8 - depth], _rz(3 * bound / k))
    assert abs(out2.torque_normal) == pytest.approx(3 * bound, rel=1e-9)


def test_twist_decomposition():
    swing = np.array([[1, 0, 0], [0, math.cos(0.3), -math.sin(0.3)], [0, math.sin(0.3), math.cos(0.3)]])
    R = _rz(0.7)
    assert twist_about(R, np.array([0, 0, 1.0])) == pytest.approx(0.7)
    # a swing about x applied after the twist leaves the twist about z unchanged... to first order in the swing
    assert abs(twist_about(swing @ R, np.array([0, 0, 1.0])) - 0.7) < 0.05


@pytest.mark.parametrize(
    "make, fragment",
    [
        (lambda: Material(stiffness=-1.0), "stiffness must be a finite number >= 0"),
        (lambda: Material(static_friction=float("nan")), "static_friction"),
        (lambda: Material(static_friction=1.0, dynamic_friction=1.5), "must not exceed static friction"),
        (lambda: Sphere((0, 0, 0), -1.0), "radius must be a finite number > 0"),
        (lambda: Box((0, 0, 0), (0.01, 0, 0.01)), "half extents must be > 0"),
        (lambda: Plane((0, 0, 0), (0, 0, 0)), "normal must not be zero"),
        (lambda: FingerContact(Scene((Plane(),)), [0, 0, 0.001]), "starts inside"),
        (lambda: Transform(np.diag([1.0, 1.0, -1.0])), "determinant"),
    ],
)
def test_bad_input(make, fragment):
    with pytest.raises(ValueError, match=fragment):
        make()


def test_wrench_goes_to_the_device_frame():
    # a device mounted turned 90° about z on the finger: a world +x force is −y in the device frame
    frames = FingerFrames(fingertip_from_device=Transform(_rz(math.pi / 2)))
    w = frames.wrench_to_device(np.array([1.0, 0, 0]), np.array([0, 0, 0.002]), np.eye(3))
    assert w == pytest.approx([0.0, -1.0, 0.0, 0.002], abs=1e-12)


@pytest.fixture(scope="module")
def surface(model):
    return run_surface_demo(model)


def test_surface_demo_shows_the_phases(surface, model):
    r = surface
    t = r.t
    fz = r.desired[:, 2]
    # touch: 1 N rendered; while the finger slides (2 N of friction rendered beside it) the device cannot hold both,
    # so the command keeps the clipped wrench's direction at a smaller size (the clip rule's second half)
    assert np.all(fz[t < 0.4] == 0) and np.all(r.rendered[(t > 1.2) & (t < 3.8), 2] > 0.8)
    assert np.all(fz[(t > 1.2) & (t < 3.8)] > 0.3)
    lim = device_wrench_limits(model)
    for k in np.flatnonzero((t > 1.2) & (t < 3.8))[::50]:
        c = np.clip(r.rendered[k], -lim, lim)
        cos = r.desired[k] @ c / (np.linalg.norm(r.desired[k]) * np.linalg.norm(c))
        assert cos == pytest.approx(1.0, abs=1e-9)
    assert np.max(np.abs(r.rendered[(t > 1) & (t < 4), 1])) > 1.0  # shear along y rendered ...
    assert np.max(np.abs(r.desired[(t > 1) & (t < 4), 1])) > 0.5  # ... and commanded
    assert np.max(np.abs(r.desired[(t > 1) & (t < 4), 1])) > 2 * np.max(np.abs(r.desired[(t > 1) & (t < 4), 0]))
    assert np.all(fz[(t > 4.7) & (t < 5.0)] == 0)  # lifted
    mz = r.desired[:, 3]
    assert np.max(np.abs(mz[t < 5.5])) < 1e-6 and np.max(mz[(t > 6) & (t < 10)]) > 1e-3  # twist only at 6-10 s
    assert np.min(mz[(t > 6) & (t < 10)]) < -1e-3  # both directions
    assert np.all(np.abs(r.desired) <= device_wrench_limits(model) + 1e-12)  # never more than the device can do
    assert np.any(np.abs(r.rendered[:, 1]) > device_wrench_limits(model)[1])  # (the rendering asked for more)
    # the simulated device follows: achieved normal force during contact is of the desired order
    sel = (t > 1.2) & (t < 3.8)
    assert 0.3 < np.mean(r.achieved[sel, 2]) / np.mean(fz[sel]) <= 1.05


@pytest.mark.parametrize("demo", ["surface", "pick"])
def test_demos_deliver_the_commanded_normal_force_by_default(demo, request):
    """Issue 26 item 13: in contact, the median of achieved / commanded Fz is ≥ 0.95 in both demos as they run by
    default (Jᵀ feed-forward on; 0.80-0.84 with position control alone). Computed here from the logged arrays: the
    ticks with the finger in contact and a commanded Fz above 0.05 N, the pad's Fz over the command's."""
    r = request.getfixturevalue(demo)
    sel = r.contact & (r.desired[:, 2] > 0.05)
    assert sel.sum() > 5000  # seconds of contact, not a few ticks
    ratio = np.median(r.achieved[sel, 2] / r.desired[sel, 2])
    assert 0.95 <= ratio <= 1.05
    assert r.to_dict()["force_tracking"]["median_Fz_ratio"] == pytest.approx(ratio, rel=1e-12)


def test_demo_log_and_figures(surface, tmp_path):
    p = write_log(surface, tmp_path / "log.csv")
    rows = p.read_text().splitlines()
    assert rows[0].startswith("t_s,") and len(rows) == surface.t.size + 1
    times = np.array([float(r.split(",")[0]) for r in rows[1:]])
    assert np.all(np.diff(times) > 0)
    from origami_haptics.experiments.demo_plots import save_demo_figures

    for f in save_demo_figures(surface, tmp_path):
        assert f.stat().st_size > 10000


@pytest.fixture(scope="module")
def pick(model):
    from origami_haptics.experiments.demos import run_pick_demo

    return run_pick_demo(model)


def test_pick_demo_phases(pick, model):
    r = pick
    t = r.t
    fz = r.desired[:, 2]
    assert np.all(fz[t < 0.5] == 0)
    first = t[np.argmax(fz > 0.05)]
    assert 0.8 < first < 2.1  # contact begins around 1-2 s
    hold = (t > 4.0) & (t < 6.4)
    assert np.all(r.rendered[hold, 2] > 1.0) and np.all(fz[hold] > 0.8)  # steady normal force while held
    assert np.all(r.desired[hold, 1] < -0.1)  # −y shear: the block's weight on the finger
    assert np.all(np.abs(r.desired[hold, 3]) > 5e-4)  # torsion: the block has turned in the grasp
    turned = np.degrees(r.block_pose[hold, 3])
    assert np.all(np.abs(turned) > 2) and np.ptp(turned) < 2  # turned, then at rest in the grasp
    assert np.all(r.block_pose[hold, 2] > 0.04)  # lifted
    assert np.all(fz[t > 9.0] == 0)  # released


def test_regression_pick_demo_hold_does_not_chatter(pick):
    # issue 13, finding 10: desired Fx rang ±0.025 N at 22.5 Hz = √(2k/m)/2π through the hold (the block on the two
    # stuck fingertips' tangential springs, with nothing to dissipate), and Mz rang at ≈ 6 Hz after the lift
    t, d = pick.t, pick.desired
    hold = (t > 4.0) & (t < 6.4)
    assert np.ptp(d[hold, 0]) < 0.002 and np.ptp(d[hold, 1]) < 0.002  # N
    # N·m, once the turn in the grasp has settled (with the air-like angular damping, 0.05 1/s, it creeps on
    # monotonically by 0.004 N·mm over 4.3-6.4 s: no ringing)
    assert np.ptp(d[(t > 4.5) & (t < 6.4), 3]) < 1e-5
    assert not pick.sliding[hold].any()  # not a stick-slip cycle: the contact stays stuck


def test_block_held_with_enough_friction_slips_with_too_little(model):
    from origami_haptics.experiments.demos import run_pick_demo

    slippery = run_pick_demo(model, friction=0.05)
    hold = (slippery.t > 4.0) & (slippery.t < 6.4)
    assert np.all(slippery.block_pose[hold, 2] < 0.025)  # stayed on (or fell back to) the ground


def test_dropped_block_comes_to_rest():
    from origami_haptics.haptics.bodies import RigidBody, World
    from origami_haptics.haptics.rendering import twist_about

    R0 = np.array([[math.cos(0.2), 0, math.sin(0.2)], [0, 1, 0], [-math.sin(0.2), 0, math.cos(0.2)]])
    b = RigidBody(Box((0.0, 0.0, 0.05), (0.02, 0.015, 0.02), rotation=tuple(map(tuple, R0))), mass=0.05)
    w = World([Plane()], [b])
    dt = 1 / 1900
    e0 = b.energy()
    energies = []
    for _ in range(int(3 / dt)):
        w.step(dt)
        energies.append(b.energy())
    assert max(energies) <= e0 + 1e-6  # the ground and friction only take energy out
    assert np.linalg.norm(b.linear_velocity) < 1e-3 and np.linalg.norm(b.spin) < 1e-2
    phi = twist_about(b.rotation, np.array([0.0, 1.0, 0.0]))
    assert abs(b.centre[2] - 0.02) < 2e-3 and abs(math.remainder(phi, math.pi / 2)) < 0.02  # flat on a face


def test_scene_files(tmp_path):
    from origami_haptics.haptics.rendering import load_scene

    toml = tmp_path / "s.toml"
    toml.write_text('[[objects]]\ntype = "box"\ncentre = [0, 0, -0.02]\nhalf_extents = [0.06, 0.06, 0.02]\n'
                    'stiffness = 500.0\nstatic_friction = 2.0\ndynamic_friction = 1.8\n\n'
                    '[[objects]]\ntype = "sphere"\ncentre = [0.03, 0, 0.01]\nradius = 0.01\n')
    sc = load_scene(toml)
    assert len(sc.objects) == 2 and sc.objects[0].material.static_friction == 2.0
    js = tmp_path / "s.json"
    js.write_text('{"objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1]}]}')
    assert isinstance(load_scene(js).objects[0], Plane)
    for text, fragment in [
        ('{"objects": [{"type": "cone"}]}', "unknown type 'cone'"),
        ('{"objects": [{"type": "sphere", "centre": [0, 0, 0], "radius": 0.01, "stiffnes": 1}]}', "unknown key(s) ['stiffnes']"),
        ('{"objects": [{"type": "sphere", "centre": [0, 0, 0], "radius": 0.01, "stiffness": -5}]}', "stiffness must be"),
        ('{"objects": [{"type": "sphere", "centre": [0, 0, NaN], "radius": 0.01}]}', "finite"),
        ('{"objects": []}', "non-empty list"),
        ('{"objects": [', "not valid JSON"),
    ]:
        js.write_text(text)
        with pytest.raises(ValueError) as info:
            load_scene(js)
        assert fragment in str(info.value) and str(js) in str(info.value)


def test_recorded_tracker_file_drives_the_demo(model, tmp_path):
    from origami_haptics.experiments.demos import load_finger_trajectory

    t = np.arange(0, 2.0, 1 / 80)  # a trakSTAR-like 80 Hz recording: down onto the block, slide along y
    z = 0.014 - 0.008 * np.clip(t / 0.8, 0, 1)
    y = 0.005 * np.clip(t - 1.0, 0, 1)
    rows = ["t,x,y,z,qw,qx,qy,qz"] + [f"{a},{0.0},{b},{c},1,0,0,0" for a, b, c in zip(t, y, z)]
    f = tmp_path / "track.csv"
    f.write_text("\n".join(rows) + "\n")
    traj = load_finger_trajectory(f, model.controller.rate)
    assert traj[1].shape[0] == pytest.approx(1.9875 * model.controller.rate, abs=2)
    res = run_surface_demo(model, trajectory=traj)
    # sliding at the end: 1 N normal rendered, its friction beside it, scaled into what the motors hold together
    assert res.rendered[-1, 2] > 0.9 and res.desired[-1, 2] > 0.3 and np.all(np.isfinite(res.achieved))
    # no spike: per tick the rendered force changes by at most stiffness × finger step, plus the drop from the
    # static to the dynamic cone when the contact starts to slip, (μs − μd) F_n
    step = np.max(np.linalg.norm(np.diff(traj[1], axis=0), axis=1))
    slip_drop = (2.0 - 1.8) * np.max(res.rendered[:, 2])
    assert np.max(np.abs(np.diff(res.rendered[:, :3], axis=0))) <= 500.0 * step * 3 + slip_drop * 1.01


@pytest.mark.parametrize(
    "rows, fragment",
    [
        (["0,0,0,0.02,1,0,0,0", "0,0,0,0.02,1,0,0,0"], "repeated time stamp"),
        (["0.1,0,0,0.02,1,0,0,0", "0.05,0,0,0.02,1,0,0,0"], "goes backward"),
        (["0,0,0,0.02,1,0,0,0", "0.5,0,0,0.02,1,0,0,0"], "gap of 0.500 s"),
        (["0,0,0,0.02,0,0,0,0", "0.01,0,0,0.02,1,0,0,0"], "zero quaternion"),
        (["0,0,0,nan,1,0,0,0", "0.01,0,0,0.02,1,0,0,0"], "finite"),
        (["0,0,0,0.02,1,0,0"], "expected 8 values"),
    ],
)
def test_bad_tracker_files(model, tmp_path, rows, fragment):
    from origami_haptics.experiments.demos import load_finger_trajectory

    f = tmp_path / "bad.csv"
    f.write_text("\n".join(rows) + "\n")
    with pytest.raises(ValueError, match=fragment):
        load_finger_trajectory(f, model.controller.rate)


def test_gaps_can_be_bridged(model, tmp_path):
    from origami_haptics.experiments.demos import load_finger_trajectory

    f = tmp_path / "gap.csv"
    f.write_text("0,0,0,0.02,1,0,0,0\n0.5,0,0.01,0.02,1,0,0,0\n")
    t, pos, R = load_finger_trajectory(f, 100.0, allow_gaps=True)
    assert np.all(np.diff(pos[:, 1]) >= 0) and np.max(np.diff(pos[:, 1])) < 0.0003


def test_mesh_renders_like_the_analytic_box(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    from origami_haptics.haptics.rendering import Mesh

    tm = trimesh.creation.box(extents=(0.06, 0.06, 0.04))
    tm.apply_translation([0, 0, -0.02])
    path = tmp_path / "block.stl"
    tm.export(path)
    mesh = Mesh.load(path, MAT)  # loaded by the mesh library, not parsed here
    box = Box((0, 0, -0.02), (0.03, 0.03, 0.02), material=MAT)
    fm = FingerContact(Scene((mesh,)), [0.0, 0.0, 0.02])
    fb = FingerContact(Scene((box,)), [0.0, 0.0, 0.02])
    path_pts = [[0.01, 0, z] for z in np.linspace(0.02, 0.005, 8)] + [[0.01, y, 0.005] for y in np.linspace(0, 0.01, 8)]
    for x in path_pts:
        a, b = fm.update(x), fb.update(x)
        assert a.force == pytest.approx(b.force, abs=1e-6)
    # over the edge of the top face: outside the mesh and inside the friction cone at every tick
    for k in range(8):
        a = fm.update([0.028 + 0.002 * k, 0.0, 0.004])
        d, _, _ = fm.scene.nearest(a.proxy)
        assert d >= R8 - 1e-7
        if a.in_contact and a.normal_force > 0:
            assert a.tangential_force <= MAT.static_friction * a.normal_force * (1 + 1e-6)
    from origami_haptics.haptics.rendering import load_scene

    scene_file = tmp_path / "scene.toml"
    scene_file.write_text('[[objects]]\ntype = "mesh"\nfile = "block.stl"\nstiffness = 500.0\n')
    assert isinstance(load_scene(scene_file).objects[0], Mesh)
    open_mesh = trimesh.Trimesh(tm.vertices, tm.faces[:-1])
    bad = tmp_path / "open.stl"
    open_mesh.export(bad)
    with pytest.raises(ValueError, match="not closed"):
        Mesh.load(bad)


def test_frames_files_and_the_tracker_to_world_chain(tmp_path):
    from origami_haptics.haptics.frames import FingerFrames, Transform, load_frames

    f = tmp_path / "frames.toml"
    f.write_text("[world_from_tracker]\nrotation = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]\ntranslation = [0.1, 0, 0]\n"
                 "[sensor_from_fingertip]\ntranslation = [0, 0, -0.01]\n")
    fr = load_frames(f)
    R_s = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    p, R = fr.fingertip_in_world(np.array([0.02, 0.0, 0.0]), R_s)
    ref = fr.world_from_fingertip(Transform(R_s, np.array([0.02, 0.0, 0.0])))  # the validated chain
    assert np.allclose(p, ref.t) and np.allclose(R, ref.R)
    assert isinstance(FingerFrames(), FingerFrames)
    for text, words in (("[world_from_trackr]\n", "unknown table"),
                        ("[world_from_tracker]\nrotation = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]\n", "determinant"),
                        ("[world_from_tracker]\ntranslation = [0, 0]\n", "translation must be 3"),
                        ("[world_from_tracker\n", "not a valid TOML")):
        f.write_text(text)
        with pytest.raises(ValueError, match=words):
            load_frames(f)
