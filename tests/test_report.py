"""ohd reproduce: every number it promises is computed, finite and stands next to the paper's."""

import json
import math

import pytest

from origami_haptics.cli.main import main


@pytest.mark.heavy
def test_reproduce_writes_every_number(tmp_path, capsys):
    assert main(["reproduce", "--quick", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "results.json").read_text())
    for row in data["specification"]:
        assert math.isfinite(row["model"]) and math.isfinite(row["paper"])
    for row in data["kinematics"]:
        assert row["max_q_error_deg"] < 1e-5 and row["fk_round_trip_error_m"] < 1e-12
        assert row["fk_real_solutions"] >= 1
    meta = ("note", "current_limit_A", "friction_output_torque_mNm", "backdrive_efficiency")
    tables = {k: v for k, v in data["forces"].items() if k not in meta}
    assert any("friction-aware" in k for k in tables) and any("frictionless" in k for k in tables)
    assert "assumption" in data["forces"]["backdrive_efficiency"]
    for k, table in tables.items():
        if "friction-aware" in k:  # the plant's dry friction comes off: every figure below the frictionless one
            free = tables[k.replace("friction-aware", "frictionless")]
            assert all(table[d]["model"] < free[d]["model"] for d in ("+x", "+y", "+z"))
    tables = list(tables.values())
    assert tables
    for table in tables:
        assert set(table) == {"+x", "-x", "+y", "-y", "+z", "theta+", "theta-"}
        for v in table.values():
            assert math.isfinite(v["model"]) and math.isfinite(v["paper_mean"])
            assert math.isclose(v["difference"], v["model"] - v["paper_mean"])
    ws = data["workspace"]
    assert ws["paper_comparison"]
    for row in ws["paper_comparison"]:
        assert math.isfinite(row["model"]) and math.isfinite(row["paper"])
    assert ws["box"]["verified_off_grid"]
    for fig in data["figures"]:
        assert (tmp_path / "workspace").exists() and fig.endswith(".png")
    for name in ("surface", "pick"):
        d = data["demos"][name]
        assert d["first_contact_s"] is not None
        for v in (*d["peak_desired"].values(), *d["peak_achieved"].values()):
            assert math.isfinite(v)
    assert any(f.endswith("demo_pick.png") for f in data["figures"])
    # the flat list: every number the paper also has, each finite, with the paper's value, difference and a reason
    rows = data["comparisons"]
    sections = {r["section"] for r in rows}
    assert {"Table I", "Table II", "Fig. 5 workspace", "Fig. 4 bandwidth", "Fig. 6", "Fig. 7"} <= sections
    assert all(r["unit"] for r in rows if r["section"] == "Table I")  # Table I's unit column is filled
    t2 = [r["quantity"] for r in rows if r["section"] == "Table II"]
    assert any(q.startswith("max torque θ+") for q in t2) and not any("force theta" in q for q in t2)
    # Figs. 6 and 7: phases with desired vs achieved and a reason for every gap
    for name in ("surface", "pick"):
        comp = data["demo_comparisons"][name]
        assert comp["phases"]
        for ph in comp["phases"]:
            ratio = ph["achieved_over_desired"]
            if ratio is not None and abs(ratio - 1) > 0.05:
                assert ph["reasons"], ph
    assert data["demo_comparisons"]["surface"]["signs"]["torsion_Mz_desired"][:2] in ([1, -1], [-1, 1])
    for name in ("surface", "pick"):
        assert "measured while" in data["demos"][name]["render_timing"]
    b = data["bandwidth"]
    assert b["highest_frequency_hz"] > 15 and b["reference_level"]
    assert all(v is not None for v in b["cutoff_hz"].values())  # the extended range measures every cut-off
    assert data["bandwidth_sensitivity"]["rows"]
    for r in rows:
        assert math.isfinite(r["model"]) and math.isfinite(r["paper"])
        assert math.isclose(r["difference"], r["model"] - r["paper"], abs_tol=1e-12)
        assert r["explanation"]
    page = (tmp_path / "report.html").read_text()
    table1 = page[page.index("<h2>Table I</h2>"):]
    table1 = table1[: table1.index("<h2>", 5)]
    assert "e-1" not in table1  # no float noise (−1.78e-15) in the difference column
    from origami_haptics.paper.html import _diff

    assert _diff(57.385, 57.385 + 1e-14) == "0" and _diff(1.25, 1.0) == "+0.25"
    assert any(f.endswith("force_maps_neutral.png") for f in data["figures"])
    assert all(f.startswith("/") for f in data["figures"])
    assert page.count("data:image/png;base64,") >= 5
    assert "http://" not in page and "https://" not in page  # opens offline: nothing fetched
    assert (tmp_path / "report.txt").read_text().startswith("origami-haptics reproduction")
    _report_lines_explain_themselves(tmp_path, data)


