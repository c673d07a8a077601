"""Issue 14: the command line a careless user cannot misuse. One test (or more) per item; each fails on the
behaviour the issue describes."""

from __future__ import annotations

import argparse
import io
import json
import re
from pathlib import Path

import numpy as np
import pytest

from origami_haptics.cli import _common
from origami_haptics.cli.main import build_parser, main


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def usage_error(capsys, *argv):
    """(exit code, standard error) of a command that ends in argparse's SystemExit (usage error or --help)."""
    with pytest.raises(SystemExit) as info:
        main(list(argv))
    return info.value.code, capsys.readouterr().err


def _subcommands(parser=None, prefix=()):
    parser = parser or build_parser()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sp in action.choices.items():
                yield (*prefix, name)
                yield from _subcommands(sp, (*prefix, name))


SUBCOMMANDS = list(_subcommands())


# ------------------------------------------------------------------------------------- help and usage errors


def test_every_command_is_covered():
    assert {"ik", "fk", "jacobian", "forces", "workspace", "bandwidth", "demo", "force-table", "calibrate", "run",
            "stop", "replay", "reproduce", ("model", "show")} <= {c if len(c) > 1 else c[0] for c in SUBCOMMANDS}


@pytest.mark.parametrize("cmd", SUBCOMMANDS, ids=" ".join)
def test_help_of_every_subcommand(capsys, cmd):
    code, _ = usage_error(capsys, *cmd, "--help")
    assert code == 0


@pytest.mark.parametrize("cmd", SUBCOMMANDS, ids=" ".join)
def test_help_names_the_command(capsys, cmd):
    with pytest.raises(SystemExit):
        main([*cmd, "--help"])
    out = capsys.readouterr().out
    assert out.startswith(f"usage: ohd {' '.join(cmd)}") and "('" not in out  # no tuple metavar


@pytest.mark.parametrize("argv, words", [
    (["jacobian"], "expected 4 numbers X Y Z THETA (mm, mm, mm, degrees), got 0"),
    (["jacobian", "0", "0", "-21"], "got 3"),
    (["jacobian", "abc", "0", "-21", "0"], "'abc' is not a number"),
    (["ik", "0", "0", "-21"], "got 3"),
    (["fk", "45", "45"], "expected 4 numbers Q1 Q2 Q3 Q4 (degrees), got 2"),
    (["forces", "1", "2", "3", "4", "5"], "got 5"),
])
def test_usage_errors_print_the_subcommands_usage(capsys, argv, words):
    code, err = usage_error(capsys, *argv)
    assert code == 2
    assert err.startswith(f"usage: ohd {argv[0]} ") and f"ohd {argv[0]}: error: " in err and words in err
    assert "('X'" not in err and "Traceback" not in err


# ----------------------------------------------------------------------------------------- negative numbers


@pytest.mark.parametrize("z", ["-2.1e1", "-21.", "-21.0", "-2.1E+1", "-210e-1"])
def test_negative_numbers_in_every_spelling(capsys, z):
    code, out, _ = run(capsys, "ik", "2", "-1.5", z, "10", "--json")
    assert code == 0
    assert np.allclose(json.loads(out)["q_deg"], [48.719949, 50.230104, 50.097394, 37.654279], atol=5e-6)


@pytest.mark.parametrize("value", ["-inf", "inf", "nan", "-Infinity"])
def test_non_finite_numbers_are_refused_by_name(capsys, value):
    code, err = usage_error(capsys, "ik", "0", "0", value, "0")
    assert code == 2 and f"{value!r} is not a finite number" in err and "unrecognized" not in err


def test_negative_numbers_in_options():
    # an option taking numbers: -3.2e1 is its value, not an unknown option
    parser = build_parser()
    args = parser.parse_args(["workspace", "--z", "-3.2e1", "-1.e1", "--theta", "-45.", "45"])
    assert args.z == [-32.0, -10.0] and args.theta == [-45.0, 45.0]


