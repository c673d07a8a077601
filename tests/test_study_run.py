"""ohd study run: masked DoFs at the device from the run log, data folders, resume, safety (docs/study.md)."""

from __future__ import annotations

import copy
import json
import math
import time
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import origami_haptics as oh
from origami_haptics.study.run import SimulatedParticipant, run_session
from origami_haptics.study.observer import SimulatedObserver
from origami_haptics.study.spec import study_from_dict

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TORSION = tomllib.loads((EXAMPLES / "study_torsion.toml").read_text(encoding="utf-8"))
GRASP = tomllib.loads((EXAMPLES / "study_grasp.toml").read_text(encoding="utf-8"))


def _small(doc: dict, **design) -> object:
    d = copy.deepcopy(doc)
    d["design"].update(design)
    return study_from_dict(d, source=json.dumps(d))


@pytest.fixture(scope="module")
def model():
    return oh.default_model()


@pytest.fixture(scope="module")
def torsion_run(model, tmp_path_factory):
    """A short session of the torsion example: 3 conditions × (1 practice + 3) trials."""
    s = _small(TORSION, trials_per_condition=3, practice_trials=1)
    out = tmp_path_factory.mktemp("torsion")
    return s, run_session(s, "sim:1", out, model=model)


def _ticks(folder: Path) -> pd.DataFrame:
    return pd.concat([pd.read_parquet(f) for f in sorted(folder.glob("*_ticks/trial-*.parquet"))], ignore_index=True)


def test_the_session_folder_is_bids_like_and_complete(torsion_run):
    s, r = torsion_run
    assert r.complete and r.done == r.total == 12 and r.folder.parts[-2:] == ("sub-sim01", "ses-1")
    stem = "sub-sim01_ses-1_task-torsion"
    csv = pd.read_csv(r.folder / f"{stem}_trials.csv")
    pq = pd.read_parquet(r.folder / f"{stem}_trials.parquet")
    assert len(csv) == len(pq) == 12 and list(csv.columns) == list(pq.columns)
    for col in ("trial", "block", "condition", "dofs", "practice", "level", "sign", "delivered", "response",
                "correct", "t_start", "wall_time"):
        assert col in csv.columns
    meta = json.loads((r.folder / "session.json").read_text())
    assert meta["status"] == "complete" and meta["study_sha256"] == s.digest and meta["software"].startswith("origami")
    assert (r.folder / "study.toml").read_text() == s.source
    # participant P01's row of the Williams design, blocked
    assert meta["order"] == ["all", "normaltorsion", "torsiononly"]
    assert list(dict.fromkeys(csv["condition"])) == meta["order"]
    assert csv.groupby("condition")["practice"].sum().tolist() == [1, 1, 1]


def test_a_masked_dof_is_zero_at_the_device_on_every_tick_of_the_run_log(torsion_run, model):
    s, r = torsion_run
    trials = pd.read_csv(next(r.folder.glob("*_trials.csv")))
    ticks = _ticks(r.folder).merge(trials[["trial", "condition"]], on="trial")
    n0 = np.array(model.limits.neutral_pose)
    asked = {d for d, v in zip(("fx", "fy", "fz", "mz"), s.task.base_wrench) if v} | {s.task.cue}
    for cond in s.conditions:
        t = ticks[ticks["condition"] == cond.name]
        assert len(t) > 1000
        for k, dof in enumerate(("fx", "fy", "fz", "mz")):
            cmd = t[f"command_{dof}"].to_numpy()
            if dof in cond.dofs:
                assert np.abs(cmd).max() > 0 or dof not in asked  # the check can fail: an unmasked DoF does reach the device
            else:  # exactly zero in the rendered and the commanded wrench, every tick
                assert np.all(t[f"rendered_{dof}"].to_numpy() == 0.0) and np.all(cmd == 0.0), (cond.name, dof)
                # so its pose target stays at the neutral pose (skin model: displacement = wrench / stiffness)
                tgt = t[f"target_{('x', 'y', 'z', 'theta')[k]}"].to_numpy()
                assert np.abs(tgt - n0[k]).max() < 1e-9
    # torsion alone (no normal force): the simulated pad, friction-limited, passes almost no torsion to the finger
    alone = ticks[ticks["condition"] == "torsiononly"]
    assert np.abs(alone["pad_mz"]).max() < 0.02 * np.abs(alone["command_mz"]).max()


