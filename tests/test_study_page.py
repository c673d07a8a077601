"""The participant's and the experimenter's pages (view.panel.PanelServer serving study.page.PageResponder): tokens,
refused input, answers and stops reaching the run, and force ending within the pipeline's fade on a stop, a closed
page and a lapsed heartbeat. A real HTTP server on 127.0.0.1 driven by a scripted client (no browser: the browser
test is tests/test_view_participant.py)."""

from __future__ import annotations

import copy
import json
import threading
import time
import tomllib
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import origami_haptics as oh
from origami_haptics.study.page import PageResponder
from origami_haptics.study.run import run_session
from origami_haptics.study.spec import study_from_dict
from origami_haptics.view.panel import MAX_BODY, PanelServer

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
DOC = tomllib.loads((EXAMPLES / "study_torsion.toml").read_text(encoding="utf-8"))


def _study(**task):
    d = copy.deepcopy(DOC)
    d["design"].update(trials_per_condition=2, practice_trials=0)
    d["task"].update(task)
    return study_from_dict(d, source=json.dumps(d))


@pytest.fixture(scope="module")
def study():
    return _study()


def call(url: str, body: object = None, raw: bytes | None = None) -> tuple[int, object]:
    """(status, decoded JSON or text) of a GET (no body) or a POST."""
    data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
    req = urllib.request.Request(url, data=data, method="GET" if data is None else "POST")
    try:
        with urllib.request.urlopen(req, timeout=5) as r:
            status, text = r.status, r.read().decode()
    except urllib.error.HTTPError as e:
        status, text = e.code, e.read().decode()
    try:
        return status, json.loads(text)
    except ValueError:
        return status, text


def p_url(panel: PanelServer, path: str, token: str | None = None) -> str:
    return f"{panel.base}/{path}?token={panel.token if token is None else token}"


def e_url(panel: PanelServer, path: str = "", token: str | None = None) -> str:
    return f"{panel.base}/experimenter{'/' + path if path else ''}?token=" + (
        panel.experimenter_token if token is None else token)


@pytest.fixture()
def panel():
    desk = PageResponder("t", "x", ("turn −", "turn +"), participant="P07")
    panel = PanelServer(desk)
    yield panel
    panel.close()


def test_each_page_needs_its_own_token_and_only_loopback_is_served(panel):
    assert panel.server.server_address[0] == "127.0.0.1"
    for url in (f"{panel.base}/", p_url(panel, "", "wrong"), p_url(panel, "", panel.experimenter_token),
                e_url(panel, "", panel.token), e_url(panel, "state", panel.token), p_url(panel, "state", "")):
        status, body = call(url)
        assert status == 403 and "token required" in body["error"], url
    # the participant's token cannot stop the run from the experimenter's side, nor the other way round
    assert call(e_url(panel, "stop", panel.token), {})[0] == 403
    assert call(p_url(panel, "stop", panel.experimenter_token), {})[0] == 403
    assert panel.desk.stopped_by is None
    status, page = call(p_url(panel, ""))
    assert status == 200 and "STOP" in page and "ArrowLeft" in page and "iframe" not in page  # no scene given
    status, page = call(e_url(panel))
    assert status == 200 and "recent responses" in page


def test_the_participants_state_never_holds_the_stimulus(panel):
    desk = panel.desk
    desk.trial_started({"trial": 3, "condition": "all", "practice": False, "cue": "mz", "level": 0.002, "sign": -1})
    _, st = call(p_url(panel, "state"))
    assert not {"level", "sign", "trial", "condition"} & set(st) and "0.002" not in json.dumps(st)
    _, ex = call(e_url(panel, "state"))
    assert ex["participant"] == "P07" and ex["trial"]["level"] == 0.002 and ex["trial"]["sign"] == -1


