"""Issue 24, items 2-7: zero means zero, thresholds as a view, faults (unreadable part, raising design, lost
scheduler, interrupted sweep, partial results), inputs named by key, task sizing without kernel loading, nesting
Sobol samples. Most run without a cluster (rows evaluated in-process and written to a store)."""

from __future__ import annotations

import dataclasses
import json
import time

import numpy as np
import pytest

from origami_haptics.cli.main import main
from origami_haptics.design import evaluate as ev
from origami_haptics.design import space as ds
from origami_haptics.design import sweep as sw
from origami_haptics.design.results import load_results
from origami_haptics.design.store import ResultStore

TINY = ds.Requirement(rotation_deg=30.0, step_mm=4.0, coarse_step_mm=8.0, theta_step_deg=10.0, verify_faces=4,
                      bounds_mm=((-24, 24), (-24, 24), (-48, -4)), min_shear_N=0.05, min_normal_N=0.05)
SPACE = ds.DesignSpace(name="tiny", parameters=(ds.Parameter("geometry.rod_length", 0.013, 0.017),),
                       requirement=TINY, sampling=ds.Sampling(n=3, seed=2))


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    out = tmp_path_factory.mktemp("faults") / "res"
    st = ResultStore(out, SPACE)
    designs = SPACE.sample()
    st.write(ev.evaluate_chunk(SPACE, designs))
    st.note(asked=len(designs))
    return out


def test_zero_is_refused_with_the_limit_named(tmp_path, capsys):
    for opt, value, limit in (("--n", "0", "at least 1"), ("--levels", "0", "at least 2"),
                              ("--levels", "1", "at least 2"), ("--workers", "0", "at least 1")):
        with pytest.raises(SystemExit) as e:
            main(["design", "sweep", "default", opt, value, "--out", str(tmp_path / "x")])
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert opt in err and limit in err
    assert not (tmp_path / "x").exists()  # refused before any folder is made
    with pytest.raises(ValueError, match="levels must be an integer >= 2"):
        ds.Sampling(method="grid", levels=0)