def test_the_delivered_cue_is_the_pads_and_the_observer_judges_it(torsion_run):
    s, r = torsion_run
    tr = pd.read_csv(next(r.folder.glob("*_trials.csv")))
    main = tr[~tr["practice"]]
    full = main[main["condition"] != "torsiononly"]
    assert np.all(np.sign(full["delivered"]) == full["sign"])  # a torsion cue on a press reaches the finger
    assert np.all(full["delivered"].abs() < full["level"])  # less than commanded (skin, pad and PID losses)
    alone = main[main["condition"] == "torsiononly"]
    assert np.all(alone["delivered"].abs() < 0.02 * alone["level"])


def test_an_interrupted_session_resumes_at_the_next_trial(model, tmp_path):
    s = _small(TORSION, trials_per_condition=3, practice_trials=1)
    a = run_session(s, "sim:2", tmp_path / "a", model=model, max_trials=5)
    assert not a.complete and a.done == 5
    meta = json.loads((a.folder / "session.json").read_text())
    assert meta["status"] == "interrupted"
    b = run_session(s, "sim:2", tmp_path / "a", model=model)
    assert b.complete and b.done == 12
    ref = run_session(s, "sim:2", tmp_path / "ref", model=model)
    x = pd.read_csv(next(b.folder.glob("*_trials.csv")))
    y = pd.read_csv(next(ref.folder.glob("*_trials.csv")))
    assert list(x["trial"]) == list(range(1, 13))
    # the plan, the levels (QUEST+ rebuilt from the saved answers), the signs and the answers are the same; the
    # delivered cue differs a little after the resume, where a new pipeline was homed mid-block
    for col in ("trial", "block", "condition", "practice", "level", "sign", "response", "correct"):
        assert list(x[col]) == list(y[col]), col
    assert np.allclose(x["delivered"], y["delivered"], rtol=0.05, atol=2e-5)
    assert "resume at trial 6" in json.dumps(json.loads((b.folder / "session.json").read_text())["events"])
    # a changed study file does not resume into the old folder
    other = _small(TORSION, trials_per_condition=4, practice_trials=1)
    with pytest.raises(oh.OrigamiHapticsError, match="another version"):
        run_session(other, "sim:2", tmp_path / "a", model=model)


def _stopped_ticks(folder: Path) -> pd.DataFrame:
    (f,) = sorted(folder.glob("*_ticks/trial-*-stopped.parquet"))
    return pd.read_parquet(f)


def test_the_stop_button_ends_force_at_once(model, tmp_path):
    from origami_haptics.sim.backend import simulated_pipeline
    from origami_haptics.study.discrimination import run_discrimination_trial
    from origami_haptics.study.ticks import Guard, StudyStopped, TickLog

    s = _small(TORSION, trials_per_condition=2, practice_trials=0)
    ob = SimulatedObserver.of(s, 0)
    pipe = simulated_pipeline(model, None, mask=(True, True, True, True))
    press = pipe.t + 0.1
    log = TickLog()
    with pytest.raises(StudyStopped, match="pressed stop"):
        run_discrimination_trial(pipe, s.task, 0.003, 1, Guard(pipe, SimulatedParticipant(ob, stop_at=press),
                                                               s.limits.vector), log)
    last = log.frame(1).iloc[-1]
    assert last["t"] < press and abs(last["command_fz"]) > 0.1  # force was on up to the press
    assert np.all(pipe.backend.currents == 0.0) and pipe.state.value != "enabled"  # and is off at once
    pipe.close()
    # in a session: the run ends, the trial's ticks are kept, the session can resume
    r = run_session(s, "sim:1", tmp_path, model=model, responder=SimulatedParticipant(ob, stop_at=0.75))
    assert r.stopped and "pressed stop" in r.stopped and not r.complete
    assert _stopped_ticks(r.folder)["t"].iloc[-1] < 0.75
    assert json.loads((r.folder / "session.json").read_text())["status"] == "interrupted"


def test_a_lapsed_heartbeat_fades_the_force_out_within_the_pipelines_fade(model, tmp_path):
    # the participant's page stops answering (closed, frozen): the force is no longer refreshed, so the pipeline's
    # own heartbeat holds it for `hold` and fades it over `fade`; then the run stops
    s = _small(TORSION, trials_per_condition=2, practice_trials=0)
    ob = SimulatedObserver.of(s, 0)
    lapse = 1.0
    r = run_session(s, "sim:1", tmp_path, model=model, responder=SimulatedParticipant(ob, lapse_at=lapse))
    assert r.stopped and "stopped answering" in r.stopped
    t = _stopped_ticks(r.folder)
    hold, fade = 0.05, 0.1  # the pipeline's defaults (control.haptic.HapticPipeline)
    period = 1.0 / model.controller.rate
    before = t[(t["t"] > lapse - 0.05) & (t["t"] < lapse)]
    fading = t[t["t"] >= lapse + hold]
    after = t[t["t"] >= lapse + hold + fade - period]
    assert np.abs(before["command_fz"]).min() > 0.1  # the force was on
    assert len(after) >= 1 and np.all(after[[f"command_{c}" for c in ("fx", "fy", "fz", "mz")]].to_numpy() == 0.0)
    assert np.all(np.diff(fading["command_fz"].abs().to_numpy()) <= 1e-12)  # faded out, never up
    assert t["t"].iloc[-1] <= lapse + hold + fade + 2 * period  # and the run stopped then (zero current)


