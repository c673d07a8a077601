"""A study session on a device ticked in real time (study.live): the simulated device on the wall clock as a
rehearsal of a real one, and the Sensoray 826 driver on its stand-in library.

Nothing here asserts on wall-clock time: the gap rule is off (``max_gap`` inf) and missed deadlines never stop the
loop, so a loaded machine only makes the loop slower. What is checked: every tick of a trial commands the trial's
profile, the finger's wrench is the one-sided skin model of the measured pose, every way out ends at zero current,
and the session's files are those of a simulated-time session.
"""

from __future__ import annotations

import ctypes
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from origami_haptics.cli.main import main
from origami_haptics.control.haptic import HapticPipeline, PipelineState
from origami_haptics.control.safety import SafetyLimits
from origami_haptics.errors import InputError, StudyFileError
from origami_haptics.sim import SimulatedBackend
from origami_haptics.study.discrimination import delivered_cue, trial_profile, trial_wrench
from origami_haptics.study.live import LiveSession
from origami_haptics.study.observer import SimulatedObserver
from origami_haptics.study.run import SimulatedParticipant, run_session
from origami_haptics.study.spec import DOFS, load_study

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def study(model):
    return load_study(EXAMPLES / "study_torsion.toml", model)


def _live(model, study, mask=None):
    """A simulated device homed at its retracted home pose with the finger's pad resting at neutral, enabled with
    the study's limits, on a live session whose loop never stops for time (no gap rule, no missed-deadline rule)."""
    home, neutral = np.array(model.limits.home_pose), np.array(model.limits.neutral_pose)
    be = SimulatedBackend(model, start_pose=home, fingerpad_rest=neutral)
    pipe = HapticPipeline(model, None, be, limits=study.limits.vector, soft_start=0.05, mask=mask,
                          safety=SafetyLimits(max_gap=math.inf))
    pipe.open()
    pipe.home(home, settle=1.0 / pipe.rate)
    pipe.enable()
    return LiveSession(pipe, max_missed=None)


def _skin(model, pose):
    """Independent of the pipeline's code: the pad's one-sided spring about the neutral pose."""
    fp, n = model.fingerpad, np.array(model.limits.neutral_pose)
    d = pose - n
    k = np.array([fp.stiffness] * 3 + [fp.torsional_stiffness])
    return np.where((d[:, 2] > 0)[:, None], k * d, 0.0)


def test_a_rehearsal_plays_every_trial_tick_for_tick_and_ends_at_zero_current(model, study, tmp_path):
    live = _live(model, study)
    r = live.run(lambda lv: run_session(study, "sim:1", tmp_path, model=model, max_trials=3, live=lv,
                                        backend="sim"))
    assert (r.done, r.stopped) == (3, None)
    assert live.stats.stop_reason == "the session ended"
    pipe = live.pipe
    assert pipe.state == PipelineState.HOMED and np.array_equal(pipe.backend.currents, np.zeros(4))
    folder = r.folder
    meta = json.loads((folder / "session.json").read_text())
    assert (meta["backend"], meta["clock"]) == ("sim", "wall")
    trials = pd.read_csv(next(folder.glob("*_trials.csv")))
    k = DOFS.index(study.task.cue)
    for row in trials.itertuples():
        ticks = pd.read_parquet(next(folder.glob("*_ticks")) / f"trial-{row.trial:04d}.parquet")
        want, plateau, baseline = trial_wrench(study.task, row.level, row.sign, pipe.rate)
        assert len(ticks) == row.ticks == want.shape[0]
        assert np.all(np.diff(ticks["t"]) > 0)  # one row per tick, in order
        # the masked, clipped command of each tick is the profile's (this condition keeps the cue's DoF)
        assert np.allclose(ticks[f"command_{'fx fy fz mz'.split()[k]}"], want[:, k], rtol=0, atol=1e-12)
        pose = ticks[["pose_x", "pose_y", "pose_z", "pose_theta"]].to_numpy()
        pad = ticks[["pad_fx", "pad_fy", "pad_fz", "pad_mz"]].to_numpy()
        assert np.allclose(pad, _skin(model, pose), rtol=1e-12, atol=1e-15)
        assert row.delivered == pytest.approx(delivered_cue(study.task, pad, plateau, baseline), rel=1e-12)
        # the cue reached the finger with its sign: torsion turned the measured pose the cue's way
        assert np.sign(row.delivered) == row.sign and abs(row.delivered) > 0.3 * row.level
    assert trial_profile(study.task, pipe.rate)[0].size == trials["ticks"].iloc[0]


