"""Design space, design evaluation and results (issue 17), without a cluster (tests/test_design_dask.py has those)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import origami_haptics as oh
from origami_haptics.cli.main import main
from origami_haptics.design import evaluate as de
from origami_haptics.design import space as ds
from origami_haptics.design.results import pareto_mask
from origami_haptics.mechanism.compiled import load_model
from origami_haptics.mechanism.kinematics import condition_number
from origami_haptics.workspace import analysis as ws

D = math.pi / 180

# the paper's setting on the `ohd workspace --step 2` grid: ±30° is the paper's 60° total within the ±30° θ limits
PAPER_GRID_REQ = ds.Requirement(rotation_deg=30.0, step_mm=2.0, coarse_step_mm=4.0, theta_step_deg=2.5,
                                bounds_mm=((-20, 20), (-20, 20), (-40, -4)), min_shear_N=0.0, min_normal_N=0.0,
                                friction=False)  # `ohd workspace` reports frictionless forces


def paper_space(**kw):
    return dataclasses.replace(ds.DesignSpace.default(), **{"requirement": PAPER_GRID_REQ, **kw})


@pytest.fixture(scope="module")
def paper_row():
    sp = paper_space()
    return de.evaluate_design(sp, sp.paper_values())


def test_paper_design_equals_the_workspace_analysis(model, paper_row):
    # the sweep's fast path (coarse-to-fine box, box-only forces) against the full grid analysis of `ohd workspace`
    full = ws.analyse_workspace(model, ws.GridSpec.from_steps(2.0, 2.5))
    assert paper_row["status"] == "ok"
    assert [paper_row[f"box_low_{a}"] for a in "xyz"] == pytest.approx(list(full.box.low), abs=1e-12)
    assert [paper_row[f"box_high_{a}"] for a in "xyz"] == pytest.approx(list(full.box.high), abs=1e-12)
    assert paper_row["box_volume"] == pytest.approx(full.box.volume, rel=1e-12)
    g = full.grid
    inside = np.ones(g.shape, dtype=bool)
    for k, a in enumerate("xyz"):
        v = g.axis(a)
        inside &= ((v >= full.box.low[k] - 1e-9) & (v <= full.box.high[k] + 1e-9)).reshape([-1 if i == k else 1 for i in range(4)])
    th = g.axis("theta")
    inside &= (np.abs(th) <= 30 * D + 1e-9).reshape(1, 1, 1, -1)
    assert np.all(full.ok[inside])
    f = full.forces[inside]
    cols = ws.FORCE_COLUMNS
    assert paper_row["min_shear"] == pytest.approx(float(np.min(f[:, [cols.index(c) for c in ("F+x", "F-x", "F+y", "F-y")]])))
    assert paper_row["min_normal"] == pytest.approx(float(np.min(f[:, [cols.index("F+z"), cols.index("F-z")]])))
    assert paper_row["min_torque"] == pytest.approx(float(np.min(f[:, [cols.index("Mz+"), cols.index("Mz-")]])))
    # condition number through the kinematics module's own function
    poses = ws._grid_poses(g).reshape(g.shape + (4,))[inside]
    assert paper_row["worst_condition"] == pytest.approx(float(np.max(condition_number(model, poses))), rel=1e-5)


def test_friction_aware_forces_equal_statics_on_the_same_grid(model, paper_row):
    # the design objectives with friction (the default) against force_capability(friction=True) called pose by
    # pose on the grid points of the same box: another path (per-pose IK, Jacobian and limits of mechanism.statics)
    sp = paper_space(requirement=dataclasses.replace(PAPER_GRID_REQ, friction=True))
    assert ds.Requirement().friction  # friction-aware by default
    row = de.evaluate_design(sp, sp.paper_values())
    assert row["status"] == "ok"
    for s, a in ((s, a) for s in ("low", "high") for a in "xyz"):
        assert row[f"box_{s}_{a}"] == paper_row[f"box_{s}_{a}"]  # friction changes forces, not the box
    axes = [np.arange(round(row[f"box_low_{a}"] * 1e3), round(row[f"box_high_{a}"] * 1e3) + 1, 2) * 1e-3 for a in "xyz"]
    ths = np.radians(np.arange(-30.0, 30.0 + 1e-9, 2.5))
    rows = [oh.force_capability(model, np.array([x, y, z, t]), friction=True).row("combined")
            for x in axes[0] for y in axes[1] for z in axes[2] for t in ths]
    assert row["min_shear"] == pytest.approx(min(min(r[k] for k in ("F+x", "F-x", "F+y", "F-y")) for r in rows), rel=1e-5)
    assert row["min_normal"] == pytest.approx(min(min(r["F+z"], r["F-z"]) for r in rows), rel=1e-5)
    assert row["min_torque"] == pytest.approx(min(min(r["Mz+"], r["Mz-"]) for r in rows), rel=1e-5)
    assert row["min_force_any"] == pytest.approx(min(r["isotropic"] for r in rows), rel=1e-5)
    # the 0.1 A current limit binds on every leg (6.09 mN·m < 10 mN·m rating, docs/device-facts.md tq.at_Ilim), so
    # friction (on the motor shaft, before the gear) scales every limit, and so every minimum, by
    # N η (k_t i − τ_c) / (N η k_t i) = 1 − τ_c / (k_t i)
    ratio = 1.0 - model.motor.coulomb_friction / (model.motor.torque_constant * model.amplifier.current_limit)
    for k in ("min_shear", "min_normal", "min_torque", "min_force_any"):
        assert row[k] == pytest.approx(paper_row[k] * ratio, rel=1e-5)


def test_amplification_divides_torque_and_keeps_the_box(paper_row):
    # r = 2 with ±60° at the tactor sampled every 5° is the plate's ±30° every 2.5°: same box and forces, torque / 2
    sp = paper_space()
    sp2 = dataclasses.replace(sp, requirement=dataclasses.replace(PAPER_GRID_REQ, rotation_deg=60.0, theta_step_deg=5.0))
    v = {**sp.paper_values(), "transmission.rotation_amplification": 2.0}
    row = de.evaluate_design(sp2, v)
    assert row["status"] == "ok"
    assert row["box_volume"] == pytest.approx(paper_row["box_volume"])
    assert row["min_shear"] == pytest.approx(paper_row["min_shear"])
    assert row["min_torque"] == pytest.approx(paper_row["min_torque"] / 2)
    assert row["reflected_inertia"] == pytest.approx(paper_row["reflected_inertia"] / 4)
    # the condition number weighs θ by r h/2: it changes, and the r = 1 value is the workspace's
    assert row["worst_condition"] != pytest.approx(paper_row["worst_condition"])


def test_reflected_mass_from_kinetic_energy(model, paper_row):
    # independent: the kinetic energy of legs, rotors and plate for a task velocity v, with the motor speeds from
    # finite differences of IK and the four-bar (no Jacobian), equals ½ vᵀ Λ v; the largest over directions is
    # the largest eigenvalue of the translational block
    centre = np.array([(paper_row[f"box_low_{a}"] + paper_row[f"box_high_{a}"]) / 2 for a in "xyz"] + [0.0])
    mech, N, Jr = model.mechanism, model.gearhead.ratio, model.motor.rotor_inertia
    h = 1e-7

    def energy(v):
        q0, q1 = oh.ik(model, centre - h * v), oh.ik(model, centre + h * v)
        qd = (q1 - q0) / (2 * h)
        psid = (oh.motor_angles(model, q1) - oh.motor_angles(model, q0)) / (2 * h)
        return 0.5 * (np.sum(mech.leg_inertia * qd**2) + np.sum(N**2 * Jr * psid**2)
                      + mech.plate_mass * np.sum(v[:3] ** 2) + mech.plate_inertia * v[3] ** 2)

    lam = np.zeros((3, 3))
    e = np.eye(4)
    for i in range(3):
        lam[i, i] = 2 * energy(e[i])
    for i in range(3):
        for j in range(i + 1, 3):
            lam[i, j] = lam[j, i] = energy(e[i] + e[j]) - (lam[i, i] + lam[j, j]) / 2
    assert paper_row["reflected_mass"] == pytest.approx(np.linalg.eigvalsh(lam)[-1], rel=1e-4)
    assert paper_row["reflected_inertia"] == pytest.approx(2 * energy(e[3]), rel=1e-4)


@pytest.mark.parametrize(
    "values, status, fragment",
    [
        ({"geometry.rod_length": 0.001, "geometry.arm_length": 0.001, "geometry.joint_offset": 0.02,
          "transmission.rotation_amplification": 1.5}, "no_assembly", "cannot assemble"),
        ({"geometry.rod_length": -0.01, "transmission.rotation_amplification": 1.5}, "invalid_model",
         "rod_length must be > 0"),
        ({"transmission.rotation_amplification": 1.0}, "rotation", "beyond the plate's θ limit"),
    ],
)
def test_infeasible_designs_keep_their_reason(values, status, fragment):
    sp = ds.DesignSpace.default()  # ±45° required
    row = de.evaluate_design(sp, {**sp.paper_values(), **values})
    assert row["status"] == status and fragment in row["reason"]
    assert math.isnan(row["box_volume"]) and row["design_id"] == ds.design_id({**sp.paper_values(), **values})


def test_home_pose_is_placed_or_refused():
    # legs 30 % longer cannot reach the paper's home pose at z = -31 mm within the leg limits? then auto places it
    sp = ds.DesignSpace.default()
    v = {**sp.paper_values(), "geometry.rod_length": 0.024, "geometry.arm_length": 0.026,
         "transmission.rotation_amplification": 1.5}
    model, _ = ds.apply_design(sp, v)
    placed = de._place_home(model)
    q = oh.ik(placed, np.array(placed.limits.home_pose))
    if placed.limits.home_pose != model.limits.home_pose:
        assert np.max(np.abs(q - ds.PAPER_HOME_LEG_ANGLE)) < 5 * D
    fixed = dataclasses.replace(sp, home="model")
    row = de.evaluate_design(fixed, v)
    assert (row["status"] == "home_unreachable") == (placed.limits.home_pose != model.limits.home_pose)


def test_space_round_trip_and_errors(tmp_path):
    sp = ds.DesignSpace.default()
    f = tmp_path / "space.toml"
    f.write_text(ds.space_toml(sp), encoding="utf-8")
    back = ds.load_space(f)
    assert back.to_dict() == {**sp.to_dict(), "name": sp.name, "source": str(f)}
    bad = [
        ('[parameters]\n"geometry.nope" = { low = 1, high = 2 }\n', "unknown design parameter"),
        ('[parameters]\n"geometry.rod_length" = { low = 0.02, high = 0.01 }\n', "must be below high"),
        ('objectives = ["-wingspan"]\n[parameters]\n"geometry.rod_length" = { low = 0.01, high = 0.02 }\n', "unknown objective"),
        ('[sampling]\nmethod = "halton"\n[parameters]\n"geometry.rod_length" = { low = 0.01, high = 0.02 }\n', "'lhs' or 'grid'"),
        ('[requirement]\nstep_mm = 1.0\ncoarse_step_mm = 3.0\n[parameters]\n"geometry.rod_length" = { low = 0.01, high = 0.02 }\n', "× 2^k"),
        ('[parameters]\n"geometry.rod_length" = { value = 0.015 }\n', "no free parameter"),
        ("not toml [", "not valid TOML"),
    ]
    for text, frag in bad:
        f.write_text(text, encoding="utf-8")
        with pytest.raises(ValueError, match=frag.replace("(", r"\(").replace("^", r"\^")):
            ds.load_space(f)


def test_latin_hypercube_is_stratified_and_holds_the_paper_design():
    sp = ds.DesignSpace.default()
    designs = sp.sample(ds.Sampling(method="lhs", n=50, seed=3))
    assert designs[0] == sp.paper_values() and len(designs) == 51
    lo, hi = sp.bounds()
    X = np.array([[d[p.name] for p in sp.free] for d in designs[1:]])
    assert np.all((X >= lo) & (X <= hi))
    bins = np.floor((X - lo) / (hi - lo) * 50).astype(int)
    for j in range(X.shape[1]):
        assert sorted(bins[:, j]) == list(range(50))  # one sample per stratum of every parameter
    grid = sp.sample(ds.Sampling(method="grid", levels=2))
    assert len(grid) == 1 + 2 ** len(sp.free)


def test_joint_offset_and_fixed_values_reach_the_model():
    sp = ds.DesignSpace.default()
    model, extra = ds.apply_design(sp, {**sp.paper_values(), "geometry.joint_offset": 0.012,
                                        "transmission.rotation_amplification": 2.0})
    assert np.allclose(np.abs(np.array(model.geometry.joint_centres)[:, :2]), 0.012)
    assert model.geometry.plate_length == sp.fixed["geometry.plate_length"]
    assert extra["transmission.rotation_amplification"] == 2.0


def test_pareto_mask_against_brute_force():
    rng = np.random.default_rng(0)
    F = rng.random((300, 3))
    F[:5] = F[5:10]  # duplicates are not dominated by each other
    mask = pareto_mask(F)
    for i in range(F.shape[0]):
        dominated = np.any(np.all(F <= F[i], axis=1) & np.any(F < F[i], axis=1))
        assert mask[i] == (not dominated)


def test_cli_template_and_errors(tmp_path, capsys):
    f = tmp_path / "s.toml"
    assert main(["design", "template", "--output", str(f)]) == 0
    assert ds.load_space(f).free
    assert main(["design", "show", str(tmp_path)]) == 1
    assert "not a design results folder" in capsys.readouterr().err
    assert main(["design", "sweep", str(tmp_path / "missing.toml")]) == 1
    assert "ohd design template --output" in capsys.readouterr().err  # a missing file: how to write one
    f.write_bytes(b"\xff\xfe not toml")
    assert main(["design", "sweep", str(f)]) == 1
    assert str(f) in capsys.readouterr().err  # an unreadable one is named


def _two_designs(tmp_path, paper_row):
    """A hand-made results folder: the paper's design and one with longer rods and arms."""
    from origami_haptics.design.results import load_results
    from origami_haptics.design.sweep import ResultStore

    sp = paper_space()
    store = ResultStore(tmp_path / "res", sp)
    other = de.evaluate_design(sp, {**sp.paper_values(), "geometry.rod_length": 0.017, "geometry.arm_length": 0.0195})
    store.write([paper_row, other])
    return load_results(tmp_path / "res")


