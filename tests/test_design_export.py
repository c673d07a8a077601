"""Issue 24's round trip: sweep → show → export → ``ohd reproduce --model`` → ``ohd run --model`` for a design with
r ≠ 1, on a test-sized space; and the exported file's rounding and provenance."""

from __future__ import annotations

import json
import re

import pytest

from origami_haptics.cli.main import main
from origami_haptics.design.results import load_results
from origami_haptics.mechanism.compiled import load_model

pytestmark = pytest.mark.heavy  # one sweep for the module: its tests stay together, started first (conftest.py)

pytest.importorskip("distributed")

SPACE = """name = "rt"
[requirement]
rotation_deg = 40.0
step_mm = 4.0
coarse_step_mm = 8.0
theta_step_deg = 10.0
verify_faces = 4
min_shear_N = 0.05
min_normal_N = 0.05
bounds_mm = { x = [-24, 24], y = [-24, 24], z = [-48, -4] }
[sampling]
n = 2
[parameters]
"geometry.rod_length" = { low = 0.014, high = 0.016 }
"transmission.rotation_amplification" = { value = 1.8 }
"""


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    d = tmp_path_factory.mktemp("rt")
    (d / "space.toml").write_text(SPACE, encoding="utf-8")
    assert main(["design", "sweep", str(d / "space.toml"), "--out", str(d / "res"), "--workers", "1", "--threads",
                 "--quiet"]) == 0
    return d


def test_show_and_export_write_a_rounded_model_with_r_and_provenance(swept, capsys):
    d = swept
    capsys.readouterr()
    assert main(["design", "show", str(d / "res"), "--no-workspaces", "--top", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["models"]
    res = load_results(d / "res")
    other = res.table[(res.table["status"] == "ok") & (res.table["design_id"] != res.paper_id)]
    best = other.iloc[0].to_dict()  # a design that changes the rod length (the paper's keeps 15 mm)
    assert main(["design", "export", str(d / "res"), best["design_id"][:8], "--out", str(d / "export")]) == 0
    f = d / "export" / f"{best['design_id']}.toml"
    text = f.read_text(encoding="utf-8")
    m = load_model(f)
    assert m.geometry.rotation_amplification == 1.8
    assert m.name == f"rt-{best['design_id']}"
    where = f"design sweep {best['design_id']}, {d / 'space.toml'}"
    rod = next(line for line in text.splitlines() if line.startswith("rod_length"))
    # rounded to 0.01 mm: at most 5 decimals in metres, and the design's provenance instead of the paper's
    assert re.match(r"rod_length = 0\.\d{1,5}  #", rod) and where in rod and "paper" not in rod.split("#")[1]
    assert abs(m.geometry.rod_length - best["p:geometry.rod_length"]) <= 0.5e-5 + 1e-12
    neutral = next(line for line in text.splitlines() if line.startswith("neutral_pose"))
    assert where in neutral and "e-1" not in neutral.split("#")[0]
    # values the design did not change keep their own source
    assert "paper Table I, L" in next(line for line in text.splitlines() if line.startswith("arm_length"))
    info = json.loads((d / "export" / f"{best['design_id']}.design.json").read_text(encoding="utf-8"))
    assert info["status_rounded_design"] == "ok" and info["space_file"] == str(d / "space.toml")


def test_reproduce_and_run_accept_the_exported_design(swept, capsys):
    d = swept
    models = sorted((d / "res" / "show" / "models").glob("*.toml")) or None
    if models is None:
        assert main(["design", "show", str(d / "res"), "--no-workspaces", "--no-plots", "--top", "1"]) == 0
        models = sorted((d / "res" / "show" / "models").glob("*.toml"))
    f = models[0]
    assert load_model(f).geometry.rotation_amplification == 1.8
    out = d / "repro"
    assert main(["reproduce", "--model", str(f), "--quick", "--quiet", "--out", str(out)]) == 0
    res = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert res["failed"] == {}
    kin = res["kinematics"]
    assert kin and all(k["fk_round_trip_error_m"] < 1e-9 for k in kin)
    assert all("this model's" in k["pose_source"] and k["max_q_error_deg"] is None for k in kin)
    assert "this model's" in (out / "report.txt").read_text(encoding="utf-8")
    capsys.readouterr()
    assert main(["run", "--model", str(f), "--backend", "sim", "--clock", "sim", "--duration", "0.2",
                 "--out", str(d / "run")]) == 0


def test_the_r_model_workspace_has_the_box_the_sweep_found(swept):
    # the exported model carries r: its own workspace analysis (tactor θ over ±40°, the plate's θ limit ±30° taken
    # ×r) must find the box the sweep found by analysing the plate (±40°/r) — two independent paths to one box
    from origami_haptics.design.plots import best_workspace_result

    res = load_results(swept / "res")
    for row in res.table[res.table["status"] == "ok"].to_dict("records"):
        box = best_workspace_result(res, row).box
        assert box is not None
        assert list(box.low) == pytest.approx([row[f"box_low_{a}"] for a in "xyz"], abs=1e-9)
        assert list(box.high) == pytest.approx([row[f"box_high_{a}"] for a in "xyz"], abs=1e-9)


def test_reproduce_writes_what_finished_when_a_section_fails(tmp_path, monkeypatch, capsys):
    from origami_haptics.paper import reproduce as rp

    def broken(*a, **k):
        raise RuntimeError("pose (x=2 mm, y=-1.5 mm, z=-21 mm, θ=10°) is unreachable")

    for name in ("_workspace", "_bandwidth", "_demos"):
        monkeypatch.setattr(rp, name, broken)
    monkeypatch.setattr(rp, "bandwidth_runs", lambda quick: 1)
    assert main(["reproduce", "--quick", "--quiet", "--out", str(tmp_path)]) == 1
    assert "3 section(s) failed" in capsys.readouterr().err
    data = json.loads((tmp_path / "results.json").read_text(encoding="utf-8"))
    assert set(data["failed"]) == {"workspace", "bandwidth", "demos"}
    assert len(data["kinematics"]) == 4 and data["forces"]  # what finished is written
    assert all(k["max_q_error_deg"] < 1e-5 for k in data["kinematics"])  # the paper's geometry: its §7 poses
    assert "FAILED sections" in (tmp_path / "report.txt").read_text(encoding="utf-8")
    assert (tmp_path / "report.html").is_file()
