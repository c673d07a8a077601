"""Issue 26, the view in the first hour: the address printed for a lab network, and the layout and
charts that a newcomer sees (the browser-free parts; tests/test_view_browser.py renders the page)."""

from __future__ import annotations

import socket
from urllib.parse import urlsplit

import pytest


@pytest.mark.parametrize("host", ["0.0.0.0"])
def test_a_wildcard_bind_prints_an_address_another_machine_can_open(host):
    from origami_haptics.view.proxy import AuthProxy, new_token

    proxy = AuthProxy(9, new_token(), host=host, port=0)
    try:
        u = urlsplit(proxy.url)
        assert u.hostname not in ("0.0.0.0", "::", "") and u.port == proxy.port
        # the printed address is this machine's: the proxy, listening on every interface, answers there
        with socket.create_connection((u.hostname, u.port), timeout=5):
            pass
    finally:
        proxy.close()


def test_a_named_bind_is_printed_as_given():
    from origami_haptics.view.proxy import reachable_host

    assert reachable_host("127.0.0.1") == "127.0.0.1" and reachable_host("10.1.2.3") == "10.1.2.3"


def test_the_sim_pacer_never_lets_simulated_time_run_ahead_of_the_wall_clock():
    from origami_haptics.cli.view import SimPacer

    wall = {"t": 100.0}
    slept = []

    def sleep(d):
        slept.append(d)
        wall["t"] += d

    pace = SimPacer(clock=lambda: wall["t"], sleep=sleep, slack=2e-3)
    T = 1 / 1900
    for k in range(1900 * 3):  # 3 s of ticks that compute in no time: the pacer must supply the 3 s
        pace(k * T)
        assert k * T - (wall["t"] - 100.0) <= 2e-3 + 1e-12
    assert wall["t"] - 100.0 == pytest.approx(3.0 - T, abs=3e-3) and len(slept) < 1900 * 3 / 2
    # behind the wall clock (a slow tick) it does not sleep at all
    n = len(slept)
    wall["t"] += 1.0
    pace(3.0)
    assert len(slept) == n


def test_ohd_run_clock_sim_view_holds_simulated_time_to_the_wall_clock(capsys, tmp_path, monkeypatch):
    from origami_haptics.cli import view as cli_view
    from origami_haptics.cli.main import main

    seen = []

    class Recording(cli_view.SimPacer):
        def __call__(self, t):
            seen.append(t)
            super().__call__(t)

    monkeypatch.setattr(cli_view, "SimPacer", Recording)
    assert main(["run", "--backend", "sim", "--clock", "sim", "--duration", "0.3", "--view", "--port", "0", "--yes",
                 "--out", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    assert "simulated time is held to the wall clock" in out
    assert len(seen) >= 0.29 * 1900 and seen == sorted(seen) and seen[-1] >= 0.29  # every tick went through it
