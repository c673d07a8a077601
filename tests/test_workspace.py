"""Workspace analysis: reported sets are really reachable, the box is inside, forces match brute force."""

import dataclasses
import json
import math

import numpy as np
import pytest

import origami_haptics as oh
from origami_haptics.workspace import analysis as ws
from origami_haptics.cli.main import main
from origami_haptics.mechanism.statics import leg_torque_limits

D = math.pi / 180
COARSE = ws.GridSpec.from_steps(2.0, 5.0)


@pytest.fixture(scope="module")
def coarse(model):
    return ws.analyse_workspace(model, COARSE)


def _grid_poses(grid):
    return ws._grid_poses(grid).reshape(grid.shape + (4,))


def test_every_reported_pose_passes_ik_within_limits(model, coarse):
    poses = _grid_poses(COARSE)[coarse.ok]
    assert poses.shape[0] > 1000
    q = oh.ik(model, poses)  # raises if any is unreachable, outside the limits or beyond the singularity
    assert np.all((q >= model.limits.leg_angle_min) & (q <= model.limits.leg_angle_max))
    assert np.all(np.abs(poses[:, 3]) <= 30 * D + 1e-9)
    oh.motor_angles(model, q)  # the four-bar closes at every one


def test_grid_neighbours_just_outside_fail(model, coarse):
    # Every failing grid neighbour of a passing pose, rejected for reach, mode or limits, is refused by IK.
    ok = coarse.ok
    poses = _grid_poses(COARSE)
    bits = ws._BIT["reach"] | ws._BIT["mode"] | ws._BIT["leg_limits"]
    checked = 0
    for axis in range(4):
        for shift in (1, -1):
            nb_ok = np.roll(ok, shift, axis)
            edge = ~ok & nb_ok & ((coarse.failed & bits) != 0)
            # roll wraps around: drop the wrapped layer
            sl = [slice(None)] * 4
            sl[axis] = 0 if shift == 1 else -1
            edge[tuple(sl)] = False
            for p in poses[edge][:50]:
                with pytest.raises(oh.UnreachableError):
                    oh.ik(model, p)
                checked += 1
    assert checked > 100


def test_box_is_inside_the_set_off_the_grid(model, coarse):
    box = coarse.box
    assert box is not None and box.verified
    pts = np.vstack([box.corners(), box.face_points(15)])
    # every point reaches a total rotation of 60°, checked at 1° steps (much finer than the grid)
    th = np.arange(-30, 30.5, 1.0) * D
    poses = np.concatenate([np.repeat(pts, th.size, 0), np.tile(th, pts.shape[0])[:, None]], axis=1)
    ev = ws.evaluate_poses(model, poses, coarse.constraints)
    assert np.all(ev.ok)