# ------------------------------------------------------------------------------------------ output locations


@pytest.fixture
def no_work(monkeypatch):
    """Make every long computation fail loudly: an output location must be refused before any of them runs."""
    def boom(*a, **k):
        raise AssertionError("work started before the output location was checked")

    import origami_haptics.experiments.bandwidth as bw
    import origami_haptics.experiments.demos as demos
    import origami_haptics.model as model
    import origami_haptics.paper.reproduce as rep
    import origami_haptics.workspace.analysis as ws

    for mod, name in ((rep, "reproduce"), (ws, "analyse_workspace"), (bw, "run_bandwidth"),
                      (demos, "run_surface_demo"), (demos, "run_pick_demo"), (model, "save_model")):
        monkeypatch.setattr(mod, name, boom)


def _bad_locations(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("x")
    cases = {"existing file": (str(afile), "exists and is not a folder"),
             "under a file": (str(afile / "sub"), f"{afile} is a file, not a folder")}
    if Path("/proc").is_dir():
        cases["virtual file system"] = ("/proc/ohd-x", "cannot create the folder")
    return cases


@pytest.mark.parametrize("cmd", [["reproduce", "--quick"], ["workspace"], ["bandwidth", "--quiet"],
                                 ["demo", "surface"], ["demo", "pick"]], ids=" ".join)
def test_out_folders_are_checked_before_any_work(capsys, tmp_path, no_work, cmd):
    for what, (path, words) in _bad_locations(tmp_path).items():
        code, out, err = run(capsys, *cmd, "--out", path)
        assert code == 1, what
        assert err.strip() == err.strip().splitlines()[0] and f"--out {path}: {words}" in err, (what, err)


@pytest.mark.parametrize("cmd, option", [(["model", "save"], None), (["ik", "--input", "POSES", "--output"], "--output"),
                                         (["fk", "--input", "LEGS", "--output"], "--output")], ids=str)
def test_out_files_are_checked_before_any_work(capsys, tmp_path, no_work, cmd, option):
    poses = tmp_path / "p.csv"
    poses.write_text("1,2,-21,0\n")
    argv = [str(poses) if c in ("POSES", "LEGS") else c for c in cmd]
    label = option or "model save"
    for path, words in ((str(tmp_path), "is a folder; give a file name"),
                        (str(tmp_path / "nope" / "f.csv"), f"the folder {tmp_path / 'nope'} does not exist"),
                        (str(poses / "f.csv"), f"{poses} is a file, not a folder")):
        code, out, err = run(capsys, *argv, path)
        assert code == 1 and f"{label} {path}: {words}" in err and len(err.strip().splitlines()) == 1, err


def test_check_out_dir_creates_and_probes(tmp_path):
    p = _common.check_out_dir(tmp_path / "a" / "b")
    assert p.is_dir() and list(p.iterdir()) == []  # the probe file is gone


# -------------------------------------------------------------------------------- OSErrors are not tracebacks


@pytest.mark.parametrize("exc, words", [
    (PermissionError(13, "Permission denied", "/some/log"), "Permission denied: /some/log"),
    (OSError(28, "No space left on device"), "No space left on device"),
])
def test_oserrors_are_one_line(capsys, monkeypatch, exc, words):
    from origami_haptics.cli import kinematics

    def raise_it(args):
        raise exc

    monkeypatch.setattr(kinematics, "_cmd_ik", raise_it)
    code, out, err = run(capsys, "ik", "0", "0", "-21", "0")
    assert code == 1 and err == f"ohd: error: {words}\n"


def test_log_error_is_one_line(capsys, monkeypatch):
    from origami_haptics.cli import device
    from origami_haptics.device.runlog import LogError

    def raise_it(args):
        raise LogError("cannot write log part /x/log/part-000001.parquet: Read-only file system")

    monkeypatch.setattr(device, "_cmd_replay", raise_it)
    code, out, err = run(capsys, "replay", "somewhere")
    assert code == 1 and err == "ohd: error: cannot write log part /x/log/part-000001.parquet: Read-only file system\n"


def test_broken_pipe_is_quiet(capsys, monkeypatch):
    from origami_haptics.cli import kinematics

    def raise_it(args):
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(kinematics, "_cmd_ik", raise_it)
    code, out, err = run(capsys, "ik", "0", "0", "-21", "0")
    assert code == 1 and err == ""


# ----------------------------------------------------------------------------------------- fk and leg limits


@pytest.mark.parametrize("q, legs", [
    (["100", "100", "100", "100"], "leg 1 at 100°, leg 2 at 100°, leg 3 at 100°, leg 4 at 100°"),
    (["-45", "-45", "-45", "-45"], "leg 1 at -45°, leg 2 at -45°, leg 3 at -45°, leg 4 at -45°"),
    (["45.7", "45.7", "45.7", "88"], "leg 4 at 88°"),
])
def test_fk_says_which_legs_are_outside_their_limits(capsys, q, legs):
    code, out, err = run(capsys, "fk", *q)
    assert code == 1 and out == ""
    assert f"{legs} outside the leg-angle limits 27..87°" in err and "--no-limits" in err
    if "leg 1" not in legs:
        assert "leg 1" not in err


def test_fk_no_limits_solves_and_still_says_it(capsys):
    code, out, _ = run(capsys, "fk", "45.7", "45.7", "45.7", "88", "--no-limits", "--json")
    data = json.loads(out)
    assert code == 0 and "leg 4 at 88°" in data["outside_limits"] and data["solutions"]


# ------------------------------------------------------------------------------- batches: --json, exit codes


def test_ik_batch_json(capsys, tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("x_mm,y_mm,z_mm,theta_deg\n2,-1.5,-21,10\n0,0,-40,0\n")
    code, out, err = run(capsys, "ik", "--input", str(f), "--json")
    data = json.loads(out)  # JSON, not CSV
    assert code == 1 and data["count"] == 2 and data["failed"] == 1
    assert data["rows"][0]["ok"] == 1 and data["rows"][0]["q1_deg"] == pytest.approx(48.719949, abs=5e-6)
    assert data["rows"][1]["ok"] == 0 and data["rows"][1]["q1_deg"] is None and "leg 1" in data["rows"][1]["reason"]
    assert "1 of 2 poses ok, 1 failed" in err


def test_fk_batch_json_and_exit_code(capsys, tmp_path):
    f = tmp_path / "q.csv"
    f.write_text("q1_deg,q2_deg,q3_deg,q4_deg\n45.7,45.7,45.7,45.7\n30,85,30,85\n45,45,45,100\n")
    code, out, err = run(capsys, "fk", "--input", str(f), "--json")
    rows = json.loads(out)["rows"]
    assert code == 1  # the old code exited 0 with an unsolvable row
    assert [r["ok"] for r in rows] == [1, 0, 0]
    assert "no real pose in the device's assembly mode" in rows[1]["reason"]
    assert "leg 4 at 100° outside the leg-angle limits" in rows[2]["reason"] and rows[2]["n_solutions"] is None
    assert "1 of 3 leg-angle vectors ok, 2 failed" in err


def test_batch_csv_to_stdout_marks_rows_and_counts_on_stderr(capsys, tmp_path):
    f = tmp_path / "q.csv"
    f.write_text("45.7,45.7,45.7,45.7\n30,85,30,85\n")
    code, out, err = run(capsys, "fk", "--input", str(f))
    lines = out.splitlines()
    assert code == 1 and lines[0] == "x_mm,y_mm,z_mm,theta_deg,n_solutions,ok,reason"
    assert lines[1].split(",")[5] == "1" and lines[2].startswith(",,,,0,0,")  # 0 real solutions, failed
    assert err.strip() == "ohd: 1 of 2 leg-angle vectors ok, 1 failed"


def test_batch_rule_is_in_the_help(capsys):
    for cmd in ("ik", "fk"):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        out = " ".join(capsys.readouterr().out.split())
        assert "exit status is 1 if any row failed" in out and "ok = 1 or 0" in out


def test_header_order_is_respected(capsys, tmp_path):
    """The issue's case: header y,x,z,theta used to swap x and y silently."""
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text("x,y,z,theta\n2,-1.5,-21,10\n")
    b.write_text("y,x,z,theta\n-1.5,2,-21,10\n")
    _, out_a, _ = run(capsys, "ik", "--input", str(a), "--json")
    _, out_b, _ = run(capsys, "ik", "--input", str(b), "--json")
    assert json.loads(out_a)["rows"] == json.loads(out_b)["rows"]
    assert json.loads(out_a)["rows"][0]["q1_deg"] == pytest.approx(48.719949, abs=5e-6)


# ------------------------------------------------------------------------------------------ tracker files


@pytest.fixture
def no_demo(monkeypatch):
    import origami_haptics.experiments.demos as demos

    def boom(*a, **k):
        raise AssertionError("the demo ran on a bad tracker file")

    monkeypatch.setattr(demos, "run_surface_demo", boom)


def test_tracker_in_mm_is_refused_with_a_hint(capsys, tmp_path, no_demo):
    f = tmp_path / "mm.csv"
    f.write_text("t,x,y,z,qw,qx,qy,qz\n" + "\n".join(f"{t / 100},0,0,{20 - t / 10},1,0,0,0" for t in range(50)) + "\n")
    code, out, err = run(capsys, "demo", "surface", "--tracker", str(f), "--out", str(tmp_path / "o"))
    assert code == 1 and "implausible in metres" in err and "millimetres" in err and "divide" in err


def test_tracker_in_mm_is_refused_by_ohd_run_before_the_device_moves(capsys, tmp_path):
    f = tmp_path / "mm.csv"
    f.write_text("t,x,y,z,qw,qx,qy,qz\n" + "\n".join(f"{t / 100},0,0,{20 - t / 10},1,0,0,0" for t in range(50)) + "\n")
    scene = tmp_path / "scene.toml"
    scene.write_text('[[objects]]\ntype = "plane"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\n')
    code, out, err = run(capsys, "run", "--clock", "sim", "--duration", "0.05", "--scene", str(scene), "--tracker",
                         str(f), "--yes", "--out", str(tmp_path / "r"))
    assert code == 1 and "implausible in metres" in err and "Traceback" not in err and "ran " not in out


def test_tracker_gap_error_names_the_flag(capsys, tmp_path, no_demo):
    f = tmp_path / "gap.csv"
    f.write_text("0,0,0,0.02,1,0,0,0\n0.5,0,0,0.02,1,0,0,0\n")
    code, out, err = run(capsys, "demo", "surface", "--tracker", str(f), "--out", str(tmp_path / "o"))
    assert code == 1 and "gap of 0.500 s" in err and "--allow-gaps" in err and "pass allow_gaps" not in err


# ------------------------------------------------------------------------------------------------ model files


def test_non_utf8_model_file_is_named(capsys, tmp_path):
    f = tmp_path / "latin1.toml"
    f.write_bytes('name = "Gerät"\n'.encode("latin-1"))
    code, out, err = run(capsys, "model", "show", "--model", str(f))
    assert code == 1 and str(f) in err and "not UTF-8" in err and "Traceback" not in err


@pytest.mark.parametrize("text, words", [
    ("[geometry]\nrod_length = 18\n", "geometry.rod_length = 18 m"),
    ("[geometry]\narm_length = 17.5\n", "geometry.arm_length = 17.5 m"),
])
def test_lengths_in_mm_get_a_metres_hint(capsys, tmp_path, text, words):
    f = tmp_path / "mm.toml"
    f.write_text(text)
    code, out, err = run(capsys, "model", "show", "--model", str(f))
    assert code == 1 and str(f) in err and words in err and "lengths in a model file are in metres" in err


def test_no_hint_for_a_model_error_that_is_not_a_unit_slip(capsys, tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[geometry]\nrod_length = 0.001\n")
    code, out, err = run(capsys, "model", "show", "--model", str(f))
    assert code == 1 and "hint:" not in err


# ---------------------------------------------------------------------------------------------- run-log hint


def test_run_log_hint_points_at_what_is_installed():
    import tomllib

    deps = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]["dependencies"]
    assert any(d.startswith("pyarrow") for d in deps)
    if not any(d.startswith("pandas") for d in deps):
        assert "pandas" not in _common.RUN_LOG_HINT
    assert "pyarrow.parquet.read_table(folder)" in _common.RUN_LOG_HINT


def test_ohd_run_prints_a_hint_that_works(capsys, tmp_path):
    code, out, err = run(capsys, "run", "--duration", "0.05", "--clock", "sim", "--yes", "--out", str(tmp_path / "r"))
    assert code == 0, err
    assert "pandas" not in out and "pyarrow" in out


def test_ohd_run_checks_its_folder_before_homing(capsys, tmp_path):
    (tmp_path / "f").write_text("a file")
    code, out, err = run(capsys, "run", "--duration", "0.05", "--clock", "sim", "--yes", "--out", str(tmp_path / "f"))
    assert code == 1 and "exists and is not a folder" in err and "Traceback" not in err


# ----------------------------------------------------------------------------------------------- reproduce


def test_reproduce_lists_every_file_with_absolute_paths(capsys, tmp_path, monkeypatch):
    import origami_haptics.paper.reproduce as rep

    def fake_reproduce(model, *, quick, out_dir, progress, bandwidth_progress, demo_progress=None):
        for sub, name in (("workspace", "slice.png"), ("demos", "demo_surface.csv"), ("bandwidth", "bode.png")):
            (out_dir / sub).mkdir(parents=True, exist_ok=True)
            (out_dir / sub / name).write_text("x")
        return "REP"

    def fake_save(r, out_dir):
        paths = [out_dir / "results.json", out_dir / "report.txt"]
        for p in paths:
            p.write_text("{}")
        return paths

    monkeypatch.setattr(rep, "reproduce", fake_reproduce)
    monkeypatch.setattr(rep, "save", fake_save)
    monkeypatch.setattr(rep, "write_text_report", lambda r: "REPORT")
    out_dir = tmp_path / "o"
    out_dir.mkdir()
    (out_dir / "old.txt").write_text("from an earlier run")  # not written by this run: not listed
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "reproduce", "--quick", "--out", "o")
    listed = [Path(line.strip()) for line in out.splitlines() if line.startswith("  ")]
    assert code == 0 and f"wrote 5 files into {out_dir.resolve()}" in out
    assert all(p.is_absolute() and p.exists() for p in listed)
    assert {p.name for p in listed} == {"slice.png", "demo_surface.csv", "bode.png", "results.json", "report.txt"}


# ------------------------------------------------------------------------------------------------ progress


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _drive(progress):
    a = progress.stage("workspace", 1000, "pose")
    b = progress.stage("bandwidth", 8, "run")
    for _ in range(10):
        a(100)
    for _ in range(8):
        b(1)
    progress.close()


def test_progress_is_plain_lines_when_not_a_terminal():
    s = io.StringIO()
    _drive(_common.Progress(stream=s))
    text = s.getvalue()
    assert "\r" not in text and "\x1b" not in text
    lines = text.splitlines()
    assert lines[0] == "workspace: 1,000 poses" and lines[-1] == "bandwidth: 100% (8 of 8 runs)" and len(lines) == 10


def test_progress_is_one_bar_at_a_time_on_a_terminal():
    s = _Terminal()
    p = _common.Progress(stream=s)
    a = p.stage("workspace", 1000, "pose")
    b = p.stage("bandwidth", 8, "run")
    assert p._bar is None  # nothing opens before its stage starts
    a(100)
    first = p._bar
    b(1)
    assert first.disable or first.n == 100 and p._bar is not first  # the first bar closed, the second open
    p.close()
    assert "\x1b[A" not in s.getvalue()  # no cursor-up: bars do not share lines (tqdm position > 0 does that)


def test_reproduce_progress_on_a_terminal_has_no_stacked_bars(capsys, tmp_path, monkeypatch):
    import sys

    import origami_haptics.paper.reproduce as rep

    def fake_reproduce(model, *, quick, out_dir, progress, bandwidth_progress, demo_progress=None):
        for _ in range(5):
            progress(10)
        for _ in range(3):
            bandwidth_progress(1)
        return "REP"

    monkeypatch.setattr(rep, "reproduce", fake_reproduce)
    monkeypatch.setattr(rep, "save", lambda r, out_dir: [])
    monkeypatch.setattr(rep, "write_text_report", lambda r: "REPORT")
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    assert main(["reproduce", "--quick", "--out", str(tmp_path / "o")]) == 0
    text = term.getvalue()
    assert "workspace" in text and "bandwidth" in text and "\x1b[A" not in text


def test_reproduce_progress_in_a_log_has_no_escape_codes(capsys, tmp_path, monkeypatch):
    import origami_haptics.paper.reproduce as rep

    def fake_reproduce(model, *, quick, out_dir, progress, bandwidth_progress, demo_progress=None):
        progress(1)
        bandwidth_progress(1)
        return "REP"

    monkeypatch.setattr(rep, "reproduce", fake_reproduce)
    monkeypatch.setattr(rep, "save", lambda r, out_dir: [])
    monkeypatch.setattr(rep, "write_text_report", lambda r: "REPORT")
    assert main(["reproduce", "--quick", "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err
    assert "\r" not in err and "\x1b" not in err and re.search(r"^workspace: ", err, re.M)


def test_a_row_the_api_refuses_fails_alone(capsys, tmp_path, monkeypatch):
    """If the API refuses a whole batch because of one row (a unit-slip check), only that row is marked failed."""
    from origami_haptics.mechanism import kinematics as kin

    real_ik, real_fk = kin.solve_ik, kin.fk_all_batch

    def strict_ik(model, pose, **kw):
        if np.any(np.abs(np.asarray(pose)[..., :3]) > 0.2):
            raise ValueError("pose beyond 0.2 m: a length in mm?")
        return real_ik(model, pose, **kw)

    def strict_fk(model, q):
        if np.any(np.abs(np.asarray(q)) > 2 * np.pi):
            raise ValueError("leg angle beyond 2π: degrees?")
        return real_fk(model, q)

    monkeypatch.setattr(kin, "solve_ik", strict_ik)
    monkeypatch.setattr(kin, "fk_all_batch", strict_fk)
    f = tmp_path / "p.csv"
    f.write_text("2,-1.5,-21,10\n500,0,-21,0\n")
    code, out, err = run(capsys, "ik", "--input", str(f), "--json")
    rows = json.loads(out)["rows"]
    assert code == 1 and [r["ok"] for r in rows] == [1, 0] and "500 mm is beyond ±200 mm" in rows[1]["reason"]
    g = tmp_path / "q.csv"
    g.write_text("45.7,45.7,45.7,45.7\n400,45,45,45\n")
    code, out, err = run(capsys, "fk", "--input", str(g), "--no-limits", "--json")
    rows = json.loads(out)["rows"]
    assert code == 1 and [r["ok"] for r in rows] == [1, 0] and "400° is beyond ±360°" in rows[1]["reason"]
