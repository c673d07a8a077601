"""``ohd bridge selftest ADDRESS``: a conformance test of a bridge server, run as any client would run it.

It walks through the protocol in the order a client uses it and reports each check: hello and welcome, the state
stream's rate, a scene, a finger touching it (when the server takes finger poses from the application: the
simulated device), a kinematic pose update that moves the contact, the heartbeat's fade, a round trip, and every
kind of bad input getting its error reply. The expected forces are computed here independently (Hooke's law on
the penetration), so a server that renders something else fails. It is also the reference sequence of messages
for someone writing a client (docs/bridge.md).

The timing checks (stream rate, fade time, round trip) are judged against the server's own announced figures with
a margin; on a heavily loaded machine they may fail for that reason, which the detail then says.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass

import numpy as np

from origami_haptics.bridge.client import BridgeClientError, Client
from origami_haptics.bridge.schema import SCHEMA_VERSION

__all__ = ["Check", "SelftestResult", "selftest"]


@dataclass(frozen=True)
class Check:
    """One conformance check.

    Attributes
    ----------
    name : str
    passed : bool
    detail : str
        What was seen (and, for forces, what Hooke's law gives).
    skipped : bool
        Not run, and why is in ``detail`` (``passed`` is then False).
    """

    name: str
    passed: bool
    detail: str
    skipped: bool = False  # not run (e.g. another application controls the device): neither passed nor failed


@dataclass(frozen=True)
class SelftestResult:
    """All checks against one server.

    Attributes
    ----------
    address : str
    checks : tuple of Check
    """

    address: str
    checks: tuple

    @property
    def passed(self) -> bool:
        """Whether every check that ran passed (and at least one ran)."""
        return any(c.passed for c in self.checks) and all(c.passed or c.skipped for c in self.checks)

    def to_dict(self) -> dict:
        """Plain data (for ``--json``).

        Returns
        -------
        dict
        """
        return {"address": self.address, "passed": self.passed,
                "checks": [{"name": c.name, "passed": c.passed, "skipped": c.skipped, "detail": c.detail}
                           for c in self.checks]}


_K = 500.0        # N/m, the test box's stiffness
_R = 0.008        # m, the fingertip radius of the pipeline's default rendering
_HB = 0.2         # s, the heartbeat this test asks for


def selftest(address: str, *, token: str | None = None, timeout: float = 10.0) -> SelftestResult:
    """Run the conformance checks against a bridge server.

    Parameters
    ----------
    address : str
        ``ws://host:port``.
    token : str, optional
        Shared token, if the server has one.
    timeout : float
        Seconds to wait for each answer.

    Returns
    -------
    SelftestResult
    """
    checks: list[Check] = []

    def check(name: str, ok: bool, detail: str) -> bool:
        checks.append(Check(name, bool(ok), detail))
        return bool(ok)

    if not isinstance(address, str) or not address.startswith(("ws://", "wss://")):
        check("address", False, f"a bridge address is ws://host:port (or wss://), got {address!r}")
        return SelftestResult(str(address), tuple(checks))
    try:
        app = Client(address, token=token, rate=90.0, heartbeat=_HB, name="ohd-selftest", timeout=timeout,
                     auto_heartbeat=False).connect()
    except Exception as exc:  # noqa: BLE001 - any failure to connect is this check's result, one line
        check("hello → welcome", False, f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
        return SelftestResult(address, tuple(checks))
    try:
        w = app.welcome
        check("hello → welcome", w.get("version") == SCHEMA_VERSION,
              f"version {w.get('version')}, controls {w.get('controls')}, loop {w.get('loop_rate')} Hz")
        if w.get("controls") is not True:
            # a watcher's commands are refused: the checks that need them are not run (never passed falsely)
            why = "skipped: another application controls the device (this connection only watches)"
            for name in ("state stream at the granted rate", "scene accepted", "force checks",
                         "round trip through the haptic loop", "bad input checks"):
                checks.append(Check(name, False, why, skipped=True))
            return SelftestResult(address, tuple(checks))
        n0, t0 = app.states, time.perf_counter()
        time.sleep(1.0)
        app.heartbeat()
        rate = (app.states - n0) / (time.perf_counter() - t0)
        granted = float(w.get("rate") or 90.0)
        check("state stream at the granted rate", rate >= 0.8 * granted,
              f"{rate:.0f} state messages/s (asked 90, granted {granted:g})")
        # a box 40 mm wide whose top is at z = 0.02 m; the finger 10 mm above it
        app.send_scene([{"id": "ground", "type": "plane", "point": [0, 0, -0.1]},
                        {"id": "box", "type": "box", "motion": "kinematic", "centre": [0.0, 0.0, 0.0],
                         "half_extents": [0.02, 0.02, 0.02], "stiffness": _K}])
        time.sleep(0.2)
        check("scene accepted", not app.errors, "no error reply" if not app.errors else str(app.errors[-1]))
        if w.get("finger_source") == "application":
            _force_checks(app, check, timeout)
        else:
            checks.append(Check("force checks", False, "skipped: the server reads its fingers from a tracker",
                                skipped=True))
        rtt = []
        for _ in range(50):
            rtt.append(app.ping())
        p50, p99 = np.percentile(rtt, 50) * 1e3, np.percentile(rtt, 99) * 1e3
        check("round trip through the haptic loop", p99 < 20.0, f"p50 {p50:.2f} ms, p99 {p99:.2f} ms")
        _bad_input_checks(app, check, timeout)
    except Exception as exc:  # noqa: BLE001 - the connection failing mid-test is a result, one line
        check("connection", False, f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
    finally:
        try:
            app.close()
        except Exception:  # noqa: BLE001, S110 - already gone
            pass
    _version_check(address, token, timeout, check)
    return SelftestResult(address, tuple(checks))


def _force_checks(app: Client, check, timeout: float) -> None:  # noqa: ANN001 - the check callback
    depth = 0.002
    z = 0.02 + _R - depth
    app.send_fingers([[0.0, 0.0, 0.02 + _R + 0.01, 1, 0, 0, 0]])  # start outside the box
    time.sleep(0.05)
    app.send_fingers([[0.0, 0.0, z, 1, 0, 0, 0]])
    want = _K * depth
    try:
        s = app.wait_state(lambda s: s.get("wrench_desired") and abs(s["wrench_desired"][2] - want) < 1e-3 * want,
                           timeout)
        check("finger in the scene: rendered normal force", True,
              f"Fz {s['wrench_desired'][2]:.4f} N (Hooke: {want:.4f} N)")
    except BridgeClientError:
        s = app.state()
        check("finger in the scene: rendered normal force", False,
              f"Fz {s.get('wrench_desired')} (Hooke: {want:.4f} N)")
    # the box moves up 1 mm (kinematic update): 1 mm deeper, 0.5 N more
    app.send_pose("box", [0.0, 0.0, 0.001, 1, 0, 0, 0])
    want2 = _K * (depth + 0.001)
    try:
        s = app.wait_state(lambda s: abs(s["wrench_desired"][2] - want2) < 1e-3 * want2, timeout)
        check("kinematic pose update moves the contact", True, f"Fz {s['wrench_desired'][2]:.4f} N (want {want2:.4f})")
    except BridgeClientError:
        check("kinematic pose update moves the contact", False, f"Fz {app.state().get('wrench_desired')}")
    # silence: the force must fade to zero within heartbeat + the server's fade bound
    t0 = time.perf_counter()
    fade = float(app.welcome.get("fade") or 0.5)
    try:
        app.wait_state(lambda s: s.get("wrench") is not None and s["wrench"][2] == 0.0, _HB + fade + 1.0)
        dt = time.perf_counter() - t0
        check("heartbeat lapse fades the force to zero", True, f"zero after {dt * 1e3:.0f} ms "
                                                                f"(heartbeat {_HB * 1e3:.0f} + fade {fade * 1e3:.0f} ms)")
    except BridgeClientError:
        check("heartbeat lapse fades the force to zero", False, f"still {app.state().get('wrench')}")
    app.heartbeat()


def _bad_input_checks(app: Client, check, timeout: float) -> None:  # noqa: ANN001
    lim = app.welcome.get("limits", {}).get("max_message_bytes", 1 << 20)
    cases = [("malformed", "this is not JSON"), ("truncated", '{"type": "pose", "objects": [{"id": "box"'),
             ("unknown_type", json.dumps({"type": "teleport"})),
             ("bad_value", json.dumps({"type": "wrench", "wrench": [0, 0, math.pi]})),
             ("oversized", json.dumps({"type": "heartbeat"}) + " " * int(lim))]
    for code, frame in cases:
        n = len(app.errors)
        try:
            app.send_raw(frame)
            e = app.wait_error(code, timeout, after=n)
            check(f"{code} message gets an error reply", e.get("count", 0) >= 1, e.get("message", ""))
        except BridgeClientError as exc:
            check(f"{code} message gets an error reply", False, str(exc))
        time.sleep(0.02)


def _version_check(address: str, token: str | None, timeout: float, check) -> None:  # noqa: ANN001
    try:
        Client(address, token=token, version=SCHEMA_VERSION + 1, timeout=timeout, auto_heartbeat=False).connect().close()
        check("unknown version is refused", False, "a hello with an unknown version was welcomed")
    except BridgeClientError as exc:
        check("unknown version is refused", "unknown_version" in str(exc) or "not spoken" in str(exc), str(exc))
