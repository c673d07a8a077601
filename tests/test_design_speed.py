"""The fast design evaluation (issue 24, item 8) gives today's numbers: the rows of a fixed set of designs at the
default 1 mm grid as the code before it computed them, the fast path against the reference path on random designs,
and the two parts it rests on (the early-exit reach test, the κ bound and speed-norm estimate)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_haptics.design import evaluate as de
from origami_haptics.design import space as ds
from origami_haptics.design._bounds import estimate_from_system
from origami_haptics.mechanism._batch_ik import reach_many

SPACE = ds.DesignSpace.default()
LO, HI = SPACE.bounds()
REF = json.loads((Path(__file__).parent / "design_reference_rows_1mm.json").read_text(encoding="utf-8"))


def same(a: object, b: object) -> bool:
    return (isinstance(a, float) and math.isnan(a) and isinstance(b, float) and math.isnan(b)) or a == b


def test_rows_at_1mm_equal_those_of_the_code_before_the_fast_path():
    # 12 of the 33 designs of tests/design_reference_rows_1mm.json (the paper's, beyond the θ limit; one without a
    # box; ten with a box), written by commit 7f9b4a8 at the default requirement (1 mm searched from 4 mm, ±45°):
    # every field bit for bit (the benchmark times all 33)
    assert REF["commit"] == "7f9b4a8"
    idx = list(range(12))
    rows = de.evaluate_chunk(SPACE, [REF["designs"][i] for i in idx])
    assert {r["status"] for r in rows} == {"ok", "rotation", "no_box"}
    for i, got in zip(idx, rows):
        want = REF["rows"][i]
        assert set(want) == set(got) - {"seconds"}
        for k, v in want.items():
            assert same(got[k], v), (want["design_id"], k, got[k], v)


COARSE = dataclasses.replace(SPACE.requirement, step_mm=2.0, coarse_step_mm=4.0, theta_step_deg=5.0, verify_faces=4)


@settings(max_examples=8, deadline=None)
@given(unit=st.lists(st.lists(st.floats(0.0, 1.0), min_size=len(LO), max_size=len(LO)), min_size=1, max_size=3),
       rotation=st.sampled_from([30.0, 45.0, 60.0]))
def test_fast_path_equals_reference_path_on_random_designs(unit, rotation):
    sp = dataclasses.replace(SPACE, requirement=dataclasses.replace(COARSE, rotation_deg=rotation))
    designs = [sp.values(LO + np.asarray(u) * (HI - LO)) for u in unit]
    fast, ref = de.evaluate_chunk(sp, designs), de.evaluate_chunk(sp, designs, batched=False)
    for a, b in zip(fast, ref):
        for k, v in a.items():
            if k != "seconds":
                assert same(v, b[k]), (a["design_id"], k, v, b[k])


def test_early_exit_reach_test_decides_every_position_as_the_full_test():
    model, _ = ds.apply_design(SPACE, SPACE.paper_values())
    model = de.compile_design(de._place_home(model))
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(-0.02, 0.02, 400), rng.uniform(-0.02, 0.02, 400), rng.uniform(-0.05, -0.005, 400)])
    pts[0] = model.limits.home_pose[:3]
    tl = (-math.radians(30), math.radians(30))
    for th in (np.radians(np.linspace(-25, 25, 11)), np.radians([-40.0, 0.0]), np.radians([10.0])):
        full = reach_many([model], pts, [th], [tl])[0, :, : th.size]
        fast = de._until_first_failure(model, tl)(pts, th)
        np.testing.assert_array_equal(np.all(fast, axis=1), np.all(full, axis=1))
        assert not np.any(fast & ~full)  # what it says passes, passes
    assert 0 < np.all(full, axis=1).sum() < pts.shape[0]  # the last case, both outcomes


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), spread=st.floats(0.0, 3.0))
def test_condition_bound_and_estimates_from_the_loop_closure_system(seed, spread):
    from origami_haptics.mechanism import _singularity_kernels as K

    rng = np.random.default_rng(seed)
    n = 64
    A = rng.normal(size=(n, 4, 4)) * 10.0 ** rng.uniform(-spread, 0.0, size=(n, 1, 4))
    B = rng.uniform(0.2, 2.0, size=(n, 4)) * rng.choice([-1.0, 1.0], size=(n, 4)) * 0.02
    B[0, 1] = 0.0  # a leg at a serial singularity: inf, not a bound
    A[1, :, 2] = 0.0  # A singular (a parallel singularity)
    scale = np.array([1.0, 1.0, 1.0, 0.012])
    rate = rng.uniform(0.2, 3.0, size=(n, 4))
    J, bound, norm = np.zeros((n, 4, 4)), np.empty(n), np.empty(n)
    estimate_from_system(A, B, scale, rate, J, bound, norm)
    assert np.all(np.isinf(bound[:2])) and np.all(np.isinf(norm[:2]))
    Jx = np.linalg.solve(A[2:], B[2:, :, None] * np.eye(4))  # dp/dq = A⁻¹ diag(B)
    kappa = np.empty(n - 2)
    K.condition_into(Jx, scale, kappa)
    ok = bound[2:] < de._MAX_ESTIMATED_CONDITION  # where the fast path uses the bound
    r = bound[2:][ok] / kappa[ok]
    # the fast path's rule: no pose whose bound, with the slack, is below its κ (as the Jacobi computes it) is skipped
    assert np.all(r * (1 + de._ESTIMATE_SLACK) >= 1) and np.all(r <= 2 * (1 + 1e-9))
    np.testing.assert_allclose(J[2:][ok], Jx[ok], rtol=1e-9, atol=1e-12 * np.abs(Jx[ok]).max())
    want = np.max(np.linalg.norm(np.linalg.inv(Jx / rate[2:, None, :])[:, :, :3], axis=2), axis=1)
    np.testing.assert_allclose(norm[2:][ok], want[ok], rtol=1e-9)


def test_a_box_beyond_the_estimates_limit_takes_the_reference_path(monkeypatch):
    # the fallback of the fast path (a singular pose or a huge κ in the box): forced for every box, the same rows
    sp = dataclasses.replace(SPACE, requirement=COARSE)
    designs = [REF["designs"][i] for i in (1, 3, 4)]
    fast = de.evaluate_chunk(sp, designs)
    calls = []
    reference = de._box_objectives
    monkeypatch.setattr(de, "_box_objectives", lambda *a: calls.append(1) or reference(*a))
    monkeypatch.setattr(de, "_MAX_ESTIMATED_CONDITION", 0.0)
    forced = de.evaluate_chunk(sp, designs)
    assert len(calls) == sum(r["status"] == "ok" for r in fast) >= 2
    for a, b in zip(fast, forced):
        assert all(same(v, b[k]) for k, v in a.items() if k != "seconds"), a["design_id"]