@pytest.mark.parametrize("path, body, status, message", [
    ("answer", {"trial": 1, "answer": 2}, 400, "answer must be -1 or 1, got 2"),
    ("answer", {"trial": 1, "answer": "1"}, 400, "answer must be -1 or 1, got '1'"),
    ("answer", {"trial": 1, "answer": True}, 400, "answer must be -1 or 1, got True"),
    ("answer", {"trial": 0, "answer": 1}, 400, "trial must be an integer ≥ 1, got 0"),
    ("answer", [1, 1], 400, "an answer is a JSON object"),
    ("answer", b"{not json", 400, "the body must be JSON"),
    ("answer", b"x" * (MAX_BODY + 1), 413, f"over the limit of {MAX_BODY}"),
    ("answer", {"trial": 1, "answer": 1}, 409, "trial 1 is not being asked (now: none)"),
    ("teleport", {}, 404, "no POST /teleport here"),
], ids=["two", "string", "bool", "trial0", "list", "notjson", "toobig", "notasked", "path"])
def test_bad_input_is_refused_with_a_clear_error(panel, path, body, status, message):
    raw = body if isinstance(body, bytes) else None
    got, reply = call(p_url(panel, path), None if raw else body, raw)
    assert got == status and message in reply["error"]
    assert panel.refused == 1 and panel.desk.stopped_by is None


def test_bad_panel_arguments_are_refused():
    desk = PageResponder("t", "x", ("a", "b"))
    with pytest.raises(oh.OrigamiHapticsError, match="loopback address"):
        PanelServer(desk, scene_url="http://10.0.0.2:8080")
    with pytest.raises(oh.OrigamiHapticsError, match=r"port must be an int in \[0, 65535\], got 70000"):
        PanelServer(desk, port=70000)
    with pytest.raises(oh.OrigamiHapticsError, match="must be finite and > 0"):
        PageResponder("t", "x", ("a", "b"), timeout=0.0)


class Client(threading.Thread):
    """A scripted participant: heartbeats every 50 ms, answers +1; after ``stop_after`` answers its page (or the
    experimenter's, ``by``) presses stop; after ``close_after`` answers it closes the page (a last ``/bye``)."""

    def __init__(self, panel: PanelServer, stop_after: int = 10**9, close_after: int = 10**9,
                 by: str = "participant") -> None:
        super().__init__(daemon=True)
        self.panel, self.stop_after, self.close_after, self.by = panel, stop_after, close_after, by
        self.done = threading.Event()
        self.answers = 0

    def run(self) -> None:
        while not self.done.is_set():
            if self.answers >= self.close_after:
                call(p_url(self.panel, "bye"), {})
                return
            call(p_url(self.panel, "beat"), {})
            _, st = call(p_url(self.panel, "state"))
            if self.answers >= self.stop_after:
                call(p_url(self.panel, "stop") if self.by == "participant" else e_url(self.panel, "stop"), {})
            elif st["asking"] is not None:
                assert call(p_url(self.panel, "answer"), {"trial": st["asking"], "answer": 1})[0] == 200
                self.answers += 1
            time.sleep(0.05)


def _run(study, tmp_path, **client):
    desk = PageResponder(study.name, "x", ("turn −", "turn +"), participant="P01", timeout=0.5)
    panel = PanelServer(desk)
    c = Client(panel, **client)
    c.start()
    try:
        desk.wait_ready(10.0, panel.url)
        r = run_session(study, "P01", tmp_path, model=oh.default_model(), responder=desk, on_tick=desk.observe)
        return r, c, desk
    finally:
        c.done.set()
        c.join(10.0)  # its last call answered before the page's server goes (else it raises in its own thread)
        panel.close()


def test_a_participants_answers_reach_the_run_and_the_experimenters_page(study, tmp_path):
    r, c, desk = _run(study, tmp_path)
    assert r.complete and c.answers == r.total == 6
    tr = pd.read_csv(next(r.folder.glob("*_trials.csv")))
    assert list(tr["response"]) == [1] * 6 and (tr["rt"] > 0).all()
    assert r.folder.parts[-2] == "sub-P01"
    ex = desk.experimenter_state()  # what the experimenter's page lists: newest first, with the stimulus
    assert [x["trial"] for x in ex["recent"]] == [6, 5, 4, 3, 2, 1]
    assert [x["sign"] for x in ex["recent"]] == list(tr["sign"])[::-1]
    assert [x["correct"] for x in ex["recent"]] == list(tr["correct"])[::-1]
    assert ex["progress"] == "trial 6 of 6" and ex["live"]["t"] > 0 and len(ex["live"]["command"]) == 4


@pytest.mark.parametrize("by", ["participant", "experimenter"])
def test_stop_on_either_page_stops_the_run(study, tmp_path, by):
    r, _, _ = _run(study, tmp_path, stop_after=2, by=by)
    assert r.stopped and f"the {by} pressed stop" in r.stopped and r.done == 2


