"""A scripted drag of the finger handle through viser's client protocol (what the browser sends), into the
surface demo's block, through the haptic pipeline on the simulated device: the pipeline's records show the contact
force of the penetration, and the arrow the page receives matches it."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

viser = pytest.importorskip("viser", reason="viser (a dependency of the view) is not installed")
sim = pytest.importorskip("origami_haptics.sim")
if not hasattr(sim, "simulated_pipeline"):
    pytest.skip("origami_haptics.sim.simulated_pipeline (the pipeline branch) is not merged yet", allow_module_level=True)

import msgspec.msgpack  # noqa: E402 - viser's own dependencies
import zstandard  # noqa: E402
from websockets.sync.client import connect  # noqa: E402


class ProtocolClient:
    """A minimal viser client: decodes the server's frames (zstd msgpack + aligned binary buffers) and sends
    client messages as the browser does."""

    def __init__(self, port: int, host: str = "127.0.0.1", headers: dict | None = None) -> None:
        self.ws = connect(f"ws://{host}:{port}", subprotocols=[f"viser-v{viser.__version__}"], max_size=2**26,
                          open_timeout=10, additional_headers=headers)
        self.names: set[str] = set()
        self.props: dict[str, dict] = {}
        self._lock = threading.Lock()
        self._run = True
        self._thread = threading.Thread(target=self._recv, daemon=True)
        self._thread.start()
        cam = viser._messages.ViewerCameraMessage((1.0, 0.0, 0.0, 0.0), (0.1, -0.1, 0.1), 1.0, 0.001, 10.0, 600, 800,
                                                  (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
        self.send(cam)

    def send(self, msg: object) -> None:
        self.ws.send(msgspec.msgpack.encode(msg.as_serializable_dict()))

    def _recv(self) -> None:
        dz = zstandard.ZstdDecompressor()
        while self._run:
            try:
                raw = self.ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except Exception:  # noqa: BLE001 - closed
                return
            n_inner, n_comp = int.from_bytes(raw[0:8], "little"), int.from_bytes(raw[8:16], "little")
            d = msgspec.msgpack.decode(dz.decompress(raw[16:16 + n_comp], max_output_size=n_inner))
            bufs, off = [], 16 + n_comp
            for n in d["binaryBufferLengths"]:
                off += (8 - off % 8) % 8
                bufs.append(raw[off:off + n])
                off += n

            def fix(v: object) -> object:
                if isinstance(v, dict) and "__binary_index" in v:
                    return np.frombuffer(bufs[v["__binary_index"]], dtype=np.dtype(v["dtype"]))
                if isinstance(v, dict):
                    return {k: fix(x) for k, x in v.items()}
                return v

            with self._lock:
                for m in d["messages"]:
                    name = m.get("name")
                    if not isinstance(name, str):
                        continue
                    self.names.add(name)
                    p = self.props.setdefault(name, {})
                    if isinstance(m.get("props"), dict):
                        p.update(fix(m["props"]))
                    if isinstance(m.get("updates"), dict):
                        p.update(fix(m["updates"]))

    def prop(self, name: str, key: str) -> object:
        with self._lock:
            return self.props.get(name, {}).get(key)

    def drag(self, position: object, wxyz: object = (1.0, 0.0, 0.0, 0.0)) -> None:
        self.send(viser._messages.TransformControlsUpdateMessage("/handle", tuple(map(float, wxyz)),
                                                                 tuple(map(float, position)), ""))

    def close(self) -> None:
        self._run = False
        self.ws.close()
        self._thread.join(2)


@pytest.fixture(scope="module")
def live():  # noqa: ANN201 - (session, view, client)
    import origami_haptics as oh
    from origami_haptics.view.process import ViewProcess
    from origami_haptics.view.session import InteractiveSession, surface_spec, surface_world

    model = oh.default_model()
    world = surface_world()
    spec = surface_spec(world)
    pipe = sim.simulated_pipeline(model, world)
    session = InteractiveSession(pipe, spec, None, rate=pipe.rate)
    pipe.step(session.fingers)  # compile before the clock starts
    view = ViewProcess(spec, port=0)
    session.view = view
    th = threading.Thread(target=session.run, kwargs={"duration": 60.0}, daemon=True)
    th.start()
    client = ProtocolClient(view.port)
    yield session, view, client
    client.close()
    session.stop()
    th.join(5)
    view.close()


def _wait(cond, timeout: float = 10.0) -> bool:  # noqa: ANN001
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.05)
    return False


def test_page_receives_the_scene_graph(live) -> None:  # noqa: ANN001
    _, _, client = live
    expected = {"/objects/0_block", "/finger/0", "/proxy/0", "/wrench/desired", "/wrench/achieved", "/device/tactor",
                "/device/target", "/handle"}
    assert _wait(lambda: expected <= client.names), expected - client.names


def test_drag_into_the_surface_renders_the_contact_force_and_the_arrow_matches(live) -> None:  # noqa: ANN001
    session, view, client = live
    depth, k = 0.003, 500.0  # the block: 500 N/m (docs/device-facts.md §6); the fingertip sphere r = 8 mm
    r = session.spec.finger_radius
    for z in np.linspace(0.014, r - depth, 12):  # down onto the top face (z = 0), 50 ms apart like a mouse drag
        client.drag((0.0, 0.0, z))
        time.sleep(0.05)
    assert _wait(lambda: abs(session.records[-1].finger[0, 2] - (r - depth)) < 1e-9, 20), "the target never arrived"
    # the plant settles in simulated time, which lags wall time on a loaded machine: wait on the state, not a clock
    _wait(lambda: session.records[-1].wrench_achieved[2] > 0.3 * k * depth, 20)
    rec = session.records[-1]
    assert rec.fault is None, rec.fault
    # independent: a frictionless press straight down into a 500 N/m half space by 3 mm pushes the finger up with
    # k·depth, and the god-object proxy stays on the surface
    assert rec.contact[0] != 0
    np.testing.assert_allclose(rec.wrench_desired, [0.0, 0.0, k * depth, 0.0], atol=1e-6)
    np.testing.assert_allclose(rec.proxy[0], [0.0, 0.0, r], atol=1e-6)
    assert rec.wrench_achieved[2] > 0.3 * k * depth  # the simulated tactor pushes back through the pad

    def arrow_ok() -> bool:
        pts = client.prop("/wrench/desired", "points")
        if pts is None or len(pts) != 6:
            return False
        v = (pts[3:6] - pts[0:3]) / session.spec.force_scale
        return bool(np.allclose(v, rec.wrench_desired[:3], atol=0.01))

    assert _wait(arrow_ok, 20), f"arrow shown {client.prop('/wrench/desired', 'points')} vs force {rec.wrench_desired}"
    label = client.prop("/wrench/label", "text")
    assert f"{k * depth:+.2f}" in label


def test_twist_past_the_torsional_bound_shows_torsional_slip_on_the_page(live) -> None:  # noqa: ANN001
    from origami_haptics.view.server import state_colour

    session, view, client = live
    r = session.spec.finger_radius
    # pressed 1 mm (0.5 N): the torsional bound (2/3) μ a F_n is then about 3.1 mN·m, which the device can render
    # (pressed deeper, the torque past the bound asks for more twist than the tactor's range)
    z = r - 0.001
    for z_k in np.linspace(0.014, z, 12):
        client.drag((0.0, 0.0, z_k))
        time.sleep(0.05)
    assert _wait(lambda: session.records[-1].contact[0] != 0, 20)

    def twist(deg: float) -> None:
        a = np.radians(deg)
        client.drag((0.0, 0.0, z), (np.cos(a / 2), 0.0, 0.0, np.sin(a / 2)))

    twist(5.0)  # a small twist: the torsional proxy holds (torque k a²/2 θ, well below (2/3) μ a F_n)
    assert _wait(lambda: abs(session.records[-1].wrench_desired[3]) > 0 and not session.records[-1].torsion_slip[0], 20)
    assert _wait(lambda: client.prop("/contact/0", "text") == "stick", 20), client.prop("/contact/0", "text")
    # the 5° torque once settled (read while the twist still ramps in, it is low and the bound below too tight: a
    # busy machine failed it at 6.1 ×): two readings 0.1 s apart within 2 %
    def settled() -> bool:
        a = abs(session.records[-1].wrench_desired[3])
        time.sleep(0.1)
        b = abs(session.records[-1].wrench_desired[3])
        return a > 0 and abs(a - b) <= 0.02 * b

    assert _wait(settled, 20)
    small = abs(session.records[-1].wrench_desired[3])
    # torsional slip lasts while the twist goes on past the bound (the proxy sticks again where it stopped): keep
    # twisting back and forth between ±40°, 2° per mouse event, while the page is watched
    stop = threading.Event()

    def sweep() -> None:
        path = np.concatenate([np.arange(5.0, 40.0, 2.0), np.arange(40.0, -40.0, -2.0), np.arange(-40.0, 5.0, 2.0)])
        while not stop.is_set():
            for deg in path:
                if stop.is_set():
                    return
                twist(float(deg))
                time.sleep(0.02)

    def shown() -> tuple:
        with client._lock:  # label and marker of the same frame  # noqa: SLF001
            return (client.props.get("/contact/0", {}).get("text"),
                    tuple(client.props.get("/state/0", {}).get("color", ())))

    th = threading.Thread(target=sweep, daemon=True)
    th.start()
    try:
        got = [None]

        def page_shows_torsional_slip() -> bool:
            got[0] = shown()
            return "torsion slip" in (got[0][0] or "")

        on_page = _wait(page_shows_torsional_slip, 30)
    finally:
        stop.set()
        th.join(5)
    recs = list(session.records)[-20000:]
    assert any(bool(r.torsion_slip[0]) for r in recs), "the pipeline never reported torsional slip"
    assert recs[-1].fault is None, recs[-1].fault
    # slipping caps the torque: 40° would pull 8 times the 5° torque through an unbroken torsional spring, while the
    # friction bound at this press, (2/3) μ a F_n ≈ 3.1 mN·m, is about 6.1 times it (a loaded CI machine, its press
    # a little deeper, read 6.1×: the cap holds, so the line between the two is drawn at 7×)
    assert max(abs(r.wrench_desired[3]) for r in recs) < 7 * small
    # the page shows it: the label says so and the marker takes torsional slip's own colour, not a shear state's
    assert on_page, (f"the page showed {got[0]}; the loop at t {recs[-1].t:.2f} s, fault {recs[-1].fault}, "
                     f"{sum(bool(r.torsion_slip[0]) for r in recs)} of {len(recs)} records slipping")
    label, colour = got[0]
    shear = next(c for c in (1, 2) if label.startswith(("stick", "slip")[c - 1]))
    assert colour == state_colour(shear, True)
    assert colour not in {state_colour(c, False) for c in (0, 1, 2)}


def test_bad_input_from_the_page_is_clipped_and_counted_never_passed_on(live) -> None:  # noqa: ANN001
    session, view, client = live
    before = dict(view.inputs.counters)
    client.drag((float("nan"), 0.0, 0.01))
    time.sleep(0.05)
    client.drag((0.0, 0.0, 5.0))  # 5 m above: clipped to the box and to one step
    for _ in range(300):  # a flood
        client.drag((0.0, 0.0, 0.02))
    assert _wait(lambda: view.inputs.counters["flooded"] - before.get("flooded", 0) > 100)
    c = view.inputs.counters
    assert c["nonfinite"] - before.get("nonfinite", 0) == 1
    assert c["clipped"] - before.get("clipped", 0) >= 1
    fingers = np.array([rec.finger[0] for rec in list(session.records)[-2000:]])
    assert np.all(np.isfinite(fingers))
    assert np.all(fingers[:, 2] <= session.spec.upper[2] + 1e-12)


# ------------------------------------------------------------------------------------------------------ token proxy
def test_the_token_proxy_refuses_requests_without_the_token_and_forwards_the_page_and_socket_with_it() -> None:
    import urllib.error
    import urllib.request

    from websockets.exceptions import InvalidStatus

    from origami_haptics.view.proxy import COOKIE, new_token, serve_view
    from origami_haptics.view.session import surface_spec

    token = new_token()
    # 127.0.0.2 is loopback too (Linux routes 127/8 to lo) but not 127.0.0.1: the path a lab address takes
    server, proxy, url, port = serve_view(surface_spec(), host="127.0.0.2", port=0, token=token)
    base = f"http://127.0.0.2:{port}/"
    try:
        assert server.server._websock_server._host == "127.0.0.1" and server.port != port  # noqa: SLF001
        for bad in (base, base + "?token=" + token[:-1], base + "?token=" + token + "x"):
            with pytest.raises(urllib.error.HTTPError) as e:
                urllib.request.urlopen(bad, timeout=10)
            assert e.value.code == 401
        req = urllib.request.Request(base, headers={"Cookie": f"{COOKIE}=wrong-token-of-twenty"})
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(req, timeout=10)
        assert e.value.code == 401
        assert url == base + "?token=" + token
        page = urllib.request.urlopen(url, timeout=10)
        body = page.read()
        assert b"<html" in body.lower() and len(body) > 100_000  # viser's client, through the proxy
        cookie = page.headers["Set-Cookie"]
        assert cookie.startswith(f"{COOKIE}={token};") and "HttpOnly" in cookie and "SameSite=Strict" in cookie
        # an asset with the cookie alone (as the page's own requests carry it)
        assert urllib.request.urlopen(urllib.request.Request(base, headers={"Cookie": f"{COOKIE}={token}"}),
                                      timeout=10).status == 200
        # the WebSocket: refused without the token or from another site's page, working with the cookie
        for headers, code in (({}, 401), ({"Cookie": f"{COOKIE}={token}", "Origin": "http://evil.example"}, 403)):
            with pytest.raises(InvalidStatus) as e:
                ProtocolClient(port, "127.0.0.2", headers)
            assert e.value.response.status_code == code
        refused = proxy.refused
        assert refused == 6
        client = ProtocolClient(port, "127.0.0.2", {"Cookie": f"{COOKIE}={token}", "Origin": f"http://127.0.0.2:{port}"})
        try:
            assert _wait(lambda: {"/finger/0", "/handle", "/contact/0"} <= client.names, 20)
            client.drag((0.0, 0.0, 0.01))  # and the page's input reaches the view through it
            assert _wait(lambda: server.guard.counters["accepted"] >= 1, 20)
        finally:
            client.close()
        assert proxy.refused == refused and proxy.sockets == 1
    finally:
        proxy.close()
        server.close()
