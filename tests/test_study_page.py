"""The participant's page (study/page.py): token, answers, stop button and a closed page, on a real HTTP server on
127.0.0.1 driven by a scripted client (no browser)."""

from __future__ import annotations

import copy
import json
import threading
import time
import tomllib
import urllib.error
import urllib.request
from pathlib import Path

import pandas as pd
import pytest

import origami_haptics as oh
from origami_haptics.study.page import PageResponder
from origami_haptics.study.run import run_session
from origami_haptics.study.spec import study_from_dict

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def study():
    d = tomllib.loads((EXAMPLES / "study_torsion.toml").read_text(encoding="utf-8"))
    d = copy.deepcopy(d)
    d["design"].update(trials_per_condition=2, practice_trials=0)
    return study_from_dict(d, source=json.dumps(d))


class Client(threading.Thread):
    """A scripted participant: heartbeats every 50 ms, answers +1; ``stop_after`` answers it presses stop;
    ``close_after`` answers it closes the page (no more heartbeats)."""

    def __init__(self, page: PageResponder, stop_after: int = 10**9, close_after: int = 10**9) -> None:
        super().__init__(daemon=True)
        self.page, self.stop_after, self.close_after = page, stop_after, close_after
        self.done = threading.Event()
        self.answers = 0
        base = page.url.split("/?")[0]
        self.q = f"?token={page.token}"
        self.base = base

    def post(self, path: str, body: dict) -> None:
        req = urllib.request.Request(f"{self.base}/{path}{self.q}", data=json.dumps(body).encode(), method="POST")
        urllib.request.urlopen(req, timeout=5).read()

    def run(self) -> None:
        while not self.done.is_set():
            if self.answers >= self.close_after:
                return  # the page is closed: nothing more is sent
            self.post("beat", {})
            st = json.loads(urllib.request.urlopen(f"{self.base}/state{self.q}", timeout=5).read())
            if self.answers >= self.stop_after:
                self.post("stop", {})
            elif st["asking"] is not None:
                self.post("answer", {"trial": st["asking"], "answer": 1})
                self.answers += 1
                time.sleep(0.06)  # the next state shows the next trial
            time.sleep(0.05)


def test_the_page_needs_its_token_and_serves_only_loopback():
    page = PageResponder("t", "x", ("a", "b"))
    try:
        assert page.server.server_address[0] == "127.0.0.1"
        base = page.url.split("/?")[0]
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(base + "/", timeout=5)
        assert e.value.code == 403
        with pytest.raises(urllib.error.HTTPError):
            urllib.request.urlopen(base + "/?token=wrong", timeout=5)
        html = urllib.request.urlopen(page.url, timeout=5).read().decode()
        assert "STOP" in html and "ArrowLeft" in html
    finally:
        page.close()


def _run(study, tmp_path, **client):
    page = PageResponder(study.name, "x", ("turn −", "turn +"), timeout=0.5)
    c = Client(page, **client)
    c.start()
    try:
        page.wait_ready(10.0)
        return run_session(study, "P01", tmp_path, model=oh.default_model(), responder=page), c
    finally:
        c.done.set()
        page.close()


def test_a_participant_answers_through_the_page(study, tmp_path):
    r, c = _run(study, tmp_path)
    assert r.complete and c.answers == r.total == 6
    tr = pd.read_csv(next(r.folder.glob("*_trials.csv")))
    assert list(tr["response"]) == [1] * 6 and (tr["rt"] > 0).all()
    assert r.folder.parts[-2] == "sub-P01"


def test_the_stop_button_on_the_page_stops_the_run(study, tmp_path):
    r, _ = _run(study, tmp_path, stop_after=2)
    assert r.stopped and "pressed stop" in r.stopped and r.done == 2


def test_a_closed_page_stops_the_run(study, tmp_path):
    r, _ = _run(study, tmp_path, close_after=3)
    assert r.stopped and "stopped answering" in r.stopped and r.done == 3