class _StopInTrial(SimulatedParticipant):
    """Presses stop 0.15 s of pipeline time into the first trial."""

    def trial_started(self, info):
        self.stop_at = info["t_start"] + 0.15


def test_the_stop_button_in_a_trial_ends_the_session_at_zero_current_and_keeps_the_trials_ticks(model, study,
                                                                                                  tmp_path):
    live = _live(model, study)
    who = _StopInTrial(SimulatedObserver.of(study, 1, {}))
    r = live.run(lambda lv: run_session(study, "sim:1", tmp_path, model=model, live=lv, responder=who))
    assert r.done == 0 and "pressed stop" in r.stopped
    assert np.array_equal(live.pipe.backend.currents, np.zeros(4)) and live.pipe.state == PipelineState.HOMED
    assert "pressed stop" in live.pipe.fault
    kept = list(next(r.folder.glob("*_ticks")).glob("trial-0001-stopped.parquet"))
    assert len(kept) == 1
    ticks = pd.read_parquet(kept[0])
    assert 0 < len(ticks) < trial_profile(study.task, live.pipe.rate)[0].size  # stopped part-way
    assert ticks["t"].iloc[-1] < who.stop_at  # the tick at the press is not played: stop is checked before it


class _StopBetweenTrials(SimulatedParticipant):
    """Presses stop while the first answer is being given (the loop is idle between trials then)."""

    def answer(self, condition, delivered, rng):
        self.stop_at = -math.inf
        return super().answer(condition, delivered, rng)


def test_the_stop_button_between_trials_ends_the_loop_too(model, study, tmp_path):
    live = _live(model, study)
    who = _StopBetweenTrials(SimulatedObserver.of(study, 1, {}))
    r = live.run(lambda lv: run_session(study, "sim:1", tmp_path, model=model, live=lv, responder=who))
    assert r.done <= 1 and r.stopped is not None and "stop" in r.stopped
    assert "pressed stop" in live.stats.stop_reason  # between trials (the loop's idle tick saw it first) or in one
    assert np.array_equal(live.pipe.backend.currents, np.zeros(4))


def test_an_error_in_the_session_still_ends_the_loop_at_zero_current(model, study):
    live = _live(model, study)

    def session(lv):
        lv.settle(0.1)
        raise RuntimeError("the session's thread failed")

    with pytest.raises(RuntimeError, match="thread failed"):
        live.run(session)
    assert np.array_equal(live.pipe.backend.currents, np.zeros(4)) and live.pipe.state == PipelineState.HOMED


def test_a_bad_profile_is_refused_and_a_manipulation_study_needs_a_tracked_finger(model, study, tmp_path):
    live = _live(model, study)
    grasp = load_study(EXAMPLES / "study_grasp.toml", model)

    def session(lv):
        with pytest.raises(InputError, match=r"\(n ≥ 1, 4\)"):
            lv.play(np.zeros((3, 3)), None, None)
        with pytest.raises(StudyFileError, match="tracked finger"):
            run_session(grasp, "sim:1", tmp_path, model=model, live=lv)

    live.run(session)
    assert np.array_equal(live.pipe.backend.currents, np.zeros(4))


