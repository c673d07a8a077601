"""The mechanism's public API after the split, the exception module, and the statics chain that passes q and J on
instead of re-solving. (The kernels' layout by topic is checked in tests/test_layout.py.)"""

import importlib
import inspect
import pkgutil

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import origami_haptics as oh
import origami_haptics.errors as errors
import origami_haptics.mechanism as mech
from origami_haptics.mechanism import kinematics

from .conftest import mm_deg, working_poses


def test_every_top_level_name_resolves():
    for name in oh.__all__:
        assert getattr(oh, name) is not None, name


def test_mechanism_exports_its_api_and_kinematics_reexports_the_same_objects():
    for name in mech.__all__:
        assert getattr(mech, name) is not None, name
    for name in kinematics.__all__:
        assert getattr(kinematics, name) is getattr(mech, name), name
    for name in ("ik", "fk", "fk_all", "jacobian", "FKTracker", "motor_currents", "current_demand"):
        assert getattr(oh, name) is getattr(mech, name)


def _package_classes():
    for info in pkgutil.walk_packages(oh.__path__, "origami_haptics."):
        mod = importlib.import_module(info.name)
        for _, obj in inspect.getmembers(mod, inspect.isclass):
            # errors are Exceptions; a BaseException that is not one is a control-flow signal like KeyboardInterrupt
            # (the CLI's SIGTERM before the loop runs), which must not be caught by `except Exception` on its way out
            if issubclass(obj, Exception) and obj.__module__.startswith("origami_haptics"):
                yield info.name, obj


def test_every_exception_class_lives_in_errors_and_derives_from_the_root():
    for where, cls in _package_classes():
        assert cls.__module__ == "origami_haptics.errors", f"{cls.__name__} defined in {cls.__module__}"
        assert issubclass(cls, errors.OrigamiHapticsError), cls.__name__
        assert cls.__name__ in errors.__all__, cls.__name__


def test_old_exception_imports_keep_working():
    from origami_haptics._util.vendor import VendorLibraryError
    from origami_haptics.device.calibration import CalibrationError, HomingError
    from origami_haptics.device.device import DeviceStateError
    from origami_haptics.device.runlog import LogError
    from origami_haptics.device.s826 import S826_ERRORS, DaqError
    from origami_haptics.device.trackers import TrackerError

    assert issubclass(LogError, OSError) and issubclass(LogError, errors.OrigamiHapticsError)
    assert CalibrationError is errors.CalibrationError and HomingError is errors.HomingError
    assert DeviceStateError is errors.DeviceStateError and TrackerError is errors.TrackerError
    assert VendorLibraryError is errors.VendorLibraryError and DaqError is errors.DaqError
    assert "S826_ERR_BOARD" in str(DaqError("S826_SystemOpen", (), -1)) and DaqError.code_tables["S826_"] is S826_ERRORS
    assert not hasattr(errors, "S826_ERRORS")  # the board's table lives beside its driver, not in the bottom layer


@given(working_poses)
def test_motor_currents_equal_the_chain_of_public_functions(model, pose):
    # motor_currents now finds q, J and dψ/dq once; the result must equal the textbook chain built from the public
    # pieces: i = (Jᵀ w) / (dψ/dq) / (N η k_t) when motoring.
    q, ok = oh.ik(model, pose, limits=False, mode=False, return_mask=True)
    if not ok:
        return
    w = np.array([0.3, -0.2, 1.0, 0.002])
    J = oh.jacobian(model, pose)
    rate = oh.motor_angle_rate(model, q)
    g = model.gearhead
    expect = (J.T @ w) / rate / (g.ratio * g.efficiency * model.motor.torque_constant)
    assert np.allclose(oh.motor_currents(model, pose, w), expect, rtol=1e-12, atol=0)
    back = (J.T @ w) / rate / (g.ratio / g.efficiency * model.motor.torque_constant)
    assert np.allclose(oh.motor_currents(model, pose, w, power_flow="backdriving"), back, rtol=1e-12, atol=0)
    assert np.allclose(oh.motor_torques(model, pose, w, q=q), expect * model.motor.torque_constant, rtol=1e-12)
    assert np.allclose(mech.output_torques(model, pose, w), (J.T @ w) / rate, rtol=1e-12)
    assert np.allclose(oh.joint_torques(model, pose, w), J.T @ w, rtol=1e-12)


def test_statics_broadcast_over_batches(model):
    poses = np.array([mm_deg(0, 0, -23.5, 0), mm_deg(2, -1, -21, 10), mm_deg(-3, 2, -26, -15)])
    w = np.array([[0.0, 0.0, 1.0, 0.0], [0.5, 0.0, 0.2, 0.0], [0.0, -0.4, 1.5, 0.001]])
    batch = oh.motor_currents(model, poses, w)
    one = np.array([oh.motor_currents(model, p, ww) for p, ww in zip(poses, w)])
    assert batch.shape == (3, 4) and np.allclose(batch, one, rtol=1e-13)
    # one pose, many wrenches
    many = oh.motor_currents(model, poses[0], w)
    assert np.allclose(many, [oh.motor_currents(model, poses[0], ww) for ww in w], rtol=1e-13)
    back = oh.wrench_from_currents(model, poses, batch)
    assert np.allclose(back, w, atol=1e-12)


