"""The C# client of examples/bridge/ (OrigamiBridgeClient.cs, the one a Unity application copies) compiled as a
console program with Mono's mcs (warnings as errors, C# 7.2: within what Unity 2021 takes) and run against the
simulated ``ohd bridge`` with a token, through a relay that records every frame it sends.

Checked from the client's own output: the welcome, the scene_ack of its scene, the states it read (session,
device.state, contact, wrench: the docs' words) with a normal force that rises from zero to the box's spring force
(or the device's clip), and its round trips. Checked from the wire: every frame it sent is valid against
docs/bridge-schema.json, the hello carries the token byte for byte (it holds a quote and a backslash: JSON
escaping), and the last frame is ``bye``, followed by a normal close; the server's session has then ended.

Skipped only when no C# compiler is installed (``.ci/run`` installs mono-mcs)."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import threading
from pathlib import Path

import pytest

from origami_haptics.bridge.simulated import serve_simulated
from tests.waiting import wait_for

ROOT = Path(__file__).resolve().parent.parent
SOURCE = ROOT / "examples" / "bridge" / "OrigamiBridgeClient.cs"
# at least 16 characters (the server's rule); a quote and a backslash, which the hello must escape
TOKEN = 'lab "bench" \\ token 0123'
PINGS = 20


@pytest.fixture(scope="module")
def csharp_client(tmp_path_factory) -> list[str]:
    """The compiled console program, as the command that runs it."""
    compiler = shutil.which("mcs") or shutil.which("csc")
    if compiler is None:
        pytest.skip("no C# compiler (mcs or csc) on this machine (Debian: apt-get install mono-mcs; .ci/run does)")
    exe = tmp_path_factory.mktemp("csharp") / "OrigamiBridgeClient.exe"
    r = subprocess.run([compiler, "-langversion:7.2", "-warn:4", "-warnaserror+", f"-out:{exe}", str(SOURCE)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "warning" not in (r.stdout + r.stderr).lower(), r.stdout + r.stderr
    mono = shutil.which("mono")
    assert mono is not None, f"{compiler} is installed but no mono runtime to run what it compiled"
    return [mono, str(exe)]


class Relay:
    """A WebSocket relay between the client and the bridge: passes every frame both ways unchanged, and records
    the frames the client sent and the close code it sent."""

    def __init__(self, upstream: str) -> None:
        from websockets.sync.server import serve

        self.upstream, self.frames, self.close_codes = upstream, [], []
        self.server = serve(self._handle, "127.0.0.1", 0)
        self.address = "ws://127.0.0.1:%d" % self.server.socket.getsockname()[1]
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def _handle(self, client) -> None:  # noqa: ANN001 - a websockets ServerConnection
        from websockets.exceptions import ConnectionClosed
        from websockets.sync.client import connect

        with connect(self.upstream) as up:
            def down() -> None:
                try:
                    for m in up:
                        client.send(m)
                except ConnectionClosed:
                    pass
                client.close()  # the bridge closed (after a bye, or refusing): so does the relay

            th = threading.Thread(target=down, daemon=True)
            th.start()
            try:
                for m in client:
                    self.frames.append(m)
                    up.send(m)
            except ConnectionClosed:
                pass
            self.close_codes.append(client.close_code)
            up.close()
            th.join(5)

    def stop(self) -> None:
        self.server.shutdown()


def _run(cmd: list[str], address: str, token: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*cmd, address, *args], capture_output=True, text=True, timeout=60,
                          env={**os.environ, "OHD_BRIDGE_TOKEN": token})


def test_the_csharp_client_presses_a_finger_reads_states_and_says_bye(csharp_client, model):
    import jsonschema

    import origami_haptics as oh

    srv = serve_simulated(model, port=0, token=TOKEN)
    relay = Relay(srv.address)
    try:
        r = _run(csharp_client, relay.address, TOKEN, str(PINGS))
        # the bye ended the session: nobody controls the device any more
        wait_for(lambda: srv.core.controller is None, "the session's end after the bye")
        wait_for(lambda: relay.close_codes, "the relay to see the client's close")
        session = srv.core.session
    finally:
        relay.stop()
        srv.stop()
    out = r.stdout
    assert r.returncode == 0, out + r.stderr

    # its own output, in the docs' words
    assert re.search(r"^welcome: client_id \d+, controls true, rate 90 Hz$", out, re.M), out
    ack = re.search(r"^scene_ack: seq 1, session (\d+), fade_in ([\d.]+) s$", out, re.M)
    assert ack is not None, out
    assert int(ack.group(1)) == session == 1 and float(ack.group(2)) > 0.0
    states = re.findall(r"^state: session (\d+), device\.state (\w+), contact (\d), wrench Fx (-?[\d.]+) N  "
                        r"Fy (-?[\d.]+) N  Fz (-?[\d.]+) N  Mz (-?[\d.]+) N m$", out, re.M)
    assert len(states) >= 5, out
    assert all(int(s[0]) == session and s[1] == "running" for s in states), out
    fz = [float(s[5]) for s in states]
    # the fingertip starts 5 mm above the box: free, no force; it ends 5 mm in: 500 N/m × 5 mm = 2.5 N, less only by
    # the device's clip along +z (the most the four motors hold against their own friction, from statics)
    assert states[0][2] == "0" and fz[0] == 0.0
    cap = oh.force_capability(model, model.limits.neutral_pose, friction=True).row("combined")["F+z"]
    assert max(fz) == pytest.approx(min(2.5, cap), rel=1e-3)
    assert all(s[2] == "1" for s, f in zip(states, fz) if f > 0.0)  # a force only in contact
    m = re.search(r"^max Fz ([\d.]+) N over (\d+) state messages$", out, re.M)
    assert m is not None and float(m.group(1)) == max(fz), out
    st = re.search(r"^states: (\d+) in ([\d.]+) s: ([\d.]+)/s \(asked for 90\)$", out, re.M)
    assert st is not None and st.group(1) == m.group(2), out
    assert float(st.group(3)) == pytest.approx(int(st.group(1)) / float(st.group(2)), rel=0.01)  # printed rounded
    rt = re.search(r"^round trip: n (\d+) p50 ([\d.]+) ms p99 ([\d.]+) ms max ([\d.]+) ms$", out, re.M)
    assert rt is not None, out
    n, p50, p99, top = int(rt.group(1)), *map(float, rt.group(2, 3, 4))
    assert n == PINGS and 0.0 < p50 <= p99 <= top
    assert out.rstrip().endswith("bye: closed, done")

    # the wire: every frame valid against the schema file; the token byte for byte; the bye last, then a close
    schema = json.loads((ROOT / "docs" / "bridge-schema.json").read_text())
    validator = jsonschema.validators.validator_for(schema)(schema)  # built once: validate() rebuilds it each call
    msgs = [json.loads(f) for f in relay.frames]
    for msg in msgs:
        validator.validate(msg)
    assert msgs[0]["type"] == "hello" and msgs[0]["token"] == TOKEN and msgs[0]["client"] == "csharp"
    assert [m["seq"] for m in msgs if m["type"] == "scene"] == [1]
    assert [m["id"] for m in msgs if m["type"] == "ping"] == list(range(1, PINGS + 1))
    assert sum(m["type"] == "pose" for m in msgs) >= 90  # 90 Hz for 1.6 s, and on while it pings
    assert msgs[-1] == {"type": "bye"} and sum(m["type"] == "bye" for m in msgs) == 1
    assert relay.close_codes == [1000]


def test_the_csharp_client_refused_for_a_wrong_token_says_so(csharp_client, model):
    srv = serve_simulated(model, port=0, token=TOKEN, warm=False)
    try:
        r = _run(csharp_client, srv.address, TOKEN + "x")
    finally:
        srv.stop()
    assert r.returncode == 1
    assert "cannot connect" in r.stderr and "unauthorised" in r.stderr, r.stdout + r.stderr
    assert "welcome" not in r.stdout


# The members of Unity's API that BridgeBehaviour uses, declared with their signatures in Unity's scripting reference
# (UnityEngine.Object.name, Component.transform, Transform.position / rotation / lossyScale, Vector3's operators,
# Mathf.Max, Time.deltaTime / timeAsDouble (2020.2+), Debug.Log): enough to compile the #if UNITY_5_3_OR_NEWER part
# without Unity, so that its syntax, its language version and its calls into the client are checked. It does not
# check Unity's behaviour (no engine runs here).
UNITY_DECLARATIONS = """
namespace UnityEngine
{
    public class Object { public string name { get; set; } }
    public class Component : Object { public Transform transform { get { return null; } } }
    public class Behaviour : Component { }
    public class MonoBehaviour : Behaviour { }
    public class Transform : Component
    {
        public Vector3 position { get; set; }
        public Quaternion rotation { get; set; }
        public Vector3 lossyScale { get { return new Vector3(); } }
    }
    public struct Vector3
    {
        public float x, y, z;
        public static Vector3 operator -(Vector3 a, Vector3 b) { return a; }
        public static Vector3 operator *(Vector3 a, float d) { return a; }
        public static Vector3 operator /(Vector3 a, float d) { return a; }
    }
    public struct Quaternion { public float x, y, z, w; }
    public static class Mathf { public static float Max(float a, float b) { return a > b ? a : b; } }
    public static class Time
    {
        public static float deltaTime { get { return 0f; } }
        public static double timeAsDouble { get { return 0.0; } }
    }
    public static class Debug { public static void Log(object message) { } }
}
"""


def test_the_unity_part_compiles_against_unitys_declarations(csharp_client, tmp_path):
    compiler = shutil.which("mcs") or shutil.which("csc")
    unity = tmp_path / "UnityEngine.cs"
    unity.write_text(UNITY_DECLARATIONS)
    r = subprocess.run([compiler, "-target:library", "-define:UNITY_5_3_OR_NEWER", "-langversion:7.2", "-warn:4",
                        "-warnaserror+", f"-out:{tmp_path / 'Bridge.dll'}", str(SOURCE), str(unity)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
