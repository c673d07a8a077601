"""The bridge's loop takes a record of the tick at its record rate (BridgeCore.record_every), not every tick: what the
states are built from is never older than that, a ping is answered with its own tick's record, a scene is
acknowledged on the tick it is swapped in, a new session's first state says the new session, and a fault the pipeline
latches stops the bridge on its own tick."""

from __future__ import annotations

import numpy as np
import pytest

from origami_haptics.bridge.server import BridgeServer
from origami_haptics.errors import InputError
from tests.test_bridge import CID, Driver, box_scene


def _pressing(model, every):
    d = Driver(model)
    d.core.record_every = every
    d.send(box_scene(0.012))
    for k in range(400):
        if k % 19 == 0:
            d.send({"type": "fingers", "fingers": [[0.0, 0.0, max(0.039, 0.05 - 1e-4 * k), 1, 0, 0, 0]]})
        d.tick()
    return d


def test_records_come_at_the_record_rate_and_states_are_never_older(model):
    d = _pressing(model, 7)
    ticks = [s.tick for s in d.records[-200:]]
    fresh = sorted({t for t in ticks})
    assert max(np.diff(fresh)) <= 7  # a new snapshot at least every 7th tick
    assert all(now - s.tick < 7 for now, s in zip(range(d.core.ticks - 199, d.core.ticks + 1), d.records[-200:]))
    assert len(fresh) < 200 / 5  # and not every tick
    assert d.records[-1].record.wrench_desired[2] > 0.1  # the finger presses: the records say so


def test_a_ping_is_answered_from_its_own_tick(model):
    d = _pressing(model, 7)
    d.tick()
    d.send({"type": "ping", "id": 41})
    snap = d.tick()
    assert snap.tick == d.core.ticks and (CID, 41) in snap.pings


def test_a_scene_is_acknowledged_on_the_tick_it_is_swapped_in(model):
    d = _pressing(model, 7)
    acks = []
    d.core.on_ack = lambda a, t: acks.append((d.core.ticks, a))
    d.send({**box_scene(0.0), "seq": 5})
    snap = d.tick()
    assert acks and acks[0][0] == snap.tick == d.core.ticks and acks[0][1][0][1] == 5


def test_a_new_sessions_first_state_says_the_new_session(model):
    d = _pressing(model, 7)
    old = d.core.session
    d.send({"type": "hello", "version": 1, "heartbeat": 0.25})
    snap = d.tick()
    assert d.core.session == old + 1 and snap.session == d.core.session and snap.tick == d.core.ticks


def test_a_fault_stops_the_bridge_on_its_own_tick(model):
    d = _pressing(model, 7)
    p = d.core.pipeline
    p.backend.fault = "quadrature error (test)"  # what the simulated board reports on a failure
    for _ in range(3):  # whichever tick of the record period it lands on
        d.tick()
        if p.fault is not None:
            break
    assert p.fault is not None and d.core._fault == p.fault and d.core._stopped
    assert np.all(np.asarray(p.backend.currents) == 0.0)


def test_the_server_sets_the_record_period_from_its_rate_and_checks_it(model):
    d = Driver(model)
    with pytest.raises(InputError, match="record_rate"):
        BridgeServer(d.core, record_rate=0.0)
    BridgeServer(d.core, record_rate=250.0)
    assert d.core.record_every == int(d.core.rate // 250.0) == 7
