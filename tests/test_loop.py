"""The one paced loop (control.loop): hooks, ways out, statistics. No assertion reads the wall clock; the loops here
run on the simulated clock, or on the wall clock only where what is checked does not depend on how fast it is."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import origami_haptics as oh
from origami_haptics.control.loop import LoopMeter, LoopStats, PacedLoop
from origami_haptics.device.loop import RealTimeLoop
from origami_haptics.errors import InputError
from origami_haptics.sim import simulated_pipeline


class Recorder:
    name = "recorder"

    def __init__(self, budget: float = math.inf) -> None:
        self.budget = budget
        self.calls: list = []

    def before(self, t: float) -> None:
        self.calls.append(("before", t))

    def after(self, t: float) -> None:
        self.calls.append(("after", t))


@given(rate=st.floats(10.0, 5000.0), duration=st.floats(0.01, 0.2))
def test_sim_clock_steps_at_k_periods_with_hooks_around_each_step(rate: float, duration: float) -> None:
    seen, safe = [], []
    rec = Recorder()

    def step(t: float, late: float) -> None:
        seen.append(t)
        rec.calls.append(("step", t))

    stats = PacedLoop(rate, step, hooks=(rec,), clock="sim", safe=safe.append).run(duration)
    n = len(seen)
    assert n == stats.ticks and n >= 1 and (n - 1) / rate < duration <= n / rate + 1e-9
    np.testing.assert_allclose(seen, np.arange(n) / rate)
    assert [c[0] for c in rec.calls] == ["before", "step", "after"] * n  # the order of the protocol, every tick
    assert safe == [None] and stats.stop_reason == "duration reached"
    assert stats.hooks[0].name == "recorder" and stats.hooks[0].calls == 2 * n and stats.hooks[0].over_budget == 0


def test_a_step_reason_stops_the_loop_through_safe() -> None:
    safe = []
    stats = PacedLoop(100.0, lambda t, late: "tripped" if t >= 0.05 else None, clock="sim", safe=safe.append).run(1.0)
    assert stats.stop_reason == "tripped" and safe == ["tripped"] and stats.ticks == 6


def test_a_raising_hook_ends_the_loop_at_the_safe_state_and_raises() -> None:
    class Bad:
        name = "bad"

        def after(self, t: float) -> None:
            if t > 0.02:
                raise RuntimeError("hook failed")

    safe = []
    with pytest.raises(RuntimeError, match="hook failed"):
        PacedLoop(100.0, lambda t, late: None, hooks=(Bad(),), clock="sim", safe=safe.append).run(1.0)
    assert len(safe) == 1 and "hook failed" in safe[0]


def test_ctrl_c_in_a_step_ends_through_safe() -> None:
    def step(t: float, late: float) -> None:
        raise KeyboardInterrupt

    safe = []
    stats = PacedLoop(100.0, step, clock="sim", safe=safe.append).run(1.0)
    assert stats.stop_reason == "interrupted (Ctrl-C)" and safe == ["interrupted (Ctrl-C)"]


def test_over_budget_calls_are_counted_per_hook() -> None:
    never, always = Recorder(math.inf), Recorder(0.0)
    always.name = "always over"
    stats = PacedLoop(100.0, lambda t, late: None, hooks=(never, always), clock="sim").run(0.1)
    h = {x.name: x for x in stats.hooks}
    assert h["recorder"].over_budget == 0 and h["always over"].over_budget == h["always over"].calls == 2 * stats.ticks


def test_stop_before_run_stops_at_the_first_tick() -> None:
    safe = []
    loop = PacedLoop(1000.0, lambda t, late: None, safe=safe.append)
    loop.stop("operator")
    stats = loop.run(10.0)
    assert stats.ticks == 0 and stats.stop_reason == "operator" and safe == ["operator"]


def test_wall_clock_loop_reports_consistent_statistics() -> None:
    stats = PacedLoop(500.0, lambda t, late: None).run(0.05)
    assert stats.stop_reason == "duration reached" and stats.ticks >= 1
    assert 0 <= stats.jitter_p50 <= stats.jitter_p99 <= stats.jitter_max and 0 <= stats.overruns <= stats.ticks
    assert stats.nominal_rate == 500.0


@pytest.mark.parametrize("bad", [0, -1.0, math.nan, math.inf, True])
def test_bad_rates_are_refused_by_name(bad: object) -> None:
    with pytest.raises(InputError, match="loop rate"):
        PacedLoop(bad, lambda t, late: None)


def test_hooks_without_before_or_after_are_refused() -> None:
    with pytest.raises(InputError, match="neither before"):
        PacedLoop(100.0, lambda t, late: None, hooks=(object(),))


def test_meter_percentiles_are_those_of_the_periods() -> None:
    m = LoopMeter(100.0, capacity=64)
    t = 0.0
    rng = np.random.default_rng(1)
    periods = 0.01 + rng.uniform(-1e-3, 1e-3, 40)
    for p in periods:
        m.tick(t, 0.0)
        t += p
    m.tick(t, 0.0)
    s = m.stats()
    jit = np.abs(periods - 0.01)
    assert s.jitter_p99 == pytest.approx(np.percentile(jit, 99)) and s.jitter_max == pytest.approx(jit.max())
    np.testing.assert_allclose(m.jitter(), jit)
    assert s.max_gap == pytest.approx(periods.max()) and m.ticks == 41


def test_meter_ring_keeps_the_newest_periods_in_order() -> None:
    m = LoopMeter(100.0, capacity=8)
    t = 0.0
    for k in range(20):
        m.tick(t, 0.0)
        t += 0.01 + 1e-4 * k
    np.testing.assert_allclose(m.jitter(), 1e-4 * np.arange(11, 19))


def test_live_view_numbers_round_trip() -> None:
    s = LoopStats(rate=1899.5, ticks=12, overruns=3, jitter_p99=1e-5, compute_mean=2e-4)
    assert LoopStats.from_array(s.as_array()) == s


def test_a_raising_hook_on_ohd_runs_loop_writes_zero_current() -> None:
    """The README's fault-table row: a failing hook ends the run at zero current (the pipeline stops)."""
    class Bad:
        name = "bad"

        def before(self, t: float) -> None:
            if t > 0.05:
                raise RuntimeError("view hook failed")

    m = oh.default_model()
    pipe = simulated_pipeline(m, None)
    try:
        pipe.command_pose(np.array(m.limits.neutral_pose) + [0.0, 0.0, 0.002, 0.0])
        loop = RealTimeLoop(pipe, clock="sim", hooks=(Bad(),))
        with pytest.raises(RuntimeError, match="view hook failed"):
            loop.run(1.0)
        assert np.all(pipe.backend.currents == 0.0) and "view hook failed" in pipe.fault
    finally:
        pipe.close()
