"""Headless Chromium (software WebGL) opens the live view: the screenshot is not blank and shows the scene.

Skipped only when no Chromium is installed (CI installs Debian's ``chromium``; see .ci/run). With
``OHD_WRITE_VIEW_PNG=1`` the screenshot is also written to docs/view.png (the README's picture)."""

from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

viser = pytest.importorskip("viser", reason="viser (a dependency of the view) is not installed")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium on PATH (apt-get install -y chromium; .ci/run does)")


def chromium(url: str, user_dir: Path, *, debug: bool = True) -> subprocess.Popen:
    """Headless Chromium on ``url`` with software WebGL, no network but loopback, a fresh profile."""
    args = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader", "--disable-background-networking", "--disable-component-update",
            "--no-first-run", "--disable-default-apps", "--disable-sync", f"--user-data-dir={user_dir}",
            "--window-size=1280,800"]
    if debug:
        args.append("--remote-debugging-port=0")
    return subprocess.Popen([*args, url], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def screenshot(user_dir: Path, timeout: float = 30.0) -> bytes:
    """A PNG of the page through the DevTools protocol (Page.captureScreenshot)."""
    from websockets.sync.client import connect

    port_file = user_dir / "DevToolsActivePort"
    end = time.monotonic() + timeout
    while not port_file.exists() and time.monotonic() < end:
        time.sleep(0.1)
    port = int(port_file.read_text().split()[0])
    pages = [p for p in json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=10).read())
             if p.get("type") == "page"]
    with connect(pages[0]["webSocketDebuggerUrl"], max_size=2**26, open_timeout=10) as ws:
        ws.send(json.dumps({"id": 1, "method": "Page.captureScreenshot", "params": {"format": "png"}}))
        while True:
            m = json.loads(ws.recv(timeout=timeout))
            if m.get("id") == 1:
                return base64.b64decode(m["result"]["data"])


def _feed(view: object, stop: threading.Event) -> None:
    """Frames of fingers pressed 2 mm into what they touch, sliding and twisted past the torsional friction bound
    (drawn as the pipeline would report them), for the view's spec (one finger, or the pick demo's two and block)."""
    from origami_haptics.control.loopstats import LoopStats
    from origami_haptics.view.channel import FrameLayout

    nf, nb = view.spec.n_fingers, len(view.spec.bodies)
    lay = FrameLayout(nf, nb)
    out = np.zeros(lay.size)
    side = np.array([[0.0, 0.0, 0.0], [0.0, -0.03, 0.0], [0.0, 0.03, 0.0], [0.03, 0.0, 0.0]])[:nf]
    k = 0
    while not stop.is_set():
        t = k / 30
        rec = type("R", (), dict(
            t=t, finger=np.array([0.0, 0.002, 0.006]) + side, proxy=np.array([0.0, 0.0, 0.008]) + side,
            wrench_desired=np.array([0.0, -0.9, 1.0, -0.0015 * np.sin(t)]), wrench_command=np.zeros(4),
            wrench_achieved=np.array([0.0, -0.7, 0.8, -0.0011 * np.sin(t - 0.2)]),
            pose_target=np.array([0.0, -0.002, -0.022, 0.3]), pose_measured=np.array([0.0, -0.0018, -0.0218, 0.27]),
            currents=np.array([0.05, -0.03, 0.06, 0.02]), contact=np.full(nf, 2),
            bodies=np.tile([0.0, 0.0, 0.01, 1.0, 0.0, 0.0, 0.0], (nb, 1)), finger_wrench=np.zeros((nf, 6)),
            fault=None, torsion_slip=np.ones(nf, bool)))()  # twisted past the torsional bound: the picture shows it
        view.show(lay.unpack(lay.pack(rec, np.tile([np.cos(0.15), 0, 0, np.sin(0.15)], (nf, 1)),
                                      LoopStats(rate=1900.0, ticks=k * 63, overruns=0, jitter_p99=4e-5,
                                                compute_mean=1.1e-4), out), k))
        k += 1
        time.sleep(1 / 30)


def evaluate(user_dir: Path, expression: str, timeout: float = 30.0) -> object:
    """The value of a JavaScript expression in the page, through the DevTools protocol (Runtime.evaluate)."""
    from websockets.sync.client import connect

    port = int((user_dir / "DevToolsActivePort").read_text().split()[0])
    pages = [p for p in json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=10).read())
             if p.get("type") == "page"]
    with connect(pages[0]["webSocketDebuggerUrl"], max_size=2**26, open_timeout=10) as ws:
        ws.send(json.dumps({"id": 1, "method": "Runtime.evaluate",
                            "params": {"expression": expression, "returnByValue": True}}))
        while True:
            m = json.loads(ws.recv(timeout=timeout))
            if m.get("id") == 1:
                return m["result"]["result"].get("value")