def test_best_design_models_load(tmp_path, paper_row):
    # write_best_models on a hand-made results folder: the files load and the neutral pose is the box centre
    from origami_haptics.design.results import write_best_models

    res = _two_designs(tmp_path, paper_row)
    assert res.feasible.sum() == 2 and res.paper_row()["design_id"] == paper_row["design_id"]
    paths = write_best_models(res, tmp_path / "models", k=2)
    assert paths
    for p in paths:
        m = load_model(p)
        row = res.table[res.table["design_id"] == p.stem].iloc[0]
        assert m.limits.neutral_pose[:3] == pytest.approx([(row[f"box_low_{a}"] + row[f"box_high_{a}"]) / 2 for a in "xyz"])
        assert "rotation amplification" in p.read_text(encoding="utf-8")
        info = json.loads(p.with_suffix(".design.json").read_text(encoding="utf-8"))
        assert info["objectives"]["box_volume"] == pytest.approx(row["box_volume"])
        assert main(["forces", "--model", str(p), "--json"]) == 0


def test_neutral_pose_beyond_the_singularity_moves_to_home():
    # a design (from a ±45° sweep) whose default neutral pose (0, 0, -23.5 mm) lies in the other assembly mode
    sp = ds.DesignSpace.default()
    v = {"geometry.rod_length": 0.013874864886225349, "geometry.arm_length": 0.025807039448715357,
         "geometry.joint_offset": 0.016064687181088038, "geometry.plate_offset_x": 0.008277779725143446,
         "geometry.plate_offset_y": 0.006355463491000206, "transmission.rotation_amplification": 2.0186472272381404,
         "gearhead.ratio": 78.16688967316348}
    model, _ = ds.apply_design(sp, v)
    with pytest.raises(oh.ModelError, match="neutral_pose"):
        from origami_haptics.mechanism.compiled import check_model

        check_model(de._place_home(model))
    fixed = de.compile_design(de._place_home(model))
    assert fixed.limits.neutral_pose == fixed.limits.home_pose
    assert de.evaluate_design(sp, v)["status"] != "home_unreachable"


