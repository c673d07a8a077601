"""Batched IK and the fused reach test over many designs (mechanism/_batch_ik.py) against the per-design paths, and
the batched design evaluation against the reference one (issue 17)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import origami_haptics as oh
from origami_haptics.design import evaluate as de
from origami_haptics.design import space as ds
from origami_haptics.errors import ModelError
from origami_haptics.mechanism._batch_ik import ik_many, reach_many
from origami_haptics.workspace.convergence import theta_axis_for
from origami_haptics.workspace.poses import evaluate_poses

SPACE = ds.DesignSpace.default()
LO, HI = SPACE.bounds()
# rough enough that some poses of every design are out of reach, within or beyond its leg limits
POSE_LO = np.array([-0.03, -0.03, -0.06, -0.8])
POSE_HI = np.array([0.03, 0.03, 0.0, 0.8])


def design_models(unit: list[list[float]]) -> tuple[list, list]:
    """Compiled models (and their design settings) of the default space at unit-cube points; infeasible ones left out."""
    models, cfgs = [], []
    for u in unit:
        v = SPACE.values(LO + np.asarray(u) * (HI - LO))
        try:
            model, extra = ds.apply_design(SPACE, v)
            model = de.compile_design(de._place_home(model))
        except ModelError:
            continue
        models.append(model)
        cfgs.append(de.design_analysis_settings(SPACE, extra))
    return models, cfgs


unit_designs = st.lists(st.lists(st.floats(0.0, 1.0), min_size=len(LO), max_size=len(LO)), min_size=1, max_size=4)


@settings(max_examples=25)
@given(unit=unit_designs, seed=st.integers(0, 2**32 - 1), limits=st.booleans())
def test_batched_ik_equals_per_design_ik(unit, seed, limits):
    models, _ = design_models(unit)
    if not models:
        return
    rng = np.random.default_rng(seed)
    poses = POSE_LO + rng.random((len(models), 200, 4)) * (POSE_HI - POSE_LO)
    # a reachable pose (home) in every design, so that both outcomes are compared
    poses[:, 0] = [m.limits.home_pose for m in models]
    q, status = ik_many(models, poses, limits=limits)
    for d, m in enumerate(models):
        ref = oh.solve_ik(m, poses[d], limits=limits)
        np.testing.assert_array_equal(status[d], ref.status)
        np.testing.assert_array_equal(q[d], ref.q)  # NaN where a leg cannot reach, in both
        qq, reach = oh.ik(m, poses[d], limits=limits, return_mask=True)
        assert np.array_equal(np.all(status[d] == 0, axis=1), reach)
        assert reach[0] and not reach.all()


@settings(max_examples=15)
@given(unit=unit_designs)
def test_fused_reach_equals_evaluate_poses(unit):
    models, cfgs = design_models(unit)
    if not models:
        return
    ax = [np.linspace(-0.025, 0.025, 9), np.linspace(-0.025, 0.025, 9), np.linspace(-0.055, -0.002, 10)]
    pts = np.stack(np.meshgrid(*ax, indexing="ij"), axis=-1).reshape(-1, 3)
    ths = [theta_axis_for(c["rotation"], c["constraints"], c["theta_step"]).axis("theta") for c in cfgs]
    ths[0] = np.concatenate([ths[0], [0.7]])  # beyond the θ limits, and a θ count that differs between designs
    ok = reach_many(models, pts, ths, [c["constraints"].theta_limits for c in cfgs])
    for d, (m, c, th) in enumerate(zip(models, cfgs, ths)):
        poses = np.concatenate([np.repeat(pts, th.size, axis=0), np.tile(th, pts.shape[0])[:, None]], axis=1)
        ref = evaluate_poses(m, poses, c["constraints"], forces=False).ok.reshape(pts.shape[0], th.size)
        np.testing.assert_array_equal(ok[d, :, : th.size], ref)
        assert not ok[d, :, th.size:].any()
    assert not ok[0, :, -1].any()


def test_batched_chunk_equals_reference_rows():
    # the whole evaluation (batched coarse level, fused fine levels) gives the rows of the reference path
    req = dataclasses.replace(SPACE.requirement, step_mm=2.0, coarse_step_mm=8.0, theta_step_deg=5.0, verify_faces=4)
    sp = dataclasses.replace(SPACE, requirement=req)
    designs = sp.sample(ds.Sampling(n=10, seed=5), include_paper=True)
    designs.append({**sp.paper_values(), "geometry.rod_length": -0.01})  # infeasible, in the same chunk
    fast, ref = de.evaluate_chunk(sp, designs), de.evaluate_chunk(sp, designs, batched=False)
    assert {r["status"] for r in fast} >= {"ok", "invalid_model"}
    for a, b in zip(fast, ref):
        for k, va in a.items():
            if k == "seconds":
                continue
            vb = b[k]
            assert (math.isnan(va) and math.isnan(vb)) if isinstance(va, float) and math.isnan(va) else va == vb, k
    one = de.evaluate_design(sp, designs[3])  # a chunk of one: the same row
    assert {k: v for k, v in one.items() if k != "seconds"} == {k: v for k, v in fast[3].items() if k != "seconds"}
