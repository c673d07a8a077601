"""Issue 26, "the first hour": what a newcomer trips over at the command line. Each test fails on the behaviour the
issue describes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from origami_haptics.cli.main import main


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


# ------------------------------------------------------------------------- 1: a run owns its log folder


def test_a_second_run_cannot_damage_the_first_runs_log(capsys, tmp_path):
    from origami_haptics.device.runlog import RunLog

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