def test_current_demand_flags_the_amplifier_limit(model):
    neutral = model.limits.neutral_pose
    big = oh.current_demand(model, neutral, [0.0, 0.0, 100.0, 0.0])
    assert big.any_saturated and big.saturated.all() and big.limit == model.amplifier.current_limit
    assert np.all(np.abs(big.currents) > 1.0)  # several ampere asked of a 0.1 A amplifier: flagged, not hidden
    small = oh.current_demand(model, neutral, [0.0, 0.0, 0.05, 0.0])
    assert not small.any_saturated and np.all(small.utilisation < 1)
    assert np.array_equal(small.currents, oh.motor_currents(model, neutral, [0.0, 0.0, 0.05, 0.0]))
    # the flag is per leg, exactly where |i| passes the limit
    w = np.array([[0.0, 0.0, s, 0.0] for s in np.linspace(0.1, 3.0, 30)])
    d = oh.current_demand(model, np.broadcast_to(neutral, w.shape), w)
    assert np.array_equal(d.saturated, np.abs(d.currents) > model.amplifier.current_limit)
    assert d.saturated.any() and not d.saturated.all()
    assert d.to_dict()["any_saturated"] is True and d.to_dict()["limit_A"] == model.amplifier.current_limit


def test_result_objects_have_to_dict(model):
    q = oh.ik(model, mm_deg(2, -1.5, -21, 10))
    sols = oh.fk_all_batch(model, q)
    dd = sols.to_dict()
    assert dd["count"] == 2 and len(dd["solutions"]) == 2 and abs(dd["solutions"][1]["z_mm"] + 3.95) < 0.01
    import json

    d = oh.solve_ik(model, [mm_deg(0, 0, -40, 0), mm_deg(0, 0, -21, 0)]).to_dict()
    assert d["reachable"] == [False, True] and d["status"][0][0] == "OUT_OF_REACH" and d["q_deg"][0][0] is None
    assert abs(d["q_deg"][1][0] - 45.697555) < 1e-5 and json.dumps(d)
    sm = oh.singularity_measures(model, mm_deg(0, 0, -23.5, 0)).to_dict()
    # Hadamard: each normalised row is a unit rod direction plus a θ entry of at most 1, so |det| ≤ (√2)⁴ = 4
    assert sm["condition"] > 1 and 0 < abs(sm["det_A"]) <= 4


def test_motor_targets_match_ik_and_project_onto_the_allowed_set(model):
    neutral = np.array(model.limits.neutral_pose)
    half = np.array([0.0035, 0.0045, 0.0035, np.radians(30)])
    mt = mech.MotorTargets(model, neutral - half, neutral + half)
    inside = mm_deg(1, -1, -22, 5)
    assert np.allclose(mt(inside), oh.motor_angles(model, oh.ik(model, inside)), atol=1e-12) and mt.projected == 0
    outside = mm_deg(9, 0, -23.5, 0)  # beyond the box in x: clipped to its face, then still reachable
    psi = mt(outside)
    got = oh.fk(model, oh.leg_angles(model, psi))
    assert mt.projected == 1 and np.all(got <= neutral + half + 1e-9) and np.all(got >= neutral - half - 1e-9)
    assert abs(got[0] - (neutral[0] + half[0])) < 1e-9 and np.allclose(got[1:], neutral[1:], atol=1e-9)
    with pytest.raises(oh.InputError, match="millimetres"):
        mt([0.0, 0.0, -23.5, 0.0])
    with pytest.raises(oh.InputError, match="exceeds"):
        mech.MotorTargets(model, neutral + half, neutral - half)


def test_encoder_pose_round_trip(model):
    home = np.array(model.limits.home_pose)
    zero = oh.motor_angles(model, oh.ik(model, home))
    zc = np.array([100.0, -50.0, 0.0, 7.0])
    enc = mech.EncoderPose(model, zero, zc, home)
    per = 2 * np.pi / (model.encoder.counts_per_turn * model.gearhead.ratio)
    for target in (mm_deg(0.5, 0, -30, 1), mm_deg(1, -1, -27, 4), mm_deg(2, -1.5, -21, 10)):
        counts = zc + (oh.motor_angles(model, oh.ik(model, target)) - zero) / per
        assert np.allclose(enc.update(counts), target, atol=1e-10)
    # a jump Newton cannot follow from the last pose falls back to the polynomial and still lands on the pose
    far = mm_deg(-4, 5, -25, -20)
    counts = zc + (oh.motor_angles(model, oh.ik(model, far)) - zero) / per
    assert np.allclose(enc.update(counts), far, atol=1e-10)
    with pytest.raises(oh.TransmissionError):
        enc.update(zc + 1.7 / per)  # ψ ≈ 180°, outside the four-bars' motor range (about −140° to 146°)


