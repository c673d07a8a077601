"""The live view's participant mode (view.panel, ``ohd study run --participant P01``): the participant's scene
without the stimulus, the pacer that holds a study's simulated time to the wall clock, and headless Chromium
answering one trial with an arrow key and pressing stop (the space bar) on the page ``ohd study run`` serves."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
import tomllib
import urllib.request
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import tomli_w

viser = pytest.importorskip("viser", reason="viser (a dependency of the view) is not installed")
ROOT = Path(__file__).resolve().parents[1]


def test_the_participants_scene_shows_no_force_device_or_chart():
    from origami_haptics.view.server import ViewServer
    from origami_haptics.view.spec import SceneSpec

    full, blind = ViewServer(SceneSpec(())), ViewServer(SceneSpec((), forces=False))
    try:
        assert {"/wrench/desired", "/wrench/label", "/device/tactor"} <= set(full.nodes) and len(full.charts) == 4
        assert not [n for n in blind.nodes if n.startswith(("/wrench", "/device", "/finger_wrench"))]
        assert blind.charts == [] and "/finger/0" in blind.nodes
    finally:
        full.close()
        blind.close()


def test_the_pacer_reanchors_after_a_wait_so_the_next_trial_is_paced_too():
    from origami_haptics.cli.view import SimPacer

    wall = {"t": 0.0}

    def sleep(d):
        wall["t"] += d

    pace = SimPacer(clock=lambda: wall["t"], sleep=sleep, gap=0.05)
    T = 1 / 1900
    for k in range(950):  # a trial of 0.5 s simulated: paced
        pace(k * T)
    assert wall["t"] == pytest.approx(949 * T, abs=3e-3)
    wall["t"] += 10.0  # the participant takes 10 s to answer; simulated time stood still
    start = wall["t"]
    for k in range(950, 1900):  # the next trial: paced again, not run at once to catch up
        pace(k * T)
        assert (k - 950) * T - (wall["t"] - start) <= 2e-3 + 1e-12
    assert wall["t"] - start == pytest.approx(949 * T, abs=3e-3)
    # without a gap (ohd run) a wait is never re-anchored: the ticks after it run at once
    plain = SimPacer(clock=lambda: wall["t"], sleep=sleep)
    plain(0.0)
    wall["t"] += 10.0
    before = wall["t"]
    for k in range(1, 1900):
        plain(k * T)
    assert wall["t"] == before


# ---------------------------------------------------------------------------------------------- the browser
CHROMIUM = next((p for p in ("/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome")
                 if os.path.exists(p)), None)


def _cdp(user_dir: Path, method: str, params: dict, timeout: float = 20.0) -> dict:
    """One DevTools protocol call on the page."""
    from websockets.sync.client import connect

    port = int((user_dir / "DevToolsActivePort").read_text().split()[0])
    pages = [p for p in json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=10).read())
             if p.get("type") == "page"]
    with connect(pages[0]["webSocketDebuggerUrl"], max_size=2**24, open_timeout=10) as ws:
        ws.send(json.dumps({"id": 1, "method": method, "params": params}))
        while True:
            m = json.loads(ws.recv(timeout=timeout))
            if m.get("id") == 1:
                return m.get("result", {})


def _key(user_dir: Path, key: str, code: str, vk: int) -> None:
    """A real key press (keyDown, keyUp) into the focused page, as the participant's keyboard sends it."""
    for kind in ("keyDown", "keyUp"):
        _cdp(user_dir, "Input.dispatchKeyEvent", {"type": kind, "key": key, "code": code,
                                                  "windowsVirtualKeyCode": vk, "nativeVirtualKeyCode": vk})


def _until(what, timeout: float = 60.0, every: float = 0.1):  # noqa: ANN001
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        got = what()
        if got:
            return got
        time.sleep(every)
    raise AssertionError(f"timed out waiting for {what.__doc__ or what}")


@pytest.mark.heavy
@pytest.mark.skipif(CHROMIUM is None, reason="no chromium (apt-get install -y chromium; .ci/run does)")
def test_chromium_answers_a_trial_with_an_arrow_key_and_stops_with_the_space_bar(tmp_path):
    doc = tomllib.loads((ROOT / "examples" / "study_torsion.toml").read_text(encoding="utf-8"))
    doc["design"].update(trials_per_condition=2, practice_trials=0)
    study = tmp_path / "s.toml"
    study.write_text(tomli_w.dumps(doc), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
    run = subprocess.Popen([sys.executable, "-m", "origami_haptics.cli.main", "study", "run", str(study),
                            "--participant", "P01", "--out", str(tmp_path / "data"), "--json"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    err: list[str] = []
    threading.Thread(target=lambda: err.extend(run.stderr), daemon=True).start()
    browser = None
    try:
        def urls():
            """the two addresses on stderr"""
            lines = [ln for ln in err if "page" in ln and "http://127.0.0.1:" in ln]
            return [ln.split(": ", 1)[1].strip() for ln in lines] if len(lines) >= 2 else None

        participant, experimenter = _until(urls, 90.0)
        assert participant.split("token=")[1] != experimenter.split("token=")[1]
        state = lambda: json.loads(urllib.request.urlopen(experimenter.replace("/experimenter?", "/experimenter/state?"),
                                                          timeout=5).read())  # noqa: E731
        profile = tmp_path / "profile"
        browser = subprocess.Popen([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
                                    "--enable-unsafe-swiftshader", "--no-first-run", "--disable-sync",
                                    "--disable-background-networking", f"--user-data-dir={profile}",
                                    "--remote-debugging-port=0", "--window-size=1280,800", participant],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        # the page's heartbeat starts the run; trial 1 is felt, then asked
        _until(lambda: state()["asking"] == 1, 90.0)
        # the 3-D scene (the view's own page, another site: its own renderer) is a child frame of the page
        port = int((profile / "DevToolsActivePort").read_text().split()[0])
        targets = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=10).read())
        page = next(t for t in targets if t["type"] == "page")
        frames = [t["url"] for t in targets if t["type"] == "iframe" and t.get("parentId") == page["id"]]
        assert len(frames) == 1 and frames[0].startswith("http://localhost:"), targets
        # the page polls its state: the key counts once the page itself shows the question (a key pressed before
        # it shows the buttons answers nothing, as it should)
        shown = lambda: _cdp(profile, "Runtime.evaluate", {"expression": "!answer.hidden",  # noqa: E731
                                                          "returnByValue": True})["result"].get("value")
        _until(shown, 30.0)
        _key(profile, "ArrowRight", "ArrowRight", 39)
        first = _until(lambda: state()["recent"], 30.0)
        assert first[0]["trial"] == 1 and first[0]["response"] == 1
        _key(profile, " ", "Space", 32)  # during trial 2 or its question: the run stops with 1 trial done
        out, _ = run.communicate(timeout=60)
    finally:
        if browser is not None:
            browser.terminate()
            browser.wait(10)
        if run.poll() is None:
            run.terminate()
            run.wait(30)
    assert run.returncode == 1, "".join(err)
    (session,) = json.loads(out)["sessions"]
    assert "the participant pressed stop" in session["stopped"] and session["done"] == 1
    tr = pd.read_csv(next((tmp_path / "data" / "sub-P01" / "ses-1").glob("*_trials.csv")))
    assert list(tr["response"]) == [1] and np.isfinite(tr["rt"]).all() and tr["rt"].iloc[0] > 0
