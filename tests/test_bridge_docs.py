"""docs/bridge.md's worked session, run as written (a plain `websockets` client in one thread) against the simulated
device: the finger starts outside the box, presses 2 mm in, and the force it prints is Hooke's 500 N/m × 2 mm."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from origami_haptics.bridge.simulated import serve_simulated

DOCS = Path(__file__).resolve().parent.parent / "docs" / "bridge.md"


def session_block() -> str:
    text = DOCS.read_text(encoding="utf-8")
    m = re.search(r"<!-- bridge-docs-session -->\n```python\n(.*?)```", text, re.DOTALL)
    assert m is not None, "docs/bridge.md lost its worked session"
    return m.group(1)


def test_the_docs_session_renders_the_press_it_describes(model, tmp_path):
    script = tmp_path / "session.py"
    script.write_text(session_block(), encoding="utf-8")
    srv = serve_simulated(model, port=0)
    try:
        env = {**os.environ, "OHD_BRIDGE_URL": srv.address}
        env.pop("OHD_BRIDGE_TOKEN", None)
        r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120, env=env)
    finally:
        srv.stop()
    assert r.returncode == 0, r.stdout + r.stderr
    assert "refused" not in r.stdout, r.stdout
    m = re.search(r"felt Fz (-?[\d.]+) N, contact (\d), proxy z ([\d.]+) mm", r.stdout)
    assert m is not None, r.stdout
    fz, contact, proxy_z = float(m.group(1)), int(m.group(2)), float(m.group(3))
    # independent: a 500 N/m surface pressed 2 mm pushes back with 1.0 N; the proxy stays on the surface, its centre
    # one fingertip radius above the top (40 + 8 mm)
    assert fz == pytest.approx(1.0, rel=0.03)
    assert contact in (1, 2) and proxy_z == pytest.approx(48.0, abs=0.05)