def test_min_speed_from_finite_differences_and_its_gear_ratio_trade(model, paper_row):
    # independent of Jψ: the gradient of every motor angle ψ_k(p) by central differences of IK and the four-bar;
    # with |ψ̇_k| ≤ ω0/N the speed in every direction is ω0/N / max_k ‖∇ψ_k‖, minimised over the box poses
    axes = [np.arange(round(paper_row[f"box_low_{a}"] * 1e3), round(paper_row[f"box_high_{a}"] * 1e3) + 1, 2) * 1e-3
            for a in "xyz"]
    ths = np.radians(np.arange(-30.0, 30.0 + 1e-9, 2.5))
    P = np.stack(np.meshgrid(*axes, ths, indexing="ij"), axis=-1).reshape(-1, 4)
    h = 1e-7
    grad = np.stack([(oh.motor_angles(model, oh.ik(model, P + h * e)) - oh.motor_angles(model, oh.ik(model, P - h * e)))
                     / (2 * h) for e in np.eye(4)[:3]], axis=-1)  # (n, leg, xyz)
    w_out = model.motor.no_load_speed / model.gearhead.ratio
    assert paper_row["min_speed"] == pytest.approx(w_out / np.max(np.linalg.norm(grad, axis=-1)), rel=1e-5)
    # a larger gear ratio buys force (∝ N, the current limit binds) and costs speed (∝ 1/N): the trade is explicit
    sp = paper_space()
    faster = de.evaluate_design(sp, {**sp.paper_values(), "gearhead.ratio": 40.0})
    scale = 40.0 / model.gearhead.ratio
    assert faster["min_speed"] == pytest.approx(paper_row["min_speed"] / scale, rel=1e-9)
    assert faster["min_shear"] == pytest.approx(paper_row["min_shear"] * scale, rel=1e-5)
    assert "-min_speed" in ds.DesignSpace.default().objectives