def test_a_closed_page_stops_the_run(study, tmp_path):
    r, _, _ = _run(study, tmp_path, close_after=3)
    assert r.stopped and "stopped answering" in r.stopped and r.done == 3


# ------------------------------------------------------------- force ends within the fade (ticks, simulated time)
def _trial(at, action, study, timeout=0.5):
    """One discrimination trial whose tick hook sends ``action(panel)`` (a URL) over HTTP at pipeline time ``at``
    (from the run's thread, so it lands between two known ticks); the page's clock is the pipeline's."""
    desk = PageResponder("t", "x", ("a", "b"), timeout=timeout)
    panel = PanelServer(desk)
    try:
        return _trial_on(panel, desk, at, action(panel), study)
    finally:
        panel.close()


def _trial_on(panel, desk, at, action, study):
    from origami_haptics.sim.backend import simulated_pipeline
    from origami_haptics.study.discrimination import run_discrimination_trial
    from origami_haptics.study.ticks import Guard, StudyStopped, TickLog

    pipe = simulated_pipeline(oh.default_model(), None, mask=(True, True, True, True))
    desk.clock = lambda: pipe.t
    t0 = pipe.t
    sent, ticks = {}, [0]
    beats_after = "stop" in action  # a stop comes from an open page; a closed or frozen one sends no more beats

    def hook(rec):
        ticks[0] += 1
        if "t" not in sent and rec.t >= t0 + at:
            sent["t"] = rec.t
            assert call(action, {})[0] == 200
        elif ("t" not in sent or beats_after) and ticks[0] % 20 == 0:  # a beat every 20 ticks (10.5 ms)
            call(p_url(panel, "beat"), {})

    call(p_url(panel, "beat"), {})
    log = TickLog()
    with pytest.raises(StudyStopped) as e:
        run_discrimination_trial(pipe, study.task, 0.003, 1, Guard(pipe, desk, study.limits.vector, hook), log)
    return pipe, log.frame(1), sent["t"] - t0, str(e.value), t0


@pytest.mark.parametrize("who", ["participant", "experimenter"])
def test_a_stop_from_a_page_ends_force_before_the_next_tick(who):
    url = (lambda p: p_url(p, "stop")) if who == "participant" else (lambda p: e_url(p, "stop"))
    pipe, ticks, pressed, why, t0 = _trial(0.1, url, _study())
    assert f"the {who} pressed stop" in why
    # the tick whose hook sent the stop is the last one: force on up to it, none written after it
    assert ticks["t"].iloc[-1] - t0 == pytest.approx(pressed) and abs(ticks["command_fz"].iloc[-1]) > 0.1
    assert np.all(pipe.backend.currents == 0.0) and pipe.state.value != "enabled"
    pipe.close()


@pytest.mark.parametrize("how", ["closed", "lapsed"])
def test_a_closed_page_or_a_lapsed_heartbeat_fades_the_force_within_the_pipelines_fade(how):
    timeout = 0.1
    # closed: the page's last message; lapsed: the beats just stop (a frozen page), the last one at `at`
    pipe, t, at, why, t0 = _trial(0.2, lambda p: p_url(p, "bye" if how == "closed" else "beat"), _study(duration=0.8),
                                  timeout)
    assert "stopped answering" in why
    hold, fade, period = pipe.hold, pipe.fade, pipe.period
    gone = at + (0.0 if how == "closed" else timeout)  # when the heartbeat counts as lapsed
    tt = t["t"].to_numpy() - t0
    cmd = np.abs(t[[f"command_{c}" for c in ("fx", "fy", "fz", "mz")]].to_numpy())
    assert cmd[(tt > at - 0.05) & (tt < at), 2].min() > 0.1  # the force was on
    zero = np.flatnonzero(np.all(cmd == 0.0, axis=1))
    assert zero.size and np.all(cmd[zero[0]:] == 0.0)  # off, and it stayed off
    assert tt[zero[0]] <= gone + hold + fade + 2 * period  # within the hold and the fade
    assert np.all(np.diff(cmd[tt >= gone + hold + period, 2]) <= 1e-12)  # faded out, never up
    assert tt[-1] <= tt[zero[0]] + 2 * period  # and the run stopped then (zero current)
    assert np.all(pipe.backend.currents == 0.0)
    pipe.close()
