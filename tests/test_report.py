"""ohd reproduce: every number it promises is computed, finite and stands next to the paper's."""

import json
import math

from origami_haptics.cli.main import main


def test_reproduce_writes_every_number(tmp_path, capsys):
    assert main(["reproduce", "--quick", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "results.json").read_text())
    for row in data["specification"]:
        assert math.isfinite(row["model"]) and math.isfinite(row["paper"])
    for row in data["kinematics"]:
        assert row["max_q_error_deg"] < 1e-5 and row["fk_round_trip_error_m"] < 1e-12
        assert row["fk_real_solutions"] >= 1
    tables = [v for k, v in data["forces"].items() if k not in ("note", "current_limit_A")]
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
    assert {"Table I", "Table II", "Fig. 5 workspace", "Fig. 4 bandwidth"} <= sections
    for r in rows:
        assert math.isfinite(r["model"]) and math.isfinite(r["paper"])
        assert math.isclose(r["difference"], r["model"] - r["paper"], abs_tol=1e-12)
        assert r["explanation"]
    page = (tmp_path / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 5
    assert "http://" not in page and "https://" not in page  # opens offline: nothing fetched
    assert (tmp_path / "report.txt").read_text().startswith("origami-haptics reproduction")
