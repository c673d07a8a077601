"""Sweeps and optimisation on a small Dask LocalCluster (2 workers): streaming, resume, a killed worker, CLI."""

from __future__ import annotations

import dataclasses
import faulthandler
import json
import os
import signal
import threading
import time

import pyarrow.parquet as pq
import pytest

from origami_haptics.cli.main import main
from origami_haptics.design import space as ds
from origami_haptics.design.optimise import run_optimise
from origami_haptics.design.results import load_results
from origami_haptics.design.sweep import ResultStore, run_sweep

pytestmark = pytest.mark.heavy  # a cluster per module: its tests stay together, started first (conftest.py)

distributed = pytest.importorskip("distributed")

# A test-sized evaluation: 4 mm grid searched from 8 mm, 10° rotation steps, a coarse off-grid check.
TINY = ds.Requirement(rotation_deg=30.0, step_mm=4.0, coarse_step_mm=8.0, theta_step_deg=10.0, verify_faces=4,
                      bounds_mm=((-24, 24), (-24, 24), (-48, -4)), min_shear_N=0.05, min_normal_N=0.05)


def tiny_space(n: int = 100) -> ds.DesignSpace:
    return ds.DesignSpace(
        name="tiny",
        parameters=(ds.Parameter("geometry.rod_length", 0.012, 0.020),
                    ds.Parameter("geometry.arm_length", 0.014, 0.022),
                    ds.Parameter("geometry.joint_offset", 0.012, 0.018),
                    ds.Parameter("transmission.rotation_amplification", 1.0, 2.0)),
        requirement=TINY, sampling=ds.Sampling(method="lhs", n=n, seed=1),
    )


@pytest.fixture(scope="module")
def cluster():
    # bounded in time: a hung cluster dumps the stacks and ends the run instead of blocking CI
    faulthandler.dump_traceback_later(600, exit=True)
    c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                 dashboard_address=None, silence_logs=50)
    try:
        yield c
    finally:
        c.close()
        faulthandler.cancel_dump_traceback_later()


def raw_ids(path) -> list[str]:
    """Design ids of every stored row, without the reader's de-duplication."""
    out: list[str] = []
    for p in sorted(path.glob("part-*.parquet")):
        out += pq.read_table(p, columns=["design_id"]).column("design_id").to_pylist()
    return out


def test_sweep_of_2000_designs_streams_and_resumes(cluster, tmp_path):
    sp = tiny_space(2000)
    designs = sp.sample()
    assert len(designs) == 2001 and designs[0] == sp.paper_values()
    out = tmp_path / "sweep"
    # interrupted: only the first 500 designs, then the whole sweep
    first = run_sweep(sp, out, designs=designs[:500], scheduler=cluster.scheduler_address, progress=False)
    assert first.evaluated == 500 and first.skipped == 0
    s = run_sweep(sp, out, scheduler=cluster.scheduler_address, progress=False)
    assert s.requested == 2001 and s.skipped == 500 and s.evaluated == 1501
    ids = raw_ids(out)
    assert len(ids) == len(set(ids)) == 2001
    assert set(ids) == {ds.design_id(d) for d in designs}
    again = run_sweep(sp, out, scheduler=cluster.scheduler_address, progress=False)
    assert again.evaluated == 0 and again.skipped == 2001
    res = load_results(out)
    counts = res.summary()["status"]
    assert counts.get("ok", 0) > 100 and sum(counts.values()) == 2001
    assert len(counts) >= 2  # infeasible designs are kept, with their status and reason
    assert res.table.loc[res.table["status"] != "ok", "reason"].str.len().min() > 10
    assert res.front.sum() >= 1 and res.paper_row()["status"] == "ok"


def test_killed_worker_loses_nothing(cluster, tmp_path):
    sp = tiny_space(400)
    out = tmp_path / "killed"
    client = distributed.Client(cluster.scheduler_address)
    pids = list(client.run(os.getpid).values())
    killed = []

    def killer():
        deadline = time.time() + 120
        while time.time() < deadline and len(list(out.glob("part-*.parquet"))) < 4:
            time.sleep(0.05)
        os.kill(pids[0], signal.SIGKILL)
        killed.append(len(list(out.glob("part-*.parquet"))))

    t = threading.Thread(target=killer, daemon=True)
    t.start()
    s = run_sweep(sp, out, scheduler=cluster.scheduler_address, chunk_size=8, progress=False)
    t.join(timeout=5)
    assert killed, "the worker was not killed"
    ids = raw_ids(out)
    assert killed[0] < len(list(out.glob("part-*.parquet"))), "the kill came after the sweep had finished"
    assert s.evaluated == 401 and len(ids) == len(set(ids)) == 401
    assert s.workers == 2  # the most workers of the run, not the count after the kill (issue 24: "on 1 workers")
    # the nanny restarted the worker: the cluster is whole again for the next test
    client.wait_for_workers(2, timeout=60)
    client.close()


