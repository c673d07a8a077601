"""ohd study: the study file's schema and device check, counterbalancing, participant codes (docs/study.md)."""

from __future__ import annotations

import copy
import itertools
import tomllib
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import origami_haptics as oh
from origami_haptics.errors import StudyFileError
from origami_haptics.study.observer import parse_participant, p_correct
from origami_haptics.study.schedule import latin_square, orders, schedule, trial_rng, williams
from origami_haptics.study.spec import load_study, study_from_dict, check_against_device

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TORSION = tomllib.loads((EXAMPLES / "study_torsion.toml").read_text(encoding="utf-8"))
GRASP = tomllib.loads((EXAMPLES / "study_grasp.toml").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def model():
    return oh.default_model()


# ----------------------------------------------------------------------------------------------- counterbalancing


def _balance(rows: list[list[int]], n: int) -> tuple[Counter, Counter]:
    pos = Counter((c, i) for r in rows for i, c in enumerate(r))
    pairs = Counter((a, b) for r in rows for a, b in zip(r, r[1:]))
    return pos, pairs


@settings(max_examples=30, deadline=None)
@given(st.integers(min_value=1, max_value=12))
def test_williams_design_is_balanced_for_position_and_carry_over(n):
    rows = williams(n)
    assert len(rows) == (n if n % 2 == 0 else 2 * n)
    assert all(sorted(r) == list(range(n)) for r in rows)  # every row an order of all conditions
    pos, pairs = _balance(rows, n)
    # each condition in each position equally often across a complete set of participants
    assert len(set(pos.values())) == 1 and len(pos) == n * n
    if n > 1:  # each condition directly follows each other condition equally often
        assert len(pairs) == n * (n - 1) and len(set(pairs.values())) == 1


@pytest.mark.parametrize("n", range(1, 9))
def test_latin_square_is_balanced_for_position(n):
    pos, _ = _balance(latin_square(n), n)
    assert len(pos) == n * n and set(pos.values()) == {1}


def test_a_complete_set_of_example_participants_is_balanced():
    # participants P01..P06 of the torsion example take the 6 rows of its Williams design, in order
    rows = orders(3, "williams")
    got = [rows[parse_participant(f"sim:{k}")[1] % len(rows)] for k in range(1, 7)]
    pos, pairs = _balance(got, 3)
    assert set(pos.values()) == {2} and set(pairs.values()) == {2}


def test_schedule_blocks_practice_and_breaks():
    plan = schedule(["a", "b"], [1, 0], trials=5, practice=2, break_every=4)
    assert [t.condition for t in plan] == ["b"] * 7 + ["a"] * 7
    assert [t.practice for t in plan[:3]] == [True, True, False]
    assert [t.number for t in plan] == list(range(1, 15))
    # main trials 1..10 of the session; a break before the 5th and the 9th, never before the first
    brk = [t.number for t in plan if t.break_before]
    assert brk == [7, 13]


def test_trial_streams_depend_only_on_their_keys():
    a = trial_rng(1, "P01", 1, 5).random(3)
    assert np.array_equal(a, trial_rng(1, "P01", 1, 5).random(3))
    for other in (trial_rng(2, "P01", 1, 5), trial_rng(1, "P02", 1, 5), trial_rng(1, "P01", 2, 5),
                  trial_rng(1, "P01", 1, 6)):
        assert not np.array_equal(a, other.random(3))


# ----------------------------------------------------------------------------------------------- participants


@pytest.mark.parametrize("text, code, index", [("P01", "P01", 0), ("S12", "S12", 11), ("sim", "sim01", 0),
                                                ("sim:7", "sim07", 6), ("sim:3,lapse=0.05", "sim03", 2)])
def test_participant_codes(text, code, index):
    c, i, _ = parse_participant(text)
    assert (c, i) == (code, index)


@pytest.mark.parametrize("text", ["Alice Smith", "alice", "P00", "P01 ", "../P01", "sim:0", "sim:2,volume=3",
                                  "sim:2,lapse=-1", "sim:x"])
def test_names_and_bad_codes_are_refused(text):
    with pytest.raises(StudyFileError):
        parse_participant(text)


def test_psychometric_function_is_psignifits_norm_sigmoid():
    # threshold: half way up the sigmoid; width: 5 % to 95 % of it (independent check with the closed form)
    th, w, lam = 2.0, 1.0, 0.0
    assert p_correct(th, th, w, lam) == pytest.approx(0.75)
    assert p_correct(th - w / 2, th, w, lam) == pytest.approx(0.5 + 0.5 * 0.05)
    assert p_correct(th + w / 2, th, w, lam) == pytest.approx(0.5 + 0.5 * 0.95)
    assert p_correct(1e9, th, w, 0.04) == pytest.approx(0.96)


# ----------------------------------------------------------------------------------------------- study files


def test_the_examples_load_and_pass_the_device_check(model):
    t = load_study(EXAMPLES / "study_torsion.toml", model)
    g = load_study(EXAMPLES / "study_grasp.toml", model)
    assert t.task.kind == "discrimination" and g.task.kind == "manipulation"
    assert t.condition("torsiononly").mask == (False, False, False, True)
    assert len(t.digest) == 64


def _mutate(doc: dict, path: str, value: object) -> dict:
    d = copy.deepcopy(doc)
    *head, last = path.split(".")
    node = d
    for k in head:
        node = node[int(k)] if k.isdigit() else node[k]
    if value is _DELETE:
        del node[last]
    elif isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return d


_DELETE = object()


@pytest.mark.parametrize("path, value, key", [
    ("task.levels", [0.002, 0.001], "task.levels"),
    ("task.levels", [0.0, 0.001], "task.levels"),
    ("task.cue", "torsion", "task.cue"),
    ("task.method", "staircase", "task.method"),
    ("task.duration", -1.0, "task.duration"),
    ("task.base_wrench", [0.0, 0.5], "task.base_wrench"),
    ("task.colour", "red", "task.colour"),
    ("limits.torque", 6.0, "limits.torque"),
    ("limits.normal_force", float("nan"), "limits.normal_force"),
    ("limits", _DELETE, "limits"),
    ("design.trials_per_condition", 0, "design.trials_per_condition"),
    ("design.counterbalance", "random", "design.counterbalance"),
    ("design.practice_trials", 1.5, "design.practice_trials"),
    ("conditions", [], "conditions"),
    ("conditions.0.dofs", ["fz", "tx"], "conditions[0].dofs"),
    ("conditions.0.dofs", [], "conditions[0].dofs"),
    ("conditions.1.name", "all", "conditions[1].name"),
    ("name", "my study", "name"),
    ("simulated.width", 0.0, "simulated.width"),
    ("simulated.condition_scale", {"nosuch": 2.0}, "simulated.condition_scale"),
    ("seed", "x", "seed"),
    ("extra", 1, "extra"),
])
def test_bad_study_files_are_refused_naming_the_key(path, value, key):
    doc = _mutate(TORSION, path, value) if path != "extra" else {**TORSION, "extra": 1}
    with pytest.raises(StudyFileError) as e:
        study_from_dict(doc, where="s.toml")
    assert str(e.value).startswith(f"s.toml: {key}"), str(e.value)


def test_torque_in_newton_millimetres_is_named_as_a_slip():
    with pytest.raises(StudyFileError, match="did you pass N·mm"):
        study_from_dict(_mutate(TORSION, "limits.torque", 6.0))


def test_constant_stimuli_need_whole_repeats_of_the_levels():
    doc = _mutate(_mutate(TORSION, "task.method", "constant"), "design.trials_per_condition", 25)
    with pytest.raises(StudyFileError, match="design.trials_per_condition.*multiple of the 10 levels"):
        study_from_dict(doc)


@pytest.mark.parametrize("path, value, match", [
    ("limits.normal_force", 2.0, "limits.normal_force = 2 N: more than the device"),
    ("limits.torque", 0.02, "limits.torque = 0.02 N·m: more than the device"),
    ("task.levels", [0.001, 0.007], "above the participant's limit"),  # 7 N·mm > the participant's 6
])
def test_a_study_asking_for_more_than_the_device_or_participant_allows_is_refused(model, path, value, match):
    with pytest.raises(StudyFileError, match=match):
        check_against_device(study_from_dict(_mutate(TORSION, path, value)), model)


def test_a_stimulus_the_motors_cannot_hold_together_is_refused(model):
    # each component within its own limit, together beyond what the legs can hold: the clip rule would scale the
    # cue back, so the participant would feel less than its level
    doc = _mutate(_mutate(TORSION, "task.base_wrench", [0.45, 0.0, 0.95, 0.0]), "limits.shear_force", 0.9)
    doc = _mutate(doc, "limits.normal_force", 1.4)
    with pytest.raises(StudyFileError, match="torque limit at the neutral pose"):
        check_against_device(study_from_dict(doc), model)
    # the check is the clip rule's: what it accepts, the pipeline passes unscaled
    from origami_haptics.sim.backend import simulated_pipeline

    s = study_from_dict(TORSION)
    check_against_device(s, model)
    pipe = simulated_pipeline(model, None)
    for sign in (1, -1):
        w = np.array(s.task.base_wrench)
        w[3] += sign * max(s.task.levels)
        assert np.allclose(pipe.clip_wrench(w), w, rtol=0, atol=1e-15)


def test_unknown_file_and_bad_toml_are_refused(tmp_path):
    with pytest.raises(StudyFileError, match="cannot read study file"):
        load_study(tmp_path / "none.toml")
    f = tmp_path / "bad.toml"
    f.write_text("name = \n", encoding="utf-8")
    with pytest.raises(StudyFileError, match="not a valid TOML"):
        load_study(f)


def test_every_condition_combination_gives_its_mask():
    for k in range(1, 5):
        for dofs in itertools.combinations(("fx", "fy", "fz", "mz"), k):
            d = _mutate(GRASP, "conditions", [{"name": "c", "dofs": list(dofs)}])
            c = study_from_dict(d).conditions[0]
            assert c.mask == tuple(x in dofs for x in ("fx", "fy", "fz", "mz"))