def test_speed_threshold_makes_designs_infeasible():
    import pandas as pd

    from origami_haptics.design.results import feasible_mask

    df = pd.DataFrame({"status": ["ok"] * 3, "min_shear": [2.0] * 3, "min_normal": [2.0] * 3, "min_torque": [1.0] * 3,
                       "min_speed": [0.05, 0.1, np.nan]})
    req = ds.Requirement(min_speed_mm_s=80.0)
    assert feasible_mask(df, req).tolist() == [False, True, False]
    assert feasible_mask(df, ds.Requirement()).tolist() == [True, True, True]
    assert not feasible_mask(df.drop(columns="min_speed"), req).any()  # an old folder cannot prove the speed


@pytest.mark.parametrize("n, size, workers", [(0, 4, 2), (1, 4, 2), (47, 8, 2), (47, 8, 1), (100, 3, 4), (9, 100, 2)])
def test_guided_chunks_cover_every_design_once_and_shrink(n, size, workers):
    from origami_haptics.design.sweep import guided_chunks

    items = list(range(n))
    chunks = guided_chunks(items, size, workers)
    assert [i for c in chunks for i in c] == items
    sizes = [len(c) for c in chunks]
    assert all(1 <= s <= size for s in sizes)
    assert sizes == sorted(sizes, reverse=True)
    if n >= 2 * workers:
        assert sizes[-1] == 1  # the last task is one design: the workers finish together


def test_results_plot_and_summarise_themselves(tmp_path, paper_row):
    """Results: .to_dict() is the summary, .plot() the two figures, .save_figures() writes them."""
    from matplotlib.figure import Figure

    res = _two_designs(tmp_path, paper_row)
    assert json.loads(json.dumps(res.to_dict(), default=str)) == json.loads(json.dumps(res.summary(), default=str))
    figs = res.plot()
    assert set(figs) == {"pareto", "parallel"} and all(isinstance(f, Figure) and f.axes for f in figs.values())
    paths = res.save_figures(tmp_path / "show", k=1, workspaces=False)
    assert {p.name for p in paths} >= {"pareto.png", "parallel.png"}