def test_a_large_sweep_is_estimated_and_needs_yes(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("sys.stdin.isatty", lambda: False)
    assert main(["design", "sweep", "default", "--method", "grid", "--levels", "4", "--out", str(tmp_path / "g")]) == 1
    err = capsys.readouterr().err
    assert "16,385 designs" in err and "--yes" in err and "about" in err
    assert not list((tmp_path / "g").glob("part-*")) if (tmp_path / "g").exists() else True


def test_thresholds_are_a_view_over_the_stored_numbers(store, tmp_path, capsys):
    res = load_results(store)
    assert res.feasible.any()
    strict = load_results(store, thresholds={"min_shear_N": 1e3})
    assert not strict.feasible.any() and (strict.table["min_shear"] == res.table["min_shear"]).all()
    # a changed threshold is the same folder (it alters no stored number); a changed analysis setting is not
    ResultStore(store, dataclasses.replace(SPACE, requirement=dataclasses.replace(TINY, min_shear_N=7.0)))
    with pytest.raises(ValueError, match="requirement differ"):
        ResultStore(store, dataclasses.replace(SPACE, requirement=dataclasses.replace(TINY, step_mm=2.0)))
    # nothing feasible: show still names the nearest designs and writes their models
    out = tmp_path / "show"
    assert main(["design", "show", str(store), "--min-shear", "1000", "--no-workspaces", "--out", str(out),
                 "--axes", "height,min_shear"]) == 0
    text = capsys.readouterr().out
    assert "≥ 1000 N shear" in text and "miss them least" in text and "shortfall" in text
    assert list((out / "models").glob("*.toml")) and (out / "pareto.png").is_file()
    page = (out / "explore.html").read_text(encoding="utf-8")
    assert '"type":"parcoords"' in page and "box_volume [cm³] ↑ better" in page and "min_shear [N]" in page
    # size constraints
    tight = load_results(store, thresholds={"max_base_mm": 1.0})
    assert not tight.feasible.any()
    with pytest.raises(ValueError, match="only thresholds"):
        load_results(store, thresholds={"step_mm": 1.0})


def test_compare_prints_designs_side_by_side(store, capsys):
    res = load_results(store)
    ids = list(res.table["design_id"][:2])
    assert main(["design", "compare", str(store), ids[0][:6], ids[1], "--no-workspaces"]) == 0
    text = capsys.readouterr().out
    assert ids[0][:16] in text and ids[1] in text and "rod_length [mm]" in text and "box_volume [cm³]" in text
    assert main(["design", "compare", str(store), "zzzzzz"]) == 1
    assert "no design 'zzzzzz'" in capsys.readouterr().err


def test_an_unreadable_part_is_quarantined_with_a_message(store, tmp_path, capsys):
    import shutil

    d = tmp_path / "copy"
    shutil.copytree(store, d)
    part = sorted(d.glob("part-*.parquet"))[0]
    part.write_bytes(part.read_bytes()[:40])  # cut short
    capsys.readouterr()
    st = ResultStore(d)
    assert st.load().empty and st.done_ids() == set()
    err = capsys.readouterr().err
    assert "unreadable" in err and "quarantine" in err
    assert (d / "quarantine" / part.name).is_file() and not part.exists()


def test_a_raising_design_is_an_infeasible_row(monkeypatch):
    def boom(*a, **k):
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(ev, "jacobian_motor", boom, raising=False)
    import origami_haptics.mechanism.kinematics as kin

    monkeypatch.setattr(kin, "jacobian_motor", boom)
    rows = ev.evaluate_chunk(SPACE, SPACE.sample()[:2])
    assert [r["status"] for r in rows] == ["ok", "ok"]  # the guarded inversion: a singular dp/dψ is zero speed
    assert all(r["min_speed"] == 0.0 for r in rows)

    def worse(*a, **k):
        raise RuntimeError("kaputt")

    monkeypatch.setattr(ev, "_min_speed", worse)
    rows = ev.evaluate_chunk(SPACE, SPACE.sample()[:2])
    assert all(r["status"] == "evaluation_error" and "kaputt" in r["reason"] for r in rows)
    assert all(np.isnan(r["box_volume"]) for r in rows)


def test_partial_results_are_said(store, tmp_path, capsys):
    import shutil

    d = tmp_path / "partial"
    shutil.copytree(store, d)
    ResultStore(d).note(asked=10)
    assert main(["design", "show", str(d), "--no-plots", "--out", str(tmp_path / "s")]) == 0
    assert "PARTIAL results: 4 of the 10 designs" in capsys.readouterr().out


def test_interrupted_sweep_says_how_to_resume(tmp_path, capsys, monkeypatch):
    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(sw, "run_sweep", interrupted)
    assert main(["design", "sweep", "default", "--n", "3", "--out", str(tmp_path / "i"), "--quiet"]) == 130
    assert "re-run the same command to resume" in capsys.readouterr().err


def test_unreachable_scheduler_is_one_line(tmp_path, capsys):
    assert main(["design", "sweep", "default", "--n", "1", "--out", str(tmp_path / "u"), "--quiet",
                 "--scheduler", "127.0.0.1:9", "--scheduler-timeout", "2"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("ohd: error:") and len(err.splitlines()) == 1 and "scheduler" in err


def test_lost_scheduler_mid_run_is_one_line_with_the_resume_hint(store, monkeypatch):
    from distributed.comm.core import CommClosedError

    class Client:
        def submit(self, *a, **k):
            raise CommClosedError("in <TCP (closed)>: Stream is closed")

    runner = sw.DesignRunner(SPACE, ResultStore(store), scheduler="127.0.0.1:8786", chunk_size=2, progress=False)
    monkeypatch.setattr(sw.DesignRunner, "client", property(lambda self: Client()))
    monkeypatch.setattr(sw.DesignRunner, "workers", lambda self: 1)
    with pytest.raises(sw.ClusterError, match="lost the Dask scheduler at tcp://127.0.0.1:8786.*re-run the same"):
        runner.evaluate([{"geometry.rod_length": 0.0141}, {"geometry.rod_length": 0.0142}])


@pytest.mark.parametrize("text, frag", [
    ('[parameters]\n"geometry.rod_length" = { low = "ten mm", high = 0.02 }\n', "geometry.rod_length: low must be a number"),
    ('[parameters]\n"geometry.rod_length" = { low = "0.01", high = 0.02 }\n', "geometry.rod_length: low must be a number"),
    ('[requirement]\nrotation_deg = "45"\n[parameters]\n"geometry.rod_length" = { low = 0.01, high = 0.02 }\n',
     "requirement rotation_deg must be a number"),
    ('[requirement]\nmin_shaer_N = 1\n[parameters]\n"geometry.rod_length" = { low = 0.01, high = 0.02 }\n',
     r"unknown key\(s\) \['min_shaer_N'\] in \[requirement\]"),
    ('[parameters]\n"geometry.rod_length" = { low = 10, high = 24 }\n', "looks like millimetres.*0.01 m"),
    ('[parameters]\n"constraints.theta_limit" = { low = 20, high = 40 }\n', "looks like degrees"),
])
def test_space_inputs_are_named_by_key(tmp_path, text, frag):
    f = tmp_path / "s.toml"
    f.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError, match=frag):
        ds.load_space(f)


def test_scheduler_address_and_debug_switch(capsys, monkeypatch):
    with pytest.raises(SystemExit):
        main(["design", "sweep", "default", "--scheduler", "127.0.0.1:notaport"])
    assert "port 'notaport' must be an integer in 1..65535" in capsys.readouterr().err
    assert sw.check_scheduler("10.0.0.2:8786") == "tcp://10.0.0.2:8786"
    monkeypatch.setenv("OHD_DEBUG", "0")  # "0" means off: one line, no traceback
    assert main(["design", "show", "/nonexistent-folder"]) == 1
    assert "Traceback" not in capsys.readouterr().err


def test_task_size_excludes_loading_the_kernels(monkeypatch, tmp_path):
    loaded = []

    def warm():  # the one-off cost of loading the compiled kernels (seconds, against milliseconds per design)
        time.sleep(0.5)
        loaded.append(True)
        return True

    def design(space, values):
        if not loaded:  # the first evaluation in a process pays the load when nothing was warmed before
            warm()
        time.sleep(0.005)
        return {**ev._blank_row(values), "status": "ok", "seconds": 0.005}

    monkeypatch.setattr(sw, "_warm_worker", warm)
    monkeypatch.setattr(sw, "evaluate_design", design)
    runner = sw.DesignRunner(SPACE, ResultStore(tmp_path / "r", SPACE), chunk_seconds=0.5, progress=False)
    runner.evaluate([{"geometry.rod_length": 0.015}])
    assert runner.sizing_seconds < 0.25 and runner._auto_size >= 2


def test_sobol_samples_nest():
    small = SPACE.sample(ds.Sampling(method="sobol", n=300, seed=4))
    big = SPACE.sample(ds.Sampling(method="sobol", n=400, seed=4))
    assert big[:301] == small
    lhs_small = SPACE.sample(ds.Sampling(method="lhs", n=300, seed=4))
    lhs_big = SPACE.sample(ds.Sampling(method="lhs", n=400, seed=4))
    assert lhs_big[1:301] != lhs_small[1:]  # why the default moved from the Latin hypercube
    assert json.dumps(ds.DesignSpace.default().sampling.method) == '"sobol"'


def test_rows_equal_those_of_the_code_before_issue_24():
    # 12 designs of the default space (the paper's, 11 others: 10 ok, one without a box, one beyond the plate's
    # θ limit) evaluated by the code at commit 17a7f6f, before the rotation amplification entered the kernels
    # (tests/design_reference_rows.json): every stored number is the same, bit for bit. Changed once, with reason:
    # issue 26 item 11 moved the motors' dry friction before the gearhead, which changes the friction-aware force
    # objectives (min_force_any, min_normal, min_shear, min_torque) and nothing else; those four were regenerated
    # then, every other field is still 17a7f6f's
    from pathlib import Path

    ref = json.loads((Path(__file__).parent / "design_reference_rows.json").read_text(encoding="utf-8"))
    req = ds.Requirement(rotation_deg=40.0, step_mm=2.0, coarse_step_mm=4.0, theta_step_deg=5.0, verify_faces=6)
    sp = dataclasses.replace(ds.DesignSpace.default(), requirement=req)
    rows = ev.evaluate_chunk(sp, ref["designs"])
    for want, got in zip(ref["rows"], rows):
        for k, v in want.items():
            g = got[k]
            if isinstance(v, float) and np.isnan(v):
                assert isinstance(g, float) and np.isnan(g), (want["design_id"], k)
            else:
                assert g == v, (want["design_id"], k, g, v)


def test_refine_evaluates_picked_designs_on_a_finer_grid(store, tmp_path, capsys):
    res = load_results(store)
    pick = res.table[res.table["status"] == "ok"]["design_id"].iloc[0]
    out = tmp_path / "fine"
    assert main(["design", "refine", str(store), pick, "--step", "2", "--out", str(out)]) == 0
    fine = load_results(out)
    assert fine.space.requirement.step_mm == 2.0 and list(fine.table["design_id"]) == [pick]
    row = fine.table.iloc[0]
    # the refined box is a box of the finer grid: each side a whole number of 2 mm steps
    for a in "xyz":
        assert (row[f"box_{a}"] * 1e3 / 2.0) == pytest.approx(round(row[f"box_{a}"] * 1e3 / 2.0), abs=1e-9)
