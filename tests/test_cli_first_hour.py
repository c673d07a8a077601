"""Issue 26, "the first hour": what a newcomer trips over at the command line. Each test fails on the behaviour the
issue describes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from origami_haptics.cli.main import main


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


# ------------------------------------------------------------------------- 1: a run owns its log folder


def test_a_second_run_cannot_damage_the_first_runs_log(capsys, tmp_path, monkeypatch):
    from origami_haptics.device.runlog import RunLog, RunLogger

    # parts every 5 ms of wall time: the 1 s simulated run writes several however fast the machine runs it
    monkeypatch.setattr(RunLogger.__init__, "__kwdefaults__",
                        {**RunLogger.__init__.__kwdefaults__, "flush_interval": 0.005})

    out = str(tmp_path / "r")
    base = ("run", "--clock", "sim", "--yes", "--log-writer", "thread", "--out", out)
    code, _, err = run(capsys, *base, "--duration", "1.0")
    assert code == 0, err
    first = RunLog.read(tmp_path / "r" / "log")
    n_parts = len(list((tmp_path / "r" / "log").glob("part-*.parquet")))
    assert n_parts >= 2  # else a shorter second run could not leave the first one's higher-numbered parts
    # a shorter second run into the same folder is refused, naming the option, and the first log is intact
    code, _, err = run(capsys, *base, "--duration", "0.05")
    assert code == 1 and "--overwrite" in err and "already holds" in err
    again = RunLog.read(tmp_path / "r" / "log")
    assert again.records == first.records
    # with --overwrite the folder holds the new run's log alone, readable, and the run says so
    code, _, err = run(capsys, *base, "--duration", "0.05", "--overwrite")
    assert code == 0, err
    assert "deleted the earlier log" in err
    new = RunLog.read(tmp_path / "r" / "log")
    assert new.records < first.records and new.columns["t_s"][-1] <= 0.05 + 1e-9


def test_the_library_refuses_a_log_folder_that_holds_a_log(tmp_path):
    from origami_haptics.device.runlog import LogError, RunLogger, clear_log_folder, read_log

    with RunLogger(tmp_path, ["t_s", "v"], flush_interval=0.01) as lg:
        for k in range(5):
            lg.log((k * 1.0, 0.0))
    with pytest.raises(LogError, match="already holds a log"):
        RunLogger(tmp_path, ["t_s", "v"])
    (tmp_path / "notes.txt").write_text("kept")
    assert clear_log_folder(tmp_path) >= 1
    assert (tmp_path / "notes.txt").exists()  # only the log's parts go
    with RunLogger(tmp_path, ["t_s", "v"]) as lg:
        lg.log((0.5, 1.0))
    assert read_log(tmp_path).num_rows == 1


# ------------------------------------------------------------- 2: errors in the units the user typed


@pytest.mark.parametrize("argv, says, not_says", [
    (("ik", "0", "0", "-210", "0"), "z = -210 mm is beyond ±200 mm", ("-0.21 m", "did you pass millimetres")),
    (("ik", "0", "0", "-21", "400"), "θ = 400° is beyond ±360°", ("rad", "did you pass degrees")),
    (("jacobian", "0", "0", "-21", "-400"), "θ = -400° is beyond ±360°", ("rad",)),
    (("forces", "0", "300", "-21", "0"), "y = 300 mm is beyond ±200 mm", (" m,", "0.3")),
    (("fk", "45", "45", "45", "400", "--no-limits"), "q4 = 400° is beyond ±360°", ("rad",)),
])
def test_errors_speak_the_units_typed(capsys, argv, says, not_says):
    code, _, err = run(capsys, *argv)
    assert code == 1 and says in err, err
    for bad in not_says:
        assert bad not in err, err


@pytest.mark.parametrize("cmd", ["ik", "jacobian", "forces"])
def test_metres_at_the_command_line_get_a_hint(capsys, cmd):
    code, _, err = run(capsys, cmd, "0.002", "-0.0015", "-0.021", "10")
    assert code == 1 and "unreachable" in err and "did you pass metres?" in err and "2 -1.5 -21" in err, err
    # the same pose in millimetres is fine, and an unreachable pose in mm gets no metres hint
    assert run(capsys, cmd, "2", "-1.5", "-21", "10")[0] == 0
    code, _, err = run(capsys, cmd, "0", "0", "-60", "0")
    assert code == 1 and "metres" not in err


def test_batch_rows_speak_the_files_units(capsys, tmp_path):
    poses = tmp_path / "p.csv"
    poses.write_text("x_mm,y_mm,z_mm,theta_deg\n0,0,-210,0\n0.002,-0.0015,-0.021,10\n2,-1.5,-21,10\n0,0,-21,400\n")
    out = tmp_path / "q.csv"
    code, _, _ = run(capsys, "ik", "--input", str(poses), "--output", str(out))
    rows = out.read_text().splitlines()[1:]
    assert code == 1 and len(rows) == 4
    assert "-210 mm is beyond ±200 mm" in rows[0] and "did you pass metres?" in rows[1]
    assert rows[2].split(",")[4] == "1" and "400° is beyond ±360°" in rows[3]


def test_the_library_keeps_its_si_messages():
    from origami_haptics.errors import OrigamiHapticsError
    from origami_haptics.mechanism import kinematics as kin
    from origami_haptics.model.params import default_model

    with pytest.raises(OrigamiHapticsError, match=r"z = -0.21 m .*did you pass millimetres"):
        kin.ik(default_model(), np.array([0.0, 0.0, -0.21, 0.0]))


# -------------------------------------------------------------------- 3: the README and the commands agree


def test_forces_prints_the_friction_aware_table_too(capsys):
    from origami_haptics.mechanism.statics import force_capability
    from origami_haptics.model.params import default_model

    code, out, _ = run(capsys, "forces", "--json")
    data = json.loads(out)
    m = default_model()
    aware = force_capability(m, np.array(m.limits.neutral_pose), friction=True).row("combined")
    free = force_capability(m, np.array(m.limits.neutral_pose)).row("combined")
    assert code == 0 and aware["F+z"] < free["F+z"]
    assert data["limits_friction_aware"]["combined"]["F+z_N"] == pytest.approx(aware["F+z"])
    assert data["limits"]["combined"]["F+z_N"] == pytest.approx(free["F+z"])
    # Table II is compared with the friction-aware figure, as ohd reproduce does
    assert data["paper_table_II"]["+z"]["model"] == pytest.approx(aware["F+z"])
    code, out, _ = run(capsys, "forces")
    assert "friction-aware" in out and "frictionless" in out and f"{aware['F+z']:10.3f}" in out


def test_bandwidth_runs_to_50_hz_as_the_readme_says():
    from origami_haptics.cli.bandwidth import _protocol
    from origami_haptics.cli.main import build_parser
    from origami_haptics.experiments.bandwidth import PAPER_FREQUENCIES

    readme = (Path(__file__).parents[1] / "README.md").read_text(encoding="utf-8")
    assert "ohd bandwidth                         # 4 DoF × the paper's frequencies (extended to 50 Hz)" in readme
    f = _protocol(build_parser().parse_args(["bandwidth"])).frequencies
    assert set(PAPER_FREQUENCIES) <= set(f) and max(f) == 50.0 and list(f) == sorted(f)
    # a sampled tracker: the default list stops below its Nyquist rate (the README's --tracker-rate 100 example)
    f = _protocol(build_parser().parse_args(["bandwidth", "--tracker-rate", "100"])).frequencies
    assert max(f) < 50.0 and max(f) >= 40.0 and set(PAPER_FREQUENCIES) <= set(f)
    # the paper's own range is still one option away
    f = _protocol(build_parser().parse_args(["bandwidth", "--frequencies", "1", "15"])).frequencies
    assert f == (1.0, 15.0)


@pytest.mark.parametrize("cmd", ["optimise", "sweep"])
def test_a_missing_design_space_says_to_write_the_template(capsys, tmp_path, monkeypatch, cmd):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "design", cmd, "space.toml", "--out", "opt")
    assert code == 1 and "ohd design template --output space.toml" in err, err
    # and the advice works: the template written there is a space the command accepts
    assert run(capsys, "design", "template", "--output", "space.toml")[0] == 0
    from origami_haptics.cli.design import _space

    assert _space("space.toml").name == "default"


def test_model_show_names_the_file_as_the_source_of_what_it_changed(capsys):
    ex = str(Path(__file__).parents[1] / "examples" / "long_rods.toml")
    code, out, _ = run(capsys, "model", "show", "--model", ex, "--json")
    fields = {(f["section"], f["field"]): f for f in json.loads(out)["fields"]}
    rod = fields[("geometry", "rod_length")]
    assert code == 0 and rod["value"] == "18" and "Table I" not in rod["source"]
    assert rod["source"].startswith(f"set in {ex}") and "15 mm" in rod["source"]
    # what the file leaves alone keeps the paper's source
    assert "Table I" in fields[("geometry", "arm_length")]["source"]


# ------------------------------------------------------------------------------ 4: the report's progress


def test_the_progress_display_names_the_demos_while_they_run(monkeypatch, tmp_path):
    import io

    import origami_haptics.experiments.demos as demos
    import origami_haptics.paper.demo_compare as dc
    from origami_haptics.cli._common import Progress
    from origami_haptics.paper import reproduce as rep

    stream = io.StringIO()
    progress = Progress(stream=stream)
    bw = progress.stage("bandwidth", 2, "run")
    bw(2)  # the bandwidth stage has finished: "bandwidth: 100%" is the last line so far
    seen = []

    class Res:
        def __init__(self, name):
            self.name = name

        def to_dict(self):
            return {}

    def fake(name):
        def run(model, **kw):
            seen.append(stream.getvalue().splitlines()[-1])  # what the display shows while this demo runs
            return Res(name)
        return run

    monkeypatch.setattr(demos, "run_surface_demo", fake("surface"))
    monkeypatch.setattr(demos, "run_pick_demo", fake("pick"))
    monkeypatch.setattr(dc, "compare_demo", lambda model, res: {})
    import origami_haptics.experiments.tracking as tracking

    class Margins:  # the loop's margins are computed once before the demos: not what this test is about
        def to_dict(self):
            return {}

    monkeypatch.setattr(tracking, "position_loop_margins", lambda model: Margins())
    rep._demos(None, None, [], progress.stage("VR demos (surface, pick)", 2, "demo"))
    assert len(seen) == 2 and all(s.startswith("VR demos") for s in seen), seen
    assert "bandwidth: 100%" not in seen[0]