def test_set_mask_zeroes_the_masked_components_from_the_next_tick(model, study):
    live = _live(model, study)
    pipe = live.pipe
    pipe.command_wrench([0.2, 0.1, 0.5, 2e-3])
    for _ in range(200):
        rec = pipe.step(record=True)
    assert np.all(rec.wrench_desired != 0)
    pipe.set_mask((True, True, True, False))
    rec = pipe.step(record=True)
    assert rec.wrench_desired[3] == 0.0 and np.all(rec.wrench_desired[:3] != 0)
    pipe.set_mask(None)
    assert pipe.step(record=True).wrench_desired[3] != 0.0
    with pytest.raises(InputError, match="four booleans"):
        pipe.set_mask((1, 0, 1))
    pipe.close()


def test_cli_rehearsal_on_the_wall_clock(tmp_path, capsys):
    code = main(["study", "run", str(EXAMPLES / "study_torsion.toml"), "--participant", "sim:2", "--clock", "wall",
                 "--max-trials", "1", "--max-gap", "1e9", "--max-missed", "1000000000", "--out", str(tmp_path),
                 "--json"])
    out = capsys.readouterr().out
    assert code == 0, out
    d = json.loads(out)["sessions"][0]
    assert (d["done"], d["clock"], d["backend"]) == (1, "wall", "sim")
    assert d["loop"]["stop_reason"] == "the session ended" and d["loop"]["ticks"] > 600


def test_cli_refuses_a_manipulation_study_on_the_wall_clock(tmp_path, capsys):
    code = main(["study", "run", str(EXAMPLES / "study_grasp.toml"), "--participant", "sim:1", "--clock", "wall",
                 "--out", str(tmp_path)])
    assert code == 1 and "needs a tracked finger" in capsys.readouterr().err


def test_on_the_826_a_session_homes_ticks_and_stops_at_zero_current(model, tmp_path, capsys):
    """The 826 stand-in has no mechanism behind it: its encoders stay where homing found them (the retracted home
    pose) while the target moves to neutral, so the tracking rule must stop the session. Checked: the driver path
    from homing to the first trial, the fault named in the result, and every DAC output back at 0 A."""
    from tests.standins import Control, build

    from origami_haptics.device.calibration import Calibration, save_calibration

    lib = build(tmp_path)["s826"]
    ctl = Control(lib, "fake826")
    ctl.fn("output").restype = ctypes.c_uint
    cal = save_calibration(Calibration.for_model(model, "lab-01"), tmp_path / "cal.toml")
    code = main(["study", "run", str(EXAMPLES / "study_torsion.toml"), "--participant", "sim:1", "--backend", "s826",
                 "--s826-lib", str(lib), "--calibration", str(cal), "--device-id", "lab-01", "--yes",
                 "--max-gap", "1e9", "--max-missed", "1000000000", "--out", str(tmp_path / "data"), "--json"])
    out = capsys.readouterr().out
    d = json.loads(out)["sessions"][0]
    assert code == 1 and d["backend"] == "s826" and d["clock"] == "wall"
    said = d["stopped"] + " " + d["loop"]["stop_reason"]
    assert "off its target" in said or "current saturated" in said, d  # the tracking or the stall rule
    assert [ctl.fn("output")(ch) for ch in range(4)] == [0x8000] * 4  # every output at 0 A
    meta = json.loads((Path(d["folder"]) / "session.json").read_text())
    assert meta["backend"] == "s826" and meta["status"] == "interrupted"


