"""The safety rules as data (control.safety.RULES): the table's order is the order in which the supervisor applies
them, proved by injecting faults in every combination; every rule the supervisor can trip is in the table, and each
limit it names exists."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import origami_haptics as oh
from origami_haptics.control.pipeline import PoseCommander
from origami_haptics.control.safety import RULES, Rule, SafetyLimits, SafetySupervisor

M = oh.default_model()
BOX = PoseCommander(M).box
N = np.array(M.limits.neutral_pose)
A0 = np.full(4, 1.4)  # motor angles [rad] (any: the rules compare readings with readings)

# the rules that trip on the tick of the fault, and how to inject each one into that tick's check
INJECT = {
    Rule.GAP: lambda a: a.update(t=a["t"] + 0.05),
    Rule.NON_FINITE: lambda a: a["candidate"].__setitem__(0, math.nan),
    Rule.ASSEMBLY: lambda a: a.update(assembled=False),
    Rule.SPEED: lambda a: a["angles"].__setitem__(1, a["angles"][1] + 0.5),
    Rule.BACKEND: lambda a: a.update(backend_fault="quadrature error"),
    Rule.CURRENT: lambda a: a["candidate"].__setitem__(2, 0.5),
    Rule.BOX: lambda a: a.update(pose=N + np.array([0.02, 0.0, 0.0, 0.0])),
}


def _tripped(faults: list) -> Rule | None:
    sup = SafetySupervisor(M, BOX.low, BOX.high)
    T = sup.period
    assert sup.check(0.0, A0.copy(), N.copy(), N.copy(), np.zeros(4), None) is None  # a good tick first
    args = {"t": T, "angles": A0.copy(), "pose": N.copy(), "target": N.copy(), "candidate": np.zeros(4),
            "backend_fault": None, "assembled": True}
    for r in faults:
        INJECT[r](args)
    args["target"] = args["pose"].copy()  # (the tracking rule is a window rule: not at stake here)
    sup.check(args["t"], args["angles"], args["pose"], args["target"], args["candidate"], args["backend_fault"],
              args["assembled"])
    return sup.rule


@given(st.sets(st.sampled_from(sorted(INJECT, key=lambda r: r.value)), min_size=1))
def test_the_first_rule_of_the_table_among_the_faults_is_the_reason(faults: set) -> None:
    order = [r.rule for r in RULES]
    expected = min(faults, key=order.index)
    assert _tripped(sorted(faults, key=order.index)) is expected


def test_each_injected_fault_alone_trips_its_rule() -> None:
    for rule in INJECT:
        assert _tripped([rule]) is rule


def test_every_rule_the_supervisor_checks_is_in_the_table_once() -> None:
    # the compiled check dispatches on the codes of ORDER, which is made from the table: each rule once, in order
    import inspect
    import re

    from origami_haptics.control import _safety_kernels as SK
    from origami_haptics.control.safety import ORDER, RULE_CODES

    listed = [r.rule for r in RULES]
    assert len(listed) == len(set(listed))
    assert ORDER.tolist() == [RULE_CODES[r] for r in listed]
    dispatched = re.findall(r"code == (\w+)", inspect.getsource(SK.check_rules.py_func))
    assert sorted(dispatched) == sorted(r.name for r in listed), (dispatched, listed)
    assert {getattr(SK, r.name) for r in listed} == set(ORDER.tolist())
    # each record carries its own code (the branch above runs it) and its own words
    assert [r.code for r in RULES] == [getattr(SK, r.rule.name) for r in RULES]
    assert len({r.code for r in RULES}) == len(RULES) and all(callable(r.words) for r in RULES)
    # the two rules Python latches (a stop, an exception in the tick) are not checked by the compiled rules
    assert set(RULE_CODES) - set(listed) == {Rule.STOP, Rule.ERROR}


def test_the_limits_each_rule_names_exist() -> None:
    fields = {f.name for f in dataclasses.fields(SafetyLimits)}
    for r in RULES:
        for name in r.limits:
            if "." in name:  # a model value
                sec, attr = name.split(".")
                assert hasattr(getattr(M, sec), attr), name
            else:
                assert name in fields, name


def test_the_docstring_table_is_made_from_the_rules() -> None:
    import origami_haptics.control.safety as S

    for r in RULES:
        assert r.rule.value in S.__doc__
    assert "{rules}" not in S.__doc__


def test_the_readme_rules_table_is_made_from_the_rules() -> None:
    from pathlib import Path

    from origami_haptics.control.safety import rules_table

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    assert rules_table("markdown") in readme, "README's safety-rules table differs from control.safety.RULES"