def test_rad_per_count_is_derived_from_the_encoder_and_gearhead(model):
    # docs/device-facts.md §3: 128 counts per turn × 4 (quadrature) per motor turn, through the 57.385:1 gearhead
    from origami_haptics.mechanism.compiled import compiled

    assert compiled(model).rad_per_count == pytest.approx(2 * np.pi / (128 * 4 * 57.385), rel=1e-12)


def test_real_time_forms_give_the_checked_results_and_status_codes(model):
    """MotorTargets.into / EncoderPose.step (what the haptic pipeline calls every tick) agree with the checked
    __call__ / update, report a projection, a fallback and a fault as codes, and never move the pose on a fault."""
    neutral = np.array(model.limits.neutral_pose)
    half = np.array([0.0035, 0.0045, 0.0035, np.radians(30)])
    mt = mech.MotorTargets(model, neutral - half, neutral + half)
    out = np.empty(4)
    for pose, code in ((mm_deg(1, -1, -22, 5), 0), (mm_deg(9, 0, -23.5, 0), 1)):
        assert mt.into(pose, out) == code
        np.testing.assert_array_equal(out, mt(pose))
    # ±inf corners: reachability alone (the pipeline's way in from the fixture, outside the software box)
    free = mech.MotorTargets(model, [-np.inf] * 4, [np.inf] * 4)
    far = mm_deg(9, 0, -23.5, 0)
    assert free.into(far, out) == 0
    np.testing.assert_allclose(out, oh.motor_angles(model, oh.ik(model, far)), atol=1e-12)
    with pytest.raises(oh.InputError, match="four numbers"):
        mech.MotorTargets(model, [np.nan, 0, 0, 0], [np.inf] * 4)

    home = np.array(model.limits.home_pose)
    zero = oh.motor_angles(model, oh.ik(model, home))
    zc = np.array([10.0, 0.0, -3.0, 0.0])
    per = 2 * np.pi / (model.encoder.counts_per_turn * model.gearhead.ratio)
    enc = mech.EncoderPose(model, zero, zc, home)
    ref = mech.EncoderPose(model, zero, zc, home)

    def counts(p):
        return np.round(zc + (oh.motor_angles(model, oh.ik(model, p)) - zero) / per).astype(np.int64)

    near, target = mm_deg(0.5, 0, -30, 1), mm_deg(2, -1.5, -21, 10)
    assert enc.step(counts(near)) == 1
    np.testing.assert_array_equal(enc.pose, ref.update(counts(near)))
    enc.pose[:] = mm_deg(8, 8, -14, 40)  # a stale last pose Newton cannot start from: the polynomial nearest it
    assert enc.step(counts(target)) == 0 and enc.fallbacks == 1
    np.testing.assert_allclose(enc.pose, target, atol=2e-4)  # the counts are rounded: µm in x, y, z, 0.1 mrad in θ
    last = enc.pose.copy()
    assert enc.step((zc + 1.7 / per).astype(np.int64)) == -1  # ψ ≈ 180°: no four-bar there
    np.testing.assert_array_equal(enc.pose, last)


def _reference_projection(model, low, high, neutral, poses):
    """The projection written out with the checked batched IK (independent of the compiled kernel)."""
    p = np.clip(poses, low, high)
    ok = oh.solve_ik(model, p).reachable
    seg = p[~ok] - neutral
    lo, hi = np.zeros(len(seg)), np.ones(len(seg))
    for _ in range(40):
        mid = (lo + hi) / 2
        reach = oh.solve_ik(model, neutral + mid[:, None] * seg).reachable
        lo, hi = np.where(reach, mid, lo), np.where(reach, hi, mid)
    out = p.copy()
    out[~ok] = neutral + lo[:, None] * seg
    return out


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_the_one_projection_equals_bisection_with_the_checked_ik(model, seed):
    rng = np.random.default_rng(seed)
    neutral = np.array(model.limits.neutral_pose)
    half = np.array([0.0035, 0.0045, 0.0035, np.radians(30)])
    poses = neutral + rng.uniform(-3, 3, (64, 4)) * half  # most outside the box, some outside the workspace
    mt = mech.MotorTargets(model, neutral - half, neutral + half)
    got = mt.project(poses)
    np.testing.assert_allclose(got, _reference_projection(model, neutral - half, neutral + half, neutral, poses),
                               atol=1e-9)
    assert np.all(oh.solve_ik(model, got).reachable)
    inside = neutral + rng.uniform(-0.5, 0.5, (8, 4)) * half
    np.testing.assert_array_equal(mt.project(inside), inside)  # an allowed pose is not moved