#: Which of the panel's items a user sees without scrolling: each item's centre (the chart's bottom edge: its
#: whole plot) must hit-test to the item itself, not to something over it, nor be outside the window or clipped
#: by the panel's scrolling.
_VISIBLE = """(() => {
  const hit = (el, x, y) => { const e = document.elementFromPoint(x, y); return !!e && (el === e || el.contains(e)); };
  const out = {};
  for (const t of document.querySelectorAll('.u-title')) {
    const chart = t.closest('.uplot'); const r = chart.getBoundingClientRect();
    out[t.textContent.trim()] = hit(chart, r.left + r.width / 2, r.bottom - 4) && hit(chart, r.left + r.width / 2, r.top + 4);
  }
  for (const s of document.querySelectorAll('[role=slider]')) {
    const r = s.getBoundingClientRect(); out['slider'] = (out['slider'] || false) || hit(s, r.left + r.width / 2, r.top + r.height / 2);
  }
  return out; })()"""


#: Each strip chart as uPlot drew it (viser's page registers its charts in window.__viserTestpoints): the x and y
#: scales and the tick labels of the y axis.
_CHARTS = """(() => { const out = {}; for (const v of Object.values(((window.__viserTestpoints || {}).uplots) || {})) {
  const c = v.chart; out[(c.root.querySelector('.u-title') || {}).textContent] =
    {x: [c.scales.x.min, c.scales.x.max], last: c.data[0][c.data[0].length - 1], y: [c.scales.y.min, c.scales.y.max],
     labels: c.axes[1]._values}; }
  return out; })()"""


def _looks_drawn(img: np.ndarray) -> bool:
    """The screenshot shows the page, drawn: many colours and real contrast (a blank or failed WebGL page is one
    flat colour), and the 3-D canvas left of the panel is drawn, not just the GUI (its centre is not uniform)."""
    h, w = img.shape[:2]
    centre = img[int(0.3 * h):int(0.8 * h), int(0.25 * w):int(0.6 * w)]
    return bool(img.std() > 20.0 and len(np.unique(img.reshape(-1, 3), axis=0)) > 500 and centre.std() > 10.0)


@pytest.mark.heavy
def test_headless_chromium_renders_the_view_through_the_token_proxy(tmp_path: Path) -> None:
    import io

    from PIL import Image

    from origami_haptics.view.proxy import new_token, serve_view
    from origami_haptics.view.session import pick_spec

    # through the token proxy on another loopback address, as a lab network would see it: the browser opens the
    # address with ?token=, and its assets and WebSocket must get through on the cookie the proxy sets. The pick
    # demo's view: its panel has the most in it (the grip slider above the charts)
    view, proxy, url, _ = serve_view(pick_spec(), host="127.0.0.2", port=0, token=new_token())
    stop = threading.Event()
    feeder = threading.Thread(target=_feed, args=(view, stop), daemon=True)
    feeder.start()
    proc = chromium(url, tmp_path / "profile")
    img, shown, charts = None, {}, {}
    try:
        end = time.monotonic() + 60
        while not view.server.get_clients() and time.monotonic() < end:
            time.sleep(0.2)
        assert view.server.get_clients(), "the page never connected to the view (through the token proxy)"
        assert proxy.sockets >= 1 and proxy.refused == 0
        # software WebGL draws slowly, the more so on a busy machine, and the canvas fades in after the scene
        # arrives: the page is looked at until it shows what it must (or a generous deadline), so what is asserted
        # below is the page's content, not how fast this machine drew it
        end = time.monotonic() + 180
        while time.monotonic() < end:
            try:
                png = screenshot(tmp_path / "profile")
                img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
                shown = evaluate(tmp_path / "profile", _VISIBLE) or {}
                charts = evaluate(tmp_path / "profile", _CHARTS) or {}
            except TimeoutError:  # the page's main thread busy drawing: look again
                continue
            if _looks_drawn(img) and all(shown.get(k) for k in ("Fz [N]", "Mz [N·mm]", "slider")) and \
                    len(charts) == 4 and all(c["labels"] for c in charts.values()):
                break
            time.sleep(1.0)
    finally:
        proc.terminate()
        proc.wait(10)
        stop.set()
        feeder.join(2)
        proxy.close()
        view.close()
    h, w = img.shape[:2]
    assert h > 400 and w > 800
    assert _looks_drawn(img), (img.std(), len(np.unique(img.reshape(-1, 3), axis=0)))
    # a 1280×800 window shows the normal force and torsion charts and the grip slider without scrolling
    assert shown.get("Fz [N]") and shown.get("Mz [N·mm]") and shown.get("slider"), shown
    # the strip charts as drawn (issue 26 item 5): the 6 s window ending at the newest sample (it was left ~1 s
    # wide at the history's start after a y-range change), y ticks on round numbers with no "-0" label (and not
    # uPlot's 0..100 for flat data), at least two labels on each, flat charts too
    assert len(charts) == 4, charts
    for name, c in charts.items():
        assert c["x"][1] - c["x"][0] == pytest.approx(6.0) and abs(c["x"][1] - c["last"]) < 1.0, (name, c)
        assert len(c["labels"]) >= 2 and not {"-0", "−0"} & set(c["labels"]), (name, c)
        assert c["y"][0] <= 0 <= c["y"][1] and c["y"][1] - c["y"][0] <= 10, (name, c)
    if os.environ.get("OHD_WRITE_VIEW_PNG"):
        docs = Path(__file__).resolve().parents[1] / "docs"
        docs.mkdir(exist_ok=True)
        (docs / "view.png").write_bytes(png)