def test_the_participants_limits_hold_on_every_tick(model, tmp_path):
    # a participant limited to 0.3 N of normal force, a grasp controller that aims for 0.6 N felt: the pipeline's
    # clip rule holds the command at the participant's limit (the device could give 1.4 N)
    d = copy.deepcopy(GRASP)
    d["limits"]["normal_force"] = 0.3
    d["design"]["trials_per_condition"] = 1
    s = study_from_dict(d, source=json.dumps(d))
    r = run_session(s, "sim:1", tmp_path, model=model, max_trials=1)
    assert r.stopped is None and r.done == 1
    fz = _ticks(r.folder)["command_fz"].abs()
    assert fz.max() == pytest.approx(0.3, abs=1e-12)  # reached, never exceeded


def test_the_guard_stops_a_command_above_the_participants_limit(model):
    # the second line: a pipeline whose clip does not know the participant's limits is stopped on the first tick
    from origami_haptics.sim.backend import simulated_pipeline
    from origami_haptics.study.ticks import Guard, StudyStopped

    pipe = simulated_pipeline(model, None)
    guard = Guard(pipe, SimulatedParticipant(None), np.array([0.5, 0.5, 0.3, 0.005]))
    pipe.command_wrench([0.0, 0.0, 0.2, 0.0])
    guard.check(pipe.step())
    pipe.command_wrench([0.0, 0.0, 0.4, 0.0])
    with pytest.raises(StudyStopped, match="exceeded the participant's limit"):
        guard.check(pipe.step())
    assert np.all(pipe.backend.currents == 0.0)
    pipe.close()


def test_a_manipulation_trial_masks_normal_force_and_grips_harder_without_it(model, tmp_path):
    d = copy.deepcopy(GRASP)
    d["design"]["trials_per_condition"] = 1
    d["conditions"] = [c for c in d["conditions"] if c["name"] in ("all", "nonormal")]
    s = study_from_dict(d, source=json.dumps(d))
    r = run_session(s, "sim:1", tmp_path, model=model)
    assert r.complete
    tr = pd.read_csv(next(r.folder.glob("*_trials.csv"))).set_index("condition")
    ticks = _ticks(r.folder)
    nn = ticks[ticks["trial"] == int(tr.loc["nonormal", "trial"])]
    assert np.all(nn["command_fz"].to_numpy() == 0.0) and np.all(nn["rendered_fz"].to_numpy() == 0.0)
    for c in ("all", "nonormal"):
        assert not tr.loc[c, "dropped"] and tr.loc[c, "completion_time"] > 0
        assert tr.loc[c, "height_error"] < 0.005
    # without feeling the grip the controller squeezes to its largest depth: 4 mm × 500 N/m = 2 N
    assert tr.loc["nonormal", "peak_grip"] == pytest.approx(2.0, abs=0.15)
    assert tr.loc["all", "mean_grip"] < 1.2
    assert math.isfinite(tr.loc["all", "orientation_error"])


def test_trial_events_go_out_as_lsl_markers(model, tmp_path):
    pylsl = pytest.importorskip("pylsl")
    from origami_haptics.study.run import lsl_outlet

    s = _small(TORSION, trials_per_condition=1, practice_trials=0)
    outlet = lsl_outlet()
    found = pylsl.resolve_byprop("name", "ohd-study-markers", timeout=10.0)
    assert found, "the marker outlet is not visible to a local resolver"
    inlet = pylsl.StreamInlet(found[0])
    inlet.open_stream(timeout=10.0)
    r = run_session(s, "sim:1", tmp_path, model=model, lsl=outlet)
    assert r.complete
    got, t_end = [], time.monotonic() + 10.0
    while len(got) < 6 and time.monotonic() < t_end:
        sample, _ = inlet.pull_sample(timeout=0.5)
        if sample:
            got.append(sample[0])
    assert [g.split()[0:2] for g in got] == [["trial_start", "1"], ["response", "1"], ["trial_start", "2"],
                                              ["response", "2"], ["trial_start", "3"], ["response", "3"]]