@pytest.mark.parametrize("stop_after", [None, 2])
def test_a_participant_answers_through_the_page_while_the_device_ticks(model, tmp_path, stop_after):
    """The page's scripted participant (tests/test_study_page.py) answers each trial of a session on the device ticked
    in real time; the experimenter sees the live force from the loop's thread; a stop pressed on the page after two
    answers ends the session at zero current. The page's heartbeat timeout is long (5 s), so that a loaded machine
    answering its HTTP late is not a lapse."""
    from origami_haptics.study.page import PageResponder
    from origami_haptics.view.panel import PanelServer
    from tests.test_study_page import Client, _study

    study = _study()  # 3 conditions × 2 trials, no practice
    desk = PageResponder(study.name, "x", ("turn −", "turn +"), participant="P01", timeout=5.0)
    panel = PanelServer(desk)
    c = Client(panel, **({} if stop_after is None else {"stop_after": stop_after}))
    c.start()
    live = _live(model, study)
    try:
        desk.wait_ready(30.0, panel.url)
        r = live.run(lambda lv: run_session(study, "P01", tmp_path, model=model, responder=desk,
                                            on_tick=desk.observe, live=lv, backend="sim"))
    finally:
        c.done.set()
        c.join(10)  # its last call answered before the page's server goes away
        panel.close()
    assert np.array_equal(live.pipe.backend.currents, np.zeros(4)) and live.pipe.state == PipelineState.HOMED
    tr = pd.read_csv(next(r.folder.glob("*_trials.csv")))
    if stop_after is None:
        assert r.complete and r.done == 6 and list(tr["response"]) == [1] * 6 and (tr["rt"] > 0).all()
        assert desk.experimenter_state()["live"]["t"] > 0  # the loop's records reached the experimenter's page
    else:
        assert r.done == stop_after and "pressed stop" in r.stopped


def _fails(x):
    raise ValueError(f"bad {x}")


def test_the_helper_process_runs_quest_plus_as_this_thread_does_and_writes_the_same_tables(tmp_path):
    from origami_haptics.study.run import SessionHelper
    from origami_haptics.study.ticks import TICK_COLUMNS, TickLog

    levels = tuple(np.round(np.linspace(0.4, 4.0, 10), 6))
    here, there = SessionHelper(), SessionHelper(process=True)
    try:
        a, b = here.quest_plus(levels), there.quest_plus(levels)
        b2 = there.quest_plus(levels)  # a second rule in the child keeps its own state
        rng = np.random.default_rng(5)
        for k in range(8):
            la, lb = a.next(None), b.next(None)
            assert la == lb
            ok = bool(rng.random() < 0.7)
            a.update(la, ok)
            b.update(lb, ok)
        assert b2.next(None) == SessionHelper().quest_plus(levels).next(None)  # untouched by b's answers
        log = TickLog([np.arange(len(TICK_COLUMNS), dtype=float) + k for k in range(5)])
        here.ticks(log, 3, tmp_path / "a.parquet")
        there.ticks(log, 3, tmp_path / "b.parquet")
        pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "a.parquet"), pd.read_parquet(tmp_path / "b.parquet"))
        rows = [{"trial": 1, "level": 0.5, "correct": 1}, {"trial": 2, "level": 0.25, "correct": 0}]
        here.trials(rows, tmp_path, "h")
        there.trials(rows, tmp_path, "t")
        assert (tmp_path / "h_trials.csv").read_text() == (tmp_path / "t_trials.csv").read_text()
        with pytest.raises(ValueError, match="bad 7"):  # an error in the child is raised in the session
            there._call(_fails, 7)  # noqa: SLF001
    finally:
        there.close()
    assert there._child is None  # noqa: SLF001 - closed


def test_a_rehearsal_with_the_helper_process(model, study, tmp_path):
    from origami_haptics.study.run import SessionHelper

    helper = SessionHelper(process=True)
    try:
        live = _live(model, study)
        r = live.run(lambda lv: run_session(study, "sim:1", tmp_path, model=model, max_trials=3, live=lv,
                                            files=helper))
    finally:
        helper.close()
    ref = run_session(study, "sim:1", tmp_path / "ref", model=model, max_trials=3)  # simulated time, this thread
    got = pd.read_csv(next(r.folder.glob("*_trials.csv")))
    want = pd.read_csv(next(ref.folder.glob("*_trials.csv")))
    # QUEST+ in the child: the first level is the prior's (the same), the others follow the answers (which may
    # differ: here the delivered cue is the skin model's estimate, there the simulated pad's); the per-trial random
    # stream (the cue's sign) and the schedule do not depend on where the rule runs
    assert r.done == 3 and got["level"].iloc[0] == want["level"].iloc[0]
    assert set(got["level"]) <= set(study.task.levels)
    assert list(got["sign"]) == list(want["sign"]) and list(got["condition"]) == list(want["condition"])
