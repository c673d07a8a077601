"""The ohd command line: every command, JSON output, CSV batches, clear errors."""

import json

import numpy as np
import pytest

from origami_haptics.cli.main import main


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_model_show(capsys):
    code, out, _ = run(capsys, "model", "show")
    assert code == 0 and "arm_length" in out and "17.5 mm" in out and "docs/device-facts.md" in out
    code, out, _ = run(capsys, "model", "show", "--json")
    data = json.loads(out)
    assert any(f["field"] == "ratio" and f["value"] == "57.385" for f in data["fields"])


def test_model_save_then_load(capsys, tmp_path):
    path = tmp_path / "m.toml"
    code, out, _ = run(capsys, "model", "save", str(path))
    assert code == 0 and path.exists()
    code, out, _ = run(capsys, "model", "show", "--model", str(path))
    assert code == 0 and str(path) in out


def test_bad_model_file(capsys, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[geometry]\nrod_lenght = 0.02\n")
    code, _, err = run(capsys, "ik", "0", "0", "-21", "0", "--model", str(path))
    assert code == 1 and "unknown key(s) ['rod_lenght']" in err


def test_ik_json(capsys):
    code, out, _ = run(capsys, "ik", "2", "-1.5", "-21", "10", "--json")
    data = json.loads(out)
    assert np.allclose(data["q_deg"], [48.719949, 50.230104, 50.097394, 37.654279], atol=5e-6)
    assert len(data["psi_deg"]) == 4


def test_ik_unreachable_is_a_clear_error(capsys):
    code, _, err = run(capsys, "ik", "0", "0", "-40", "0")
    assert code == 1 and "unreachable" in err and "leg 1" in err


def test_ik_wrong_number_of_values(capsys):
    with pytest.raises(SystemExit) as info:
        main(["ik", "0", "0", "-21"])
    assert info.value.code == 2
    assert "4 numbers" in capsys.readouterr().err


def test_fk_marks_the_device_mode(capsys):
    code, out, _ = run(capsys, "fk", "74.42547", "74.42547", "74.42547", "74.42547", "--json")
    data = json.loads(out)
    assert len(data["solutions"]) == 2
    dev = [s for s in data["solutions"] if s["device_mode"]]
    assert len(dev) == 1 and np.allclose(dev[0]["pose_mm_deg"], [0, 0, -31, 0], atol=1e-4)


def test_jacobian_and_forces(capsys):
    code, out, _ = run(capsys, "jacobian", "0", "0", "-21", "0", "--json")
    data = json.loads(out)
    assert code == 0 and data["condition_number"] < 3 and data["distance_converged"]
    code, out, _ = run(capsys, "forces", "0", "0", "-21", "0", "--json")
    data = json.loads(out)
    assert data["limits"]["combined"]["F+z_N"] > 1.0
    assert data["paper_table_II"]["+z"]["paper_mean"] == 1.39
    code, out, _ = run(capsys, "forces")
    assert "neutral pose" in out and "Table II" in out


def test_csv_batches(capsys, tmp_path):
    poses = tmp_path / "poses.csv"
    poses.write_text("x_mm,y_mm,z_mm,theta_deg\n2,-1.5,-21,10\n0,0,-40,0\n-4,5,-25,-20\n")
    q = tmp_path / "q.csv"
    code, out, _ = run(capsys, "ik", "--input", str(poses), "--output", str(q))
    assert code == 1 and "2 of 3 poses ok, 1 failed" in out  # exit 1: not every pose was reachable
    rows = q.read_text().splitlines()
    assert rows[0] == "q1_deg,q2_deg,q3_deg,q4_deg,ok,reason"
    assert rows[2].endswith(",0,leg 1 cannot reach it (discriminant I² + J² − K² < 0)")
    # feed the reachable rows back through fk
    qin = tmp_path / "qin.csv"
    qin.write_text("\n".join(",".join(r.split(",")[:4]) for r in (rows[1], rows[3])) + "\n")
    back = tmp_path / "back.csv"
    code, out, _ = run(capsys, "fk", "--input", str(qin), "--output", str(back))
    assert code == 0
    vals = np.array([[float(v) for v in r.split(",")[:4]] for r in back.read_text().splitlines()[1:]])
    assert np.allclose(vals, [[2, -1.5, -21, 10], [-4, 5, -25, -20]], atol=1e-6)


@pytest.mark.parametrize(
    "content, fragment",
    [
        ("1,2,3\n", "row 1: expected 4 values"),
        ("x,y,z,theta\n1,2,three,4\n", "row 2, column 'z': 'three' is not a number"),
        ("x,y,z,t\n1,2,3,4\n", "unknown column(s) ['t']"),
        ("1,2,nan,4\n", "row 1: NaN or infinite value"),
        ("x,y,z,theta\n", "0 data row(s)"),
    ],
)
def test_csv_bad_rows(capsys, tmp_path, content, fragment):
    f = tmp_path / "in.csv"
    f.write_text(content)
    code, _, err = run(capsys, "ik", "--input", str(f))
    assert code == 1 and fragment in err and str(f) in err


def test_help_explains(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "mm, degrees" in out and "ik" in out and "fk" in out
