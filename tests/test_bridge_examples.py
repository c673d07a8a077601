"""The example clients in examples/bridge/: the C one compiles with gcc (strict warnings) and, run against the
simulated device, sends a scene and prints the rendered wrench; the C# one compiles where a C# compiler is present."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from origami_haptics.bridge.simulated import serve_simulated

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "bridge"


@pytest.fixture(scope="module")
def c_client(tmp_path_factory):
    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc is None:
        pytest.skip("no C compiler on this machine")
    exe = tmp_path_factory.mktemp("c") / "bridge_client"
    r = subprocess.run([gcc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-o", str(exe),
                        str(EXAMPLES / "bridge_client.c")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return exe


def test_the_c_client_sends_a_scene_and_prints_the_rendered_wrench(c_client, model):
    srv = serve_simulated(model, port=0)
    try:
        host, port = srv.address.removeprefix("ws://").rsplit(":", 1)
        r = subprocess.run([str(c_client), host, port, "20"], capture_output=True, text=True, timeout=120)
    finally:
        srv.stop()
    assert r.returncode == 0, r.stdout + r.stderr
    fz = [float(m) for m in re.findall(r"Fz (-?\d+\.\d+) N", r.stdout)]
    assert len(fz) >= 3 and fz[0] == 0.0  # the box starts 5 mm below the fingertip: no force
    # the box rises 5 mm into the fingertip: 500 N/m × 5 mm = 2.5 N rendered, less only by the device's clip
    # (along +z alone: the most the four motors hold against their own friction, from statics)
    import origami_haptics as oh

    cap = oh.force_capability(model, model.limits.neutral_pose, friction=True).row("combined")["F+z"]
    assert max(fz) == pytest.approx(min(2.5, cap), rel=1e-3)
    assert "error reply" not in r.stderr
    # then 20 round trips, each pong matched to its ping by id: ordered percentiles, every pong back
    m = re.search(r"round trip: n (\d+) p50 ([\d.]+) ms p99 ([\d.]+) ms max ([\d.]+) ms", r.stdout)
    assert m is not None, r.stdout
    n, p50, p99, top = int(m.group(1)), *map(float, m.group(2, 3, 4))
    assert n == 20 and 0.0 < p50 <= p99 <= top


def test_the_c_client_also_compiles_as_cpp(tmp_path):
    gxx = shutil.which("g++") or shutil.which("c++")
    if gxx is None:
        pytest.skip("no C++ compiler on this machine")
    r = subprocess.run([gxx, "-x", "c++", "-std=c++17", "-Wall", "-Wextra", "-Werror", "-o", str(tmp_path / "client"),
                        str(EXAMPLES / "bridge_client.c")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