def _report_lines_explain_themselves(out, data):
    """Issue 26 item 4: the report's surprising lines carry their reason, and the README's demo numbers are the
    report's (same run of ohd reproduce --quick as above)."""
    import re
    from pathlib import Path

    text = (out / "report.txt").read_text(encoding="utf-8").splitlines()

    def line(start, after=None):
        lines = text[text.index(after):] if after else text
        return next(ln for ln in lines if ln.strip().startswith(start))

    spec = {r["item"]: r for r in data["specification"]}["gear ratio"]
    if spec["model"] != spec["paper"]:
        assert "exact ratio" in line("gear ratio") and "nominal" in line("gear ratio")
    aware = next(k for k in data["forces"] if k.startswith("neutral") and "friction-aware" in k)
    table = data["forces"][aware]
    head = next(ln for ln in text if ln.strip().startswith(f"at the {aware}"))
    for key, name in (("-y", "max force −y"), ("theta+", "max torque θ+")):
        v, o = table[key], table[{"-y": "+y", "theta+": "theta-"}[key]]
        if abs(v["model"] - v["paper_mean"]) > 2 * v["paper_std"] and abs(abs(v["model"]) - abs(o["model"])) < 1e-6:
            assert "symmetric" in line(name, head), line(name, head)
    joined = "\n".join(text)
    assert "within the paper's 0.1–15 Hz: above 15 Hz" not in joined and "\n  within 1 Hz of the paper's" not in joined
    assert all(f"{d:<6} −3 dB" in joined for d in ("x", "y", "z", "theta"))
    if all(r["peak_db"] <= 0.005 for r in data["bandwidth_sensitivity"]["rows"]):
        assert "peak [dB]" not in joined and "no variant has a resonance peak" in joined
    for name in ("surface", "pick"):  # an achieved peak above the desired one always says why
        for ph in data["demo_comparisons"][name]["phases"]:
            if ph["achieved_over_desired"] is not None and ph["achieved_over_desired"] > 1.0:
                assert any(r.startswith("above desired") for r in ph["reasons"]), ph
    # the README's surface-demo torque numbers are this run's
    readme = (Path(__file__).parents[1] / "README.md").read_text(encoding="utf-8")
    m = re.search(r"twist the rendering asks for\s+([\d.]+)\s+N·mm\s.*?the clip rule commands\s+([\d.]+)\s+N·mm\s+and\s+"
                  r"the\s+pad\s+receives\s+([\d.]+)\s+N·mm", readme, re.S)
    assert m, "README: the surface demo's torque sentence"
    twist = next(p for p in data["demo_comparisons"]["surface"]["phases"]
                 if p["phase"].startswith("twist") and p["component"] == "Mz")
    rendered = float(re.search(r"rendered up to ([\d.]+)", " ".join(twist["reasons"])).group(1))
    assert float(m.group(1)) == round(rendered, 1)
    assert float(m.group(2)) == round(twist["desired_peak"], 1) and float(m.group(3)) == round(twist["achieved_peak"], 1)