def test_optimise_resumes_from_the_store(cluster, tmp_path):
    sp = dataclasses.replace(tiny_space(), objectives=("-box_volume", "base_size"))
    out = tmp_path / "opt"
    a = run_optimise(sp, out, generations=3, population=8, seed=2, scheduler=cluster.scheduler_address, progress=False)
    assert a.generations == 3 and a.evaluated >= 9
    n = len(raw_ids(out))
    b = run_optimise(sp, out, generations=3, population=8, seed=2, scheduler=cluster.scheduler_address, progress=False)
    assert b.evaluated == 0 and b.skipped >= 8 and len(raw_ids(out)) == n
    res = load_results(out)
    assert res.paper_row() is not None and res.front.any()


def test_cli_sweep_show_and_the_paper_design(cluster, tmp_path, capsys):
    # the CLI on the `ohd workspace --step 2` grid: the paper's design row equals that command's box
    sp = dataclasses.replace(tiny_space(6), requirement=dataclasses.replace(
        TINY, step_mm=2.0, coarse_step_mm=4.0, theta_step_deg=2.5, verify_faces=12,
        bounds_mm=((-20, 20), (-20, 20), (-40, -4))))
    f = tmp_path / "space.toml"
    f.write_text(ds.space_toml(sp), encoding="utf-8")
    out = tmp_path / "res"
    assert main(["design", "sweep", str(f), "--out", str(out), "--scheduler", cluster.scheduler_address,
                 "--quiet", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["evaluated"] == 7
    assert main(["workspace", "--step", "2", "--out", str(tmp_path / "ws"), "--quiet", "--no-plots", "--json"]) == 0
    box = json.loads(capsys.readouterr().out)["box"]
    res = load_results(out)
    paper = res.paper_row()
    assert [paper[f"box_low_{a}"] * 1e3 for a in "xyz"] == pytest.approx(box["low_mm"], abs=1e-9)
    assert [paper[f"box_high_{a}"] * 1e3 for a in "xyz"] == pytest.approx(box["high_mm"], abs=1e-9)
    assert main(["design", "show", str(out), "--top", "1", "--out", str(tmp_path / "show")]) == 0
    text = capsys.readouterr().out
    assert "paper" in text and "model:" in text
    assert (tmp_path / "show" / "pareto.png").stat().st_size > 10000
    assert (tmp_path / "show" / "parallel.png").stat().st_size > 10000
    best = list((tmp_path / "show").glob("best-*/workspace_3d.png"))
    assert best
    models = list((tmp_path / "show" / "models").glob("*.toml"))
    assert models and main(["forces", "--model", str(models[0]), "--json"]) == 0
    # a results folder of another space is refused
    other = dataclasses.replace(sp, parameters=sp.parameters[:2])
    with pytest.raises(ValueError, match="different design space"):
        ResultStore(out, other)


def test_each_runner_scatters_the_space_under_a_key_of_its_own(cluster, tmp_path):
    """Two runners of one space on one scheduler, one after the other: the second's space must not take the key the
    scheduler may still be releasing for the first (with the content hash as key it did, and a fresh-clone CI run
    had the resumed sweep's tasks cancelled for 'lost dependencies' in the test below)."""
    from origami_haptics.design.sweep import DesignRunner

    sp = tiny_space(20)
    keys = []
    for i in range(2):
        with DesignRunner(sp, ResultStore(tmp_path / f"k{i}", sp), scheduler=cluster.scheduler_address, chunk_size=4,
                          progress=False) as run:
            rows, _ = run.evaluate(sp.sample()[:4])
            assert len(rows) == 4
            keys.append(run._space_future.key)  # noqa: SLF001 - read while the runner is open
    assert keys[0] != keys[1]


def test_time_budget_stops_and_the_rerun_resumes(cluster, tmp_path):
    from origami_haptics.design.sweep import DesignRunner

    sp = tiny_space(300)
    out = tmp_path / "budget"
    with DesignRunner(sp, ResultStore(out, sp), scheduler=cluster.scheduler_address, chunk_size=4,
                      progress=False) as run:
        rows, s = run.evaluate(sp.sample(), max_seconds=0.2)
    assert s.unfinished > 0 and s.evaluated + s.unfinished == 301 and len(rows) == s.evaluated
    assert len(raw_ids(out)) == s.evaluated
    rest = run_sweep(sp, out, scheduler=cluster.scheduler_address, progress=False)
    assert rest.skipped == s.evaluated and rest.unfinished == 0
    ids = raw_ids(out)
    assert len(ids) == len(set(ids)) == 301