def test_force_capability_matches_brute_force(model):
    poses = np.array([[0, 0, -0.0235, 0], [0.003, -0.002, -0.025, 10 * D], [-0.004, 0.004, -0.02, -20 * D]])
    ev = ws.evaluate_poses(model, poses)
    rng = np.random.default_rng(3)
    u = rng.normal(size=(20000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    for p, f in zip(poses, ev.forces):
        J = oh.jacobian(model, p)
        tau = leg_torque_limits(model, oh.ik(model, p))[-1]  # combined
        brute = np.min(tau / np.abs(u @ J[:3, :]), axis=1)
        assert f[ws.FORCE_COLUMNS.index("F_any")] == pytest.approx(brute.min(), rel=2e-2)
        assert f[ws.FORCE_COLUMNS.index("F_any")] <= brute.min() * (1 + 1e-6)
        ez = np.min(tau / np.abs(J[2, :]))
        assert f[ws.FORCE_COLUMNS.index("F+z")] == pytest.approx(ez, rel=1e-6)
        # agrees with the statics module's capability at the same pose
        cap = oh.force_capability(model, p)
        assert f[ws.FORCE_COLUMNS.index("F+y")] == pytest.approx(cap.directional_force[-1, 2], rel=1e-6)


def test_longer_legs_give_a_larger_workspace(model, coarse):
    # Paper Section V: "the size of the workspace can be increased by increasing the length of the legs".
    geom = dataclasses.replace(model.geometry, rod_length=0.017, arm_length=0.0195)
    longer = dataclasses.replace(model, geometry=geom)
    grid = ws.GridSpec.from_steps(2.0, 5.0, z=(-0.05, -0.004))
    small, bigger = ws.analyse_workspace(model, grid), ws.analyse_workspace(longer, grid)
    assert bigger.counts["passing"] > 1.2 * small.counts["passing"]
    for a in ("x", "y", "z"):
        assert np.ptp(bigger.extents[a]) >= np.ptp(small.extents[a])
    assert bigger.box.volume > small.box.volume


def test_each_constraint_is_reported(model):
    c = ws.Constraints(max_condition=5.0, min_force=0.8, min_torque=0.004)
    r = ws.analyse_workspace(model, COARSE, c)
    rej = r.counts["rejected_by"]
    assert rej["condition"] > 0 and rej["force"] > 0 and rej["theta"] > 0
    # a stricter set is a subset of the default one
    base = ws.analyse_workspace(model, COARSE)
    assert np.all(base.ok[r.ok])
    f = r.forces[r.ok]
    assert np.all(f[:, ws.FORCE_COLUMNS.index("F_any")] >= 0.8)
    assert np.all(f[:, ws.FORCE_COLUMNS.index("Mz+")] >= 0.004)


def test_neutral_pose_is_the_centre_of_the_default_box(model):
    # The model's neutral pose is derived from this analysis; this test fails if the two drift apart.
    r = ws.analyse_workspace(model)
    c = np.array(r.box.centre)
    assert np.allclose(c, model.limits.neutral_pose[:3], atol=0.5 * r.grid.step("x") + 1e-12)


def test_comparison_rows_name_the_paper_values(coarse):
    from origami_haptics.paper.workspace_compare import paper_comparison

    rows = paper_comparison(coarse)
    assert {r["paper"] for r in rows} >= {13.0, 12.0, 9.0, 30.0, 8.0, 10.0, 0.64}
    for r in rows:
        assert math.isfinite(r["model"]) and r["difference"] == pytest.approx(r["model"] - r["paper"])


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(x=(-0.02, 0.02, 0)), "count must be at least 2"),
        (dict(x=(-0.02, 0.02, 1.5)), "count must be an integer"),
        (dict(y=(0.02, -0.02, 10)), "low (0.02) must be below high"),
        (dict(z=(float("nan"), 0.0, 10)), "bounds must be finite"),
    ],
)
def test_bad_grids(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        ws.GridSpec(**kwargs)


@pytest.mark.parametrize("step", [0.0, -1.0, float("inf"), float("nan")])
def test_bad_steps(step):
    with pytest.raises(ValueError, match="step must be a finite number > 0"):
        ws.GridSpec.from_steps(step, 5.0)


def test_memory_is_estimated_before_work(model):
    with pytest.raises(ValueError, match="needs about .* GiB, more than"):
        ws.analyse_workspace(model, ws.GridSpec.from_steps(0.1, 0.5), memory_limit=2**30)


def test_contradictory_settings(model):
    with pytest.raises(ValueError, match="contradictory"):
        ws.analyse_workspace(model, COARSE, ws.Constraints(theta_limits=(-10 * D, 10 * D)))
    with pytest.raises(ValueError, match="contradictory"):
        ws.analyse_workspace(model, COARSE, ws.Constraints(theta_limits=(50 * D, 60 * D)))
    with pytest.raises(ValueError, match="does not cover the rotation range"):
        ws.analyse_workspace(model, ws.GridSpec.from_steps(2.0, 5.0, theta=(-20 * D, 20 * D)),
                             ws.Constraints(theta_limits=None), ws.RotationRequirement(mode="range"))
    with pytest.raises(ValueError, match="max_condition"):
        ws.Constraints(max_condition=0.5)
    with pytest.raises(ValueError, match="min_force"):
        ws.Constraints(min_force=-1.0)
    with pytest.raises(ValueError, match="empty"):
        ws.Constraints(theta_limits=(0.2, 0.1))


def test_cli_workspace(tmp_path, capsys):
    code = main(["workspace", "--step", "2", "--theta-step", "5", "--out", str(tmp_path), "--quiet", "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["box"]["verified_off_grid"] and data["paper_comparison"]
    assert (tmp_path / "workspace.json").exists() and (tmp_path / "workspace_3d.png").stat().st_size > 10000
    code = main(["workspace", "--step", "0", "--out", str(tmp_path), "--quiet"])
    assert code == 1 and "step must be a finite number > 0" in capsys.readouterr().err


def test_random_sampling_agrees_with_the_grid(model):
    # Over a region the device mostly fills, the passing fraction of random poses estimates the grid's.
    grid = ws.GridSpec.from_steps(1.0, 2.5, x=(-0.012, 0.012), y=(-0.012, 0.012), z=(-0.032, -0.012), theta=(-40 * D, 40 * D))
    ev_grid = ws.evaluate_poses(model, ws._grid_poses(grid))
    ev_rand = ws.evaluate_poses(model, ws.random_poses(grid, 100000, seed=1))
    # trapezoid weights: a grid point on a face of the box stands for half a cell along that axis
    w = np.ones(grid.shape)
    for axis, n in enumerate(grid.shape):
        edge = np.ones(n)
        edge[[0, -1]] = 0.5
        w = w * edge.reshape([-1 if i == axis else 1 for i in range(4)])
    frac_grid = np.sum(w * ev_grid.ok.reshape(grid.shape)) / np.sum(w)
    assert 0.1 < frac_grid < 0.9
    assert ev_rand.ok.mean() == pytest.approx(frac_grid, rel=0.05)
    with pytest.raises(ValueError, match="positive integer"):
        ws.random_poses(grid, 0)


# ------------------------------------------------------------------ coarse-to-fine box search and convergence (issue 13 §8)

from origami_haptics.workspace import convergence as cv  # noqa: E402


def test_fast_path_passes_the_same_poses(model):
    # forces=False skips the Jacobian where no constraint needs it: the pass/fail bits must not change
    poses = ws.random_poses(COARSE, 20000, seed=5)
    for c in (ws.Constraints(), ws.Constraints(max_condition=6.0, min_force=0.5)):
        a, b = ws.evaluate_poses(model, poses, c), ws.evaluate_poses(model, poses, c, forces=False)
        assert np.array_equal(a.ok, b.ok)
    assert np.isnan(ws.evaluate_poses(model, poses[:10], forces=False).forces).all()


def test_coarse_to_fine_box_equals_the_full_grid(model):
    # 4 mm -> 2 mm -> 1 mm on the default bounds finds the box of the full 1 mm analysis
    full = ws.analyse_workspace(model, ws.GridSpec.from_steps(1.0, 2.5))
    levels = list(cv.coarse_to_fine(model, 0.001, coarse_step=0.004))
    assert [lv.step for lv in levels] == pytest.approx([0.004, 0.002, 0.001])
    fine = levels[-1]
    assert np.allclose(fine.box.low, full.box.low, atol=1e-9) and np.allclose(fine.box.high, full.box.high, atol=1e-9)
    assert fine.poses_evaluated < fine.grid_poses / 3
    # the kept set is the full analysis's constant-orientation set, cell by cell
    ax = [full.grid.axis(a) for a in ("x", "y", "z")]
    i0 = [int(round((fine.origin[k] - ax[k][0]) / 0.001)) for k in range(3)]
    sub = full.oriented[i0[0]:i0[0] + fine.mask.shape[0], i0[1]:i0[1] + fine.mask.shape[1], i0[2]:i0[2] + fine.mask.shape[2]]
    assert np.array_equal(sub, fine.mask) and sub.sum() == full.oriented.sum()


def test_coarse_to_fine_at_half_a_millimetre_equals_the_full_grid(model):
    bounds = ((-0.008, 0.008), (-0.008, 0.008), (-0.032, -0.016))
    grid = ws.GridSpec.from_steps(0.5, 2.5, x=bounds[0], y=bounds[1], z=bounds[2])
    full = ws.analyse_workspace(model, grid)
    fine = list(cv.coarse_to_fine(model, 0.0005, coarse_step=0.001, bounds=bounds))[-1]
    assert np.allclose(fine.box.dims, full.box.dims, atol=1e-9)
    assert np.allclose(fine.box.centre, full.box.centre, atol=1e-9)


def test_convergence_stops_at_the_first_small_change(model):
    study = cv.convergence_study(model, tolerance=0.15, min_step=0.00025)
    vols = [lv.box.volume for lv in study.levels]
    assert study.converged and len(vols) >= 2
    changes = [abs(b - a) / a for a, b in zip(vols, vols[1:])]
    assert changes[-1] < 0.15 and all(c >= 0.15 for c in changes[:-1])
    assert study.volume_uncertainty == pytest.approx(abs(vols[-1] - vols[-2]))
    assert study.box == study.levels[-1].box and study.box.verified
    assert "converged" in study.lines()[-1]
    json.dumps(study.to_dict())
    with pytest.raises(ValueError, match="tolerance must lie in"):
        cv.convergence_study(model, tolerance=0.0)
    with pytest.raises(ValueError, match="must not exceed coarse_step"):
        next(cv.coarse_to_fine(model, 0.002, coarse_step=0.001))


def test_cli_box_step(tmp_path, capsys):
    code = main(["workspace", "--step", "2", "--theta-step", "5", "--box-step", "1", "--out", str(tmp_path),
                 "--quiet", "--no-plots", "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert [lv["step_mm"] for lv in data["fine_box"]["coarse_to_fine"]] == pytest.approx([2.0, 1.0])


def test_cli_converge(tmp_path, capsys):
    code = main(["workspace", "--step", "2", "--theta-step", "5", "--converge", "--tolerance", "50", "--min-step", "1",
                 "--out", str(tmp_path), "--quiet", "--no-plots"])
    assert code == 0
    out = capsys.readouterr().out
    assert "grid convergence of the largest box" in out and "cm³" in out
    data = json.loads((tmp_path / "workspace.json").read_text(encoding="utf-8"))
    steps = [lv["step_mm"] for lv in data["convergence"]["levels"]]
    assert steps[0] == pytest.approx(2.0) and steps[-1] >= 1.0 - 1e-9
    assert main(["workspace", "--step", "2", "--converge", "--tolerance", "0", "--out", str(tmp_path), "--quiet",
                 "--no-plots"]) == 1
    assert "tolerance must lie in (0, 1)" in capsys.readouterr().err
