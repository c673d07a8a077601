"""ohd study on the command line: check, refusals, and run + analyse end to end (the README's commands run in
tests/test_examples.py; here a short study, to check the report's content)."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest
import tomli_w

from origami_haptics.cli.main import main
from origami_haptics.cli.study import expand_participants

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_check_prints_the_design(capsys):
    assert main(["study", "check", str(EXAMPLES / "study_torsion.toml"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["design_rows"] == 6 and d["trials_per_session"] == 3 * (24 + 2)
    assert d["orders"][0] == ["all", "normaltorsion", "torsiononly"]


def test_a_bad_study_file_is_one_line_naming_the_key(tmp_path, capsys):
    doc = tomllib.loads((EXAMPLES / "study_torsion.toml").read_text(encoding="utf-8"))
    doc["limits"]["normal_force"] = 3.0
    f = tmp_path / "s.toml"
    f.write_text(tomli_w.dumps(doc), encoding="utf-8")
    assert main(["study", "check", str(f)]) == 1
    err = capsys.readouterr().err
    assert "limits.normal_force = 3 N: more than the device" in err and "Traceback" not in err


@pytest.mark.parametrize("argv, match", [
    (["--participant", "sim", "--backend", "s826"], "needs --calibration FILE"),
    (["--participant", "sim", "--backend", "s826", "--clock", "sim"], "--clock sim runs in simulated time"),
    (["--participant", "Jane Doe"], "never a name"),
    (["--participant", "sim:5-2"], "1 ≤ A ≤ B"),
])
def test_runs_that_cannot_happen_are_refused(tmp_path, capsys, argv, match):
    code = main(["study", "run", str(EXAMPLES / "study_torsion.toml"), "--out", str(tmp_path), *argv])
    assert code == 1 and match in capsys.readouterr().err


def test_participant_ranges():
    assert expand_participants(["sim:2-4,lapse=0.1", "P01"]) == ["sim:2,lapse=0.1", "sim:3,lapse=0.1",
                                                                "sim:4,lapse=0.1", "P01"]


def test_analyse_without_sessions_is_refused(tmp_path, capsys):
    assert main(["study", "analyse", str(tmp_path), "--out", str(tmp_path / "r")]) == 1
    assert "no study session" in capsys.readouterr().err


@pytest.mark.heavy
def test_run_and_analyse_a_short_study(tmp_path, capsys):
    doc = tomllib.loads((EXAMPLES / "study_torsion.toml").read_text(encoding="utf-8"))
    doc["design"].update(trials_per_condition=10, practice_trials=0)
    doc["task"]["method"] = "constant"
    f = tmp_path / "short.toml"
    f.write_text(tomli_w.dumps(doc), encoding="utf-8")
    data, rep = tmp_path / "data", tmp_path / "rep"
    assert main(["study", "run", str(f), "--participant", "sim:1-2", "--out", str(data), "--json"]) == 0
    runs = json.loads(capsys.readouterr().out)["sessions"]
    assert [r["complete"] for r in runs] == [True, True]
    assert main(["study", "analyse", str(data), "--out", str(rep), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["fits"]) == 6 and {f["condition"] for f in d["fits"]} == {"all", "normaltorsion", "torsiononly"}
    for fit in d["fits"]:
        assert fit["ci"][0] <= fit["threshold"] <= fit["ci"][1]
    for name in ("results.json", "report.txt", "psychometric.png", "thresholds.png"):
        assert (rep / name).stat().st_size > 0
    text = (rep / "report.txt").read_text(encoding="utf-8")
    assert "repeated-measures ANOVA of threshold" in text and "N·mm" in text
