"""Issue 23's bad inputs over a live socket, with a plain `websockets` client (as an outside developer writes one):
a 5,000-digit ping id gets an error reply (not close 1011), the client limit has one answer (close 1013), a failed
handshake is one counted log line (no traceback), a scene is acknowledged with its seq, a second hello is ignored,
the token comes from a file or the environment, and selftest skips (does not pass) what it cannot check."""

from __future__ import annotations

import json
import socket

import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from origami_haptics.bridge.simulated import serve_simulated
from tests.waiting import wait_for

WAIT = 30.0  # seconds: a loaded machine is slow, not wrong


@pytest.fixture(scope="module")
def server(model):
    srv = serve_simulated(model, port=0)
    yield srv
    srv.stop()


def _hello(ws, **kw):
    ws.send(json.dumps({"type": "hello", "version": 1, **kw}))
    return json.loads(ws.recv(timeout=WAIT))


def _next(ws, kind):
    while True:
        m = json.loads(ws.recv(timeout=WAIT))
        if m["type"] == kind:
            return m


def test_a_ping_with_a_5000_digit_id_gets_an_error_reply_and_the_connection_lives(server):
    with connect(server.address) as ws:
        assert _hello(ws)["type"] == "welcome"
        ws.send('{"type": "ping", "id": ' + "7" * 5000 + "}")
        e = _next(ws, "error")
        assert e["code"] == "bad_value" and len(e["message"]) < 300
        ws.send(json.dumps({"type": "ping", "id": 5}))
        assert _next(ws, "pong")["id"] == 5


def test_the_client_limit_has_one_answer_a_close_1013(server):
    conns = [connect(server.address) for _ in range(4)]
    try:
        for c in conns:
            c.send(json.dumps({"type": "heartbeat"}))  # open: each holds a slot
        extra = connect(server.address)
        with pytest.raises(ConnectionClosed) as e:
            extra.recv(timeout=WAIT)  # nothing but the close: no error message comes first
        assert e.value.rcvd is not None and e.value.rcvd.code == 1013 and "too many clients" in e.value.rcvd.reason
    finally:
        for c in conns:
            c.close()


def test_failed_handshakes_and_refused_messages_are_counted_one_line_log_entries(model, capfd):
    srv = serve_simulated(model, port=0)  # started here: its network process inherits the captured stderr
    try:
        host, port = srv.address.removeprefix("ws://").rsplit(":", 1)
        for _ in range(2):
            with socket.create_connection((host, int(port)), timeout=WAIT) as s:
                s.sendall(b"GET / HTTP/1.1\r\nHost: x\r\n\r\n")  # a plain HTTP request: no WebSocket upgrade
                s.recv(4096)
        with connect(srv.address) as ws:
            _hello(ws)
            ws.send('{"type": "ping", "id": ' + "7" * 5000 + "}")
            ws.send("not json")
            ws.send(json.dumps({"type": "scene", "objects": [{"id": "b", "type": "box", "motion": "dynamic",
                                                              "mass": 0.001, "centre": [0, 0, 0.01],
                                                              "half_extents": [0.01, 0.01, 0.01]}]}))
            for _ in range(3):
                _next(ws, "error")
        got = []
        wait_for(lambda: got.append(capfd.readouterr().err) or "".join(got).count("ohd bridge:") >= 5,
                 "five log lines")
    finally:
        srv.stop()
    err = "".join(got) + capfd.readouterr().err
    lines = [ln for ln in err.splitlines() if "handshake failed" in ln]
    assert len(lines) == 2 and "(1 so far)" in lines[0] and "(2 so far)" in lines[1], err
    refused = [ln for ln in err.splitlines() if "refused" in ln]
    assert len(refused) == 3, err
    assert "refused bad_value (1 so far" in refused[0] and "refused malformed (1 so far" in refused[1]
    assert "refused bad_value (2 so far" in refused[2] and "mass" in refused[2]
    assert {"bad_value", "malformed"} <= {w for ln in refused for w in ln.split()}
    assert "Traceback" not in err


def test_a_scene_is_acknowledged_over_the_wire_and_a_second_hello_is_ignored(server):
    with connect(server.address) as ws:
        w = _hello(ws)
        assert w["controls"]
        ws.send(json.dumps({"type": "hello", "version": 1, "heartbeat": 2.0}))  # ignored: no error, no new session
        ws.send(json.dumps({"type": "scene", "seq": 42, "objects": [{"id": "ground", "type": "plane"}]}))
        ack = _next(ws, "scene_ack")
        assert ack["seq"] == 42 and ack["fade_in"] > 0 and ack["full_at"] == pytest.approx(ack["t"] + ack["fade_in"])
        s = _next(ws, "state")
        assert s["session"] == ack["session"] and s["errors"] == {}
        assert isinstance(s["stream_rate"], int) and 1 <= s["stream_rate"] <= w["rate"] + 1


def test_the_token_comes_from_a_file_or_the_environment(tmp_path, monkeypatch):
    from origami_haptics.cli.bridge import bridge_token
    from origami_haptics.errors import OrigamiHapticsError

    f = tmp_path / "token"
    f.write_text("s3cret-token-of-20-chars\n", encoding="utf-8")
    monkeypatch.setenv("OHD_BRIDGE_TOKEN", "from-the-environment-0123")
    assert bridge_token(None, str(f)) == "s3cret-token-of-20-chars"
    assert bridge_token(None, None) == "from-the-environment-0123"
    with pytest.raises(OrigamiHapticsError, match="token-file"):
        bridge_token(None, str(tmp_path / "missing"))


def test_selftest_refuses_an_http_address_cleanly_and_skips_what_a_watcher_cannot_check(server, capsys):
    from origami_haptics.bridge.selftest import selftest
    from origami_haptics.cli.main import main

    res = selftest("http://127.0.0.1:1")
    assert not res.passed and res.checks[0].name == "address" and "ws://" in res.checks[0].detail
    assert main(["bridge", "selftest", "http://127.0.0.1:1"]) == 1
    assert "Traceback" not in capsys.readouterr().err
    with connect(server.address) as owner:
        assert _hello(owner)["controls"]
        res = selftest(server.address, timeout=WAIT)
        owner.send(json.dumps({"type": "heartbeat"}))
    skipped = [c for c in res.checks if c.skipped]
    assert skipped and all(not c.passed for c in skipped)
    assert not any("fade" in c.name and c.passed for c in res.checks)  # no false "fade 0 ms" pass


def test_the_welcome_says_the_state_rate_granted(server):
    from origami_haptics.bridge.netproc import MAX_STATE_RATE

    with connect(server.address) as ws:
        w = _hello(ws, rate=1000)
        assert w["rate"] == MAX_STATE_RATE < 1000 and w["rate_asked"] == 1000
    with connect(server.address) as ws:
        w = _hello(ws, rate=60)
        assert w["rate"] == w["rate_asked"] == 60


def test_the_python_client_waits_for_its_scene_to_be_live(server):
    from origami_haptics.bridge.client import Client

    with Client(server.address, timeout=WAIT) as app:
        seq = app.send_scene([{"id": "ground", "type": "plane"}])
        ack = app.wait_scene(seq)
        assert ack["seq"] == seq and ack["fade_in"] > 0
