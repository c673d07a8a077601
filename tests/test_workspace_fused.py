"""The box search's default pass/fail test (the fused reach kernel, with early exits for a "range" requirement)
against evaluate_poses, the reference: the same sets and boxes at every level, on the paper's device and a
re-dimensioned one, and the work it reports is the work it did."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import origami_haptics as oh
from origami_haptics.workspace import convergence as cv
from origami_haptics.workspace.grid import Constraints, RotationRequirement
from origami_haptics.workspace.poses import evaluate_poses

_DEG = math.pi / 180


def _reference(model, constraints):
    def test(p, t):
        poses = np.concatenate([np.repeat(p, t.size, axis=0), np.tile(t, p.shape[0])[:, None]], axis=1)
        return evaluate_poses(model, poses, constraints, forces=False).ok.reshape(p.shape[0], t.size)

    return test


def _levels(model, constraints, rotation, pose_test=None):
    return list(cv.coarse_to_fine(model, 0.001, coarse_step=0.004, constraints=constraints, rotation=rotation,
                                  verify=False, pose_test=pose_test))


def _longer_rods():
    m = oh.default_model()
    return dataclasses.replace(m, geometry=dataclasses.replace(m.geometry, rod_length=m.geometry.rod_length * 1.15))


@pytest.mark.parametrize("rotation", [RotationRequirement(),  # "total": some 20° interval
                                      RotationRequirement(mode="range", low=-10 * _DEG, high=10 * _DEG)],
                         ids=["total", "range"])
@pytest.mark.parametrize("which", ["paper", "longer rods"])
def test_the_default_test_finds_what_evaluate_poses_finds_at_every_level(rotation, which):
    model = oh.default_model() if which == "paper" else _longer_rods()
    c = Constraints()
    assert cv.fused_reach_applies(model, c)
    fast, ref = _levels(model, c, rotation), _levels(model, c, rotation, _reference(model, c))
    assert len(fast) == len(ref) == 3  # 4, 2 and 1 mm
    for a, b in zip(fast, ref):
        np.testing.assert_array_equal(a.mask, b.mask)
        assert a.box == b.box and a.origin == b.origin
        if rotation.mode == "range" and a.step < 0.004:  # early exits: never more work, here less
            assert 0 < a.poses_evaluated < b.poses_evaluated
        else:
            assert a.poses_evaluated == b.poses_evaluated


@settings(max_examples=15)
@given(seed=st.integers(0, 2**32 - 1), n_theta=st.integers(1, 9), lim=st.floats(5.0, 40.0))
def test_the_fused_test_is_evaluate_poses_pose_by_pose_and_the_early_exit_decides_as_all(seed, n_theta, lim):
    model = oh.default_model()
    c = Constraints(theta_limits=(-lim * _DEG, lim * _DEG))
    rng = np.random.default_rng(seed)
    pts = np.column_stack([rng.uniform(-0.015, 0.015, 300), rng.uniform(-0.015, 0.015, 300),
                           rng.uniform(-0.035, -0.008, 300)])
    th = np.sort(rng.uniform(-45, 45, n_theta)) * _DEG
    ref = _reference(model, c)(pts, th)
    full = cv.FusedReachTest(model, c.theta_limits)
    np.testing.assert_array_equal(full(pts, th), ref)
    assert full.evaluated == ref.size
    early = cv.FusedReachTest(model, c.theta_limits, early_exit=True)
    got = early(pts, th)
    np.testing.assert_array_equal(np.all(got, axis=1), np.all(ref, axis=1))
    assert not np.any(got & ~ref)  # what it says passes, passes
    assert early.evaluated <= ref.size


def test_constraints_the_kernel_does_not_test_keep_evaluate_poses():
    model = oh.default_model()
    assert not cv.fused_reach_applies(model, Constraints(max_condition=20.0))
    assert not cv.fused_reach_applies(model, Constraints(min_force=0.5))
    assert not cv.fused_reach_applies(model, Constraints(leg_limits=False))
    assert not cv.fused_reach_applies(model, Constraints(motor_angle_window=(0.0, 1.0)))
    amplified = dataclasses.replace(model, geometry=dataclasses.replace(model.geometry, rotation_amplification=2.0))
    assert not cv.fused_reach_applies(amplified, Constraints())  # the kernel compares θ, evaluate_poses θ / r
    assert cv.fused_reach_applies(model, Constraints(theta_limits=None))
