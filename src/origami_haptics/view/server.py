"""The 3-D view in the browser, built on viser (which serves its own prebuilt client from the wheel: no CDN, works
offline).

:class:`ViewServer` builds the scene graph once from a :class:`~origami_haptics.view.spec.SceneSpec` and redraws the
moving parts from each :class:`~origami_haptics.view.channel.ViewFrame`: dynamic bodies, the finger avatar and its
god-object proxy, the desired and achieved force and torque as scaled arrows with their values, the contact state,
the tactor in a small device view (measured pose solid, target ghosted), the loop statistics and strip charts of
desired and achieved wrench. With ``spec.interactive`` it adds the finger's transform handle, hotkeys and (pick) a
grip slider; what they send goes through a :class:`~origami_haptics.view.guard.HandleGuard` to ``on_target``.

Node names (the scene graph the tests check): ``/objects/<i>_<name>``, ``/bodies/<i>``, ``/finger/<i>``,
``/proxy/<i>``, ``/wrench/desired``, ``/wrench/achieved``, ``/wrench/torque_desired``, ``/wrench/torque_achieved``,
``/wrench/label``, ``/contact/<i>`` (label: ``free``, ``stick``, ``slip``, with `` · torsion slip`` when the
torsional proxy slips), ``/state/<i>`` (a marker coloured by :func:`state_colour`), ``/finger_wrench/<i>`` (the
force on each finger other than finger 0, world frame, e.g. the thumb in the pick demo; finger 0's is
``/wrench/desired``), ``/device/base``, ``/device/tactor``, ``/device/target``, ``/device/label``,
``/handle`` (interactive). With ``spec.forces`` false (a study's participant, view.panel) the ``/wrench/…``,
``/finger_wrench/…`` and ``/device/…`` nodes and the charts are not built: the participant sees the scene, not the
stimulus.
"""

from __future__ import annotations

import contextlib
import io
import math
import threading
import time
from collections import deque
from typing import Callable

import numpy as np

from origami_haptics.haptics.kinds import ShapeKind
from origami_haptics._util.rotations import quat_to_matrix
from origami_haptics.view.channel import ContactState, ViewFrame
from origami_haptics.view.guard import HandleGuard
from origami_haptics.view.spec import SceneSpec
from origami_haptics.errors import InputError

__all__ = ["ViewServer", "LOOPBACK", "LOOPBACK_NAMES", "state_colour", "state_text", "chart_range", "CHART_MIN_SPAN"]

LOOPBACK = "127.0.0.1"
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")
_DESIRED = (220, 60, 50)
_ACHIEVED = (40, 170, 80)
_CONTACT_COLOURS = {ContactState.FREE: (150, 150, 150), ContactState.STICK: (40, 170, 80),
                    ContactState.SLIP: (230, 140, 20)}
_TORSION_SLIP = (200, 40, 200)  # magenta: neither a shear state's colour nor an arrow's
_FINGER_FORCE = (235, 120, 110)
_HISTORY_S = 6.0
#: Order of the panel's items (see ViewServer._build_gui); charts by component Fx, Fy, Fz, Mz.
_ORDER = {"grip": 1.0, "status": 2.0, "charts": (5.0, 6.0, 3.0, 4.0), "counters": 7.0}


def _shear(code: object) -> ContactState:
    c = int(code)
    return ContactState(c) if c in (0, 1, 2) else ContactState.FREE


def state_text(contact: object, torsion_slip: bool) -> str:
    """What the contact label says: the shear state and whether the torsional proxy slips.

    Parameters
    ----------
    contact : int
        A :class:`~origami_haptics.view.channel.ContactState` value (anything else reads as free).
    torsion_slip : bool
        Whether the torsional proxy slips.

    Returns
    -------
    str
        ``free``, ``stick`` or ``slip``, followed by `` · torsion slip`` when it slips in torsion.
    """
    st = _shear(contact)
    return st.name.lower() + (" · torsion slip" if torsion_slip and st != ContactState.FREE else "")


def state_colour(contact: object, torsion_slip: bool) -> tuple[int, int, int]:
    """The colour of a finger's state marker: grey free, green stick, orange shear slip, magenta torsional slip
    (which wins: it is the state a twist past the torsional bound produces, whatever the shear does).

    Parameters
    ----------
    contact : int
        A :class:`~origami_haptics.view.channel.ContactState` value.
    torsion_slip : bool
        Whether the torsional proxy slips.

    Returns
    -------
    tuple of int
        RGB, 0-255.
    """
    st = _shear(contact)
    if torsion_slip and st != ContactState.FREE:
        return _TORSION_SLIP
    return _CONTACT_COLOURS[st]


def _twist(f: ViewFrame, i: int) -> bool:
    """Finger i's torsional slip (frames of replayed logs carry none)."""
    return bool(f.torsion_slip[i]) if i < f.torsion_slip.shape[0] else False



#: Smallest y span of each strip chart (Fx, Fy, Fz [N], Mz [N·mm]): flat data (no contact yet) would otherwise get
#: uPlot's default 0-100, and a span of a few 1e-9 ticks labelled "0" and "-0".
CHART_MIN_SPAN = (0.2, 0.2, 0.2, 2.0)


def chart_range(values: np.ndarray, min_span: float) -> tuple[float, float]:
    """A strip chart's y range: holds every finite value and zero, at least ``min_span`` wide, with ends on a
    1-2-5 step (so the ticks are round numbers, and never a negative zero).

    Parameters
    ----------
    values : numpy.ndarray
        The values shown (in the chart's unit); non-finite ones are ignored.
    min_span : float
        Smallest span (> 0), in the chart's unit.

    Returns
    -------
    (float, float)
        Low and high end.
    """
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    lo, hi = (min(0.0, float(v.min())), max(0.0, float(v.max()))) if v.size else (0.0, 0.0)
    if hi - lo < min_span:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid - 0.5 * min_span, mid + 0.5 * min_span) if lo < 0.0 < hi or lo == hi else \
            ((0.0, min_span) if lo >= 0.0 else (-min_span, 0.0))
    raw = (hi - lo) / 4.0
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1.0, 2.0, 5.0, 10.0) if m * mag >= raw * (1 - 1e-9))
    # ends on the step (a value on a step stays its own end); rounded off float noise; + 0.0 turns -0.0 into 0.0
    return (round(math.floor(lo / step + 1e-9) * step, 12) + 0.0, round(math.ceil(hi / step - 1e-9) * step, 12) + 0.0)


def _z_to(n: np.ndarray) -> np.ndarray:
    """A quaternion turning +z onto the unit vector n."""
    n = n / np.linalg.norm(n)
    c = float(n[2])
    if c < -0.999999:
        return np.array([0.0, 1.0, 0.0, 0.0])
    ax = np.cross([0.0, 0.0, 1.0], n)
    q = np.array([1.0 + c, *ax])
    return q / np.linalg.norm(q)


class ViewServer:
    """A viser server showing one haptic scene (see the module docstring).

    Parameters
    ----------
    spec : SceneSpec
    host : str — a loopback address to bind (127.0.0.1, localhost or ::1). viser has no authentication and
        its page (with ``spec.interactive``) moves the virtual finger, so it never binds anything else: a page on
        the network goes through :class:`~origami_haptics.view.proxy.AuthProxy` and its token.
    port : int — 0 picks a free port
    on_target : callable(pose (7,), grip [m], counters dict) or None — receives sanitised finger targets
    """

    def __init__(self, spec: SceneSpec, *, host: str = LOOPBACK, port: int = 0,
                 on_target: Callable[[np.ndarray, float, dict], None] | None = None) -> None:
        import viser

        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise InputError(f"port must be an int in [0, 65535], got {port!r}")
        if host not in LOOPBACK_NAMES:
            raise InputError(f"the view's server binds loopback only ({', '.join(LOOPBACK_NAMES)}), got {host!r}: "
                             "a page on the network needs a token (view.proxy.serve_view)")
        self.spec = spec
        self.host = host
        # viser prints its own address panel even with verbose=False: the caller prints the one to open (with the
        # proxy, viser's loopback address is not it)
        with contextlib.redirect_stdout(io.StringIO()):
            self.server = viser.ViserServer(host=host, port=port, label=spec.title, verbose=False)
        self.on_target = on_target
        self.guard = HandleGuard(spec.lower, spec.upper, axis=spec.twist_axis, start=spec.start,
                                 grip_range=tuple(spec.grip_range))
        self.guard.grip = float(spec.grip_start)
        self.nodes: dict[str, object] = {}
        self._hist: deque = deque(maxlen=int(_HISTORY_S * 60) + 1)
        self._last_chart = 0.0
        self._lock = threading.Lock()
        self.frames_shown = 0
        self._build()

    # ------------------------------------------------------------------------------------------------ set-up
    @property
    def port(self) -> int:
        """The bound port."""
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        """Address to open in a browser."""
        return f"http://[::1]:{self.port}" if self.host == "::1" else f"http://localhost:{self.port}"

    def _add(self, name: str, handle: object) -> None:
        self.nodes[name] = handle

    def _build(self) -> None:
        sc, sp = self.server.scene, self.spec
        sc.set_up_direction("+z")
        cam = self.server.initial_camera
        cam.near, cam.far = 0.001, 10.0
        cam.position = (0.07, -0.10, 0.075)
        cam.look_at = (0.0, 0.035, -0.005)
        for i, s in enumerate(sp.shapes):
            self._add(f"/objects/{i}_{s['name']}", self._shape(f"/objects/{i}_{s['name']}", s, (170, 180, 200)))
        for i, s in enumerate(sp.bodies):
            self._add(f"/bodies/{i}", self._shape(f"/bodies/{i}", s, (200, 150, 90)))
        r = sp.finger_radius
        for i in range(sp.n_fingers):
            self._add(f"/finger/{i}", sc.add_icosphere(f"/finger/{i}", radius=r, color=(235, 190, 160), opacity=0.55,
                                                       position=sp.start))
            self._add(f"/proxy/{i}", sc.add_icosphere(f"/proxy/{i}", radius=r, color=(70, 120, 230),
                                                      position=sp.start))
            self._add(f"/contact/{i}", sc.add_label(f"/contact/{i}", "free", position=sp.start + [0, 0, 1.6 * r]))
            self._add(f"/state/{i}", sc.add_icosphere(f"/state/{i}", radius=0.25 * r, color=_CONTACT_COLOURS[0],
                                                      position=sp.start + [0, 0, 1.3 * r]))
        if sp.forces:  # a study's participant feels the stimulus and must not see it: no arrows, device, charts
            self._build_forces()
            self._build_device()
        self._build_gui()
        if sp.interactive:
            self._build_controls()

    def _build_forces(self) -> None:
        """The wrench arrows of finger 0 (desired, achieved; force and torque), their values, the other fingers'."""
        sc, sp = self.server.scene, self.spec
        zero = np.zeros((1, 2, 3), dtype=np.float32)
        for i in range(1, sp.n_fingers):
            self._add(f"/finger_wrench/{i}", sc.add_arrows(f"/finger_wrench/{i}", zero, _FINGER_FORCE,
                                                           shaft_radius=0.0008, head_radius=0.0025, head_length=0.004))
        for name, col in (("desired", _DESIRED), ("achieved", _ACHIEVED)):
            for kind in ("", "torque_"):
                n = f"/wrench/{kind}{name}"
                self._add(n, sc.add_arrows(n, zero, col, shaft_radius=0.0012 if kind else 0.0008,
                                           head_radius=0.0025, head_length=0.004))
        self._add("/wrench/label", sc.add_label("/wrench/label", "", position=sp.start +
                                                [0.0, 0.0, -2.5 * sp.finger_radius]))

    def _shape(self, name: str, s: dict, colour: tuple) -> object:
        sc = self.server.scene
        if s["kind"] == ShapeKind.BOX.label:
            return sc.add_box(name, dimensions=tuple(2 * s["half"]), color=colour, position=s["centre"], wxyz=s["wxyz"])
        if s["kind"] == ShapeKind.SPHERE.label:
            return sc.add_icosphere(name, radius=s["radius"], color=colour, position=s["centre"])
        if s["kind"] == ShapeKind.PLANE.label:
            # a thin square slab whose top face is the plane (the renderer's half space has no edge)
            n = s["normal"] / np.linalg.norm(s["normal"])
            return sc.add_box(name, dimensions=(0.3, 0.3, 0.001), color=(205, 205, 210),
                              position=s["point"] - 0.0005 * n, wxyz=_z_to(n))
        return sc.add_mesh_simple(name, s["vertices"].astype(np.float32), s["faces"], color=colour)

    def _build_device(self) -> None:
        """The small device view: the actuator plane and the tactor (measured, and the target ghosted)."""
        sc, o = self.server.scene, self.spec.device_offset
        self._add("/device/base", sc.add_box("/device/base", dimensions=(0.05, 0.05, 0.003), color=(90, 90, 100),
                                             position=o))
        for name, col, op in (("tactor", (240, 200, 60), None), ("target", (220, 60, 50), 0.35)):
            # a flat disc with a notch bar so the twist θ is visible
            self._add(f"/device/{name}", sc.add_cylinder(f"/device/{name}", radius=0.007, height=0.003, color=col,
                                                         opacity=op, position=o + [0, 0, -0.02], wxyz=(1, 0, 0, 0)))
        self._add("/device/notch", sc.add_box("/device/notch", dimensions=(0.012, 0.0015, 0.0015), color=(40, 40, 40),
                                              position=o + [0.006, 0, -0.02]))
        self._add("/device/label", sc.add_label("/device/label", "device", position=o + [0.0, 0.0, 0.008]))

    def _build_gui(self) -> None:
        import viser.uplot as up

        gui = self.server.gui
        # the panel's order (a 1280×800 window shows its first ~580 px): the grip slider (pick), the loop's status,
        # then Fz and Mz, the wrench the device renders most, then Fx, Fy and the page-input counters
        self.status = gui.add_markdown("**loop**: waiting for frames", order=_ORDER["status"])
        self.counters_md = gui.add_markdown("", order=_ORDER["counters"])
        self.charts = []
        t, y = np.array([0.0, _HISTORY_S]), np.zeros(2)  # x spans the history's window before the first frame
        # y ticks at least 15 px apart (uPlot's 30 px left one label, "0", on these ~50 px high plots)
        axes = (up.Axis(), up.Axis(space=15.0))
        for k, lab in enumerate(("Fx [N]", "Fy [N]", "Fz [N]", "Mz [N·mm]") if self.spec.forces else ()):
            self.charts.append(gui.add_uplot(
                (t, y.copy(), y.copy()),
                (up.Series(label="t [s]"), up.Series(label="desired", stroke="#dc3c32", width=2),
                 up.Series(label="achieved", stroke="#28aa50", width=2)),
                scales=self._scales((0.0, 0.0), k, _HISTORY_S), axes=axes, title=lab, aspect=2.8, order=_ORDER["charts"][k],
                padding=(8, 24, 0, 0)))  # 8 px on top: the top tick's label is not cut in half

    @staticmethod
    def _scales(values: object, k: int, t_end: float) -> dict:
        """uPlot scales of chart ``k``: x the history's window (t_end − history, t_end) [s], given, not auto; y a fixed
        :func:`chart_range` (not uPlot's auto-range).

        x is given because viser's page keeps an auto x scale's bounds relative to the data's extent across updates,
        and a y-range change reset them: the x window then stuck about 1 s wide at the history's start (seen in
        headless Chromium: Mz drawn over 0.1–1.2 s while the data spanned 0.1–9.2 s). It moves with every update
        (a window fixed for good left uPlot's axes undrawn on a chart whose y range never changed after the page
        connected)."""
        lo, hi = chart_range(np.asarray(values, dtype=float), CHART_MIN_SPAN[k])
        return {"x": {"time": False, "auto": False, "range": (float(t_end) - _HISTORY_S, float(t_end))},
                "y": {"auto": False, "range": (lo, hi)}}

    def _build_controls(self) -> None:
        sc, gui, sp = self.server.scene, self.server.gui, self.spec
        h = sc.add_transform_controls("/handle", scale=0.03, position=sp.start, depth_test=False,
                                      disable_rotations=sp.grip)
        self._add("/handle", h)

        @h.on_update
        def _(_event: object) -> None:
            pose = self.guard.handle(h.position, h.wxyz, time.monotonic())
            self._publish(pose)

        step, turn = 0.001, math.radians(5)
        keys = {"W": ((0, step, 0), 0.0), "S": ((0, -step, 0), 0.0), "A": ((-step, 0, 0), 0.0),
                "D": ((step, 0, 0), 0.0), "R": ((0, 0, step), 0.0), "F": ((0, 0, -step), 0.0),
                "Q": ((0, 0, 0), turn), "E": ((0, 0, 0), -turn)}
        for key, (d, tw) in keys.items():
            cmd = gui.add_command(f"finger {key}", description=f"move {d} m, twist {math.degrees(tw):.0f}°",
                                  hotkey=key)  # type: ignore[arg-type]
            cmd.on_trigger(lambda _e, d=d, tw=tw: self._publish(self.guard.nudge(d, tw, time.monotonic()), True))
        if sp.grip:
            g = gui.add_slider("grip [mm]", min=sp.grip_range[0] * 1e3, max=sp.grip_range[1] * 1e3, step=0.5,
                               initial_value=self.guard.grip * 1e3, order=_ORDER["grip"])

            @g.on_update
            def _(_event: object) -> None:
                self.guard.set_grip(g.value * 1e-3)
                self._publish(self.guard.pose())

    def _publish(self, pose: np.ndarray | None, move_handle: bool = False) -> None:
        h = self.nodes.get("/handle")
        if pose is None:
            return
        if h is not None and move_handle:
            h.position, h.wxyz = pose[:3], pose[3:7]
        if self.on_target is not None:
            self.on_target(pose, self.guard.grip, dict(self.guard.counters))

    # ------------------------------------------------------------------------------------------------ frames
    def show(self, f: ViewFrame) -> None:
        """Redraw the moving parts from one frame (call at 30–60 Hz from the view's own thread).

        Parameters
        ----------
        f : ViewFrame
            The frame to draw (SI units).
        """
        sp, n = self.spec, self.nodes
        with self._lock, self.server.atomic():
            for b in range(min(len(sp.bodies), f.bodies.shape[0])):
                n[f"/bodies/{b}"].position, n[f"/bodies/{b}"].wxyz = f.bodies[b, :3], f.bodies[b, 3:7]
            for i in range(sp.n_fingers):
                seen = bool(np.all(np.isfinite(f.finger[i])))
                n[f"/finger/{i}"].visible = seen
                # a free finger's proxy sits on the finger: two equal spheres in one place z-fight (flicker), so the
                # proxy is drawn only where it stands apart (held on a surface the finger presses into)
                apart = seen and bool(np.all(np.isfinite(f.proxy[i]))) and \
                    float(np.linalg.norm(f.proxy[i] - f.finger[i])) > 0.02 * sp.finger_radius
                n[f"/proxy/{i}"].visible = apart
                if seen:
                    n[f"/finger/{i}"].position = f.finger[i]
                    n[f"/finger/{i}"].wxyz = f.finger_quat[i]
                    if apart:
                        n[f"/proxy/{i}"].position = f.proxy[i]
                    tw = _twist(f, i)
                    n[f"/contact/{i}"].text = state_text(f.contact[i], tw)
                    n[f"/contact/{i}"].position = f.finger[i] + [0, 0, 1.6 * sp.finger_radius]
                    n[f"/state/{i}"].color = state_colour(f.contact[i], tw)
                    n[f"/state/{i}"].position = f.finger[i] + [0, 0, 1.3 * sp.finger_radius]
                n[f"/state/{i}"].visible = seen
                if i > 0 and sp.forces:
                    self._show_finger_force(f, i, seen)
            if sp.forces:
                self._show_wrench(f)
                self._show_device(f)
            self._show_status(f)
            self.frames_shown += 1
        if not sp.forces:
            return
        self._hist.append((f.t, f.wrench_desired.copy(), f.wrench_achieved.copy()))
        now = time.monotonic()
        if now - self._last_chart > 0.1:  # the charts at 10 Hz: each redraw sends the whole window
            self._last_chart = now
            self._show_charts()

    def arrow_vectors(self, f: ViewFrame) -> dict[str, np.ndarray]:
        """World-frame vectors the arrows draw for frame ``f``: force [N] and torque [N·m] of finger 0, desired and
        achieved (the device-frame wrench rotated by the finger's orientation and the fingertip-to-device frame).

        Parameters
        ----------
        f : ViewFrame

        Returns
        -------
        dict of str to numpy.ndarray
            ``desired``, ``achieved``: force (3,) [N]; ``torque_desired``, ``torque_achieved``: torque (3,) [N·m].

        Notes
        -----
        A finger not seen this frame (a NaN row: a tracker recording ended, a lost marker) keeps the orientation it
        was last seen with, as the pipeline holds its last pose while the force fades; before it was ever seen, the
        identity.
        """
        q = f.finger_quat[0]
        if np.all(np.isfinite(q)):
            self._last_quat = np.array(q, dtype=float)
        else:
            q = getattr(self, "_last_quat", np.array([1.0, 0.0, 0.0, 0.0]))
        Rd = quat_to_matrix(q) @ self.spec.fingertip_from_device
        out = {}
        for name, w in (("desired", f.wrench_desired), ("achieved", f.wrench_achieved)):
            out[name] = Rd @ w[:3]
            out["torque_" + name] = Rd[:, 2] * w[3]
        return out

    def _show_wrench(self, f: ViewFrame) -> None:
        sp, n = self.spec, self.nodes
        base = f.proxy[0] if np.all(np.isfinite(f.proxy[0])) else f.finger[0]
        if not np.all(np.isfinite(base)):
            return
        vec = self.arrow_vectors(f)
        for name, v in vec.items():
            scale = sp.torque_scale if name.startswith("torque") else sp.force_scale
            n["/wrench/" + name].points = self._arrow(base, v, scale)
        wd, wa = f.wrench_desired, f.wrench_achieved
        n["/wrench/label"].text = (f"F des ({wd[0]:+.2f}, {wd[1]:+.2f}, {wd[2]:+.2f}) N  Mz {wd[3] * 1e3:+.1f} N·mm\n"
                                   f"F ach ({wa[0]:+.2f}, {wa[1]:+.2f}, {wa[2]:+.2f}) N  Mz {wa[3] * 1e3:+.1f} N·mm")
        n["/wrench/label"].position = base + [0.0, 0.0, -2.5 * sp.finger_radius]

    def _show_finger_force(self, f: ViewFrame, i: int, seen: bool) -> None:
        """The force on finger ``i`` (> 0) from its world-frame wrench, drawn from its proxy like finger 0's."""
        sp, node = self.spec, self.nodes[f"/finger_wrench/{i}"]
        base = f.proxy[i] if np.all(np.isfinite(f.proxy[i])) else f.finger[i]
        v = f.finger_wrench[i, :3] if i < f.finger_wrench.shape[0] else np.zeros(3)
        node.visible = seen and bool(np.all(np.isfinite(base)))
        if node.visible:
            node.points = self._arrow(base, v, sp.force_scale)

    def _arrow(self, base: np.ndarray, v: np.ndarray, scale: float) -> np.ndarray:
        """Arrow points (1, 2, 3) for vector ``v`` drawn ``scale`` long per unit, starting on the fingertip's
        surface (not inside the sphere) on the side it points to."""
        nv = float(np.linalg.norm(v))
        start = base + (1.05 * self.spec.finger_radius / nv) * v if nv > 0 else base
        return np.array([[start, start + scale * v]], dtype=np.float32)

    def _show_device(self, f: ViewFrame) -> None:
        n, o = self.nodes, self.spec.device_offset
        for name, p in (("tactor", f.pose_measured), ("target", f.pose_target)):
            if np.all(np.isfinite(p)):
                n[f"/device/{name}"].position = o + p[:3]
                n[f"/device/{name}"].wxyz = (math.cos(p[3] / 2), 0.0, 0.0, math.sin(p[3] / 2))
        p = f.pose_measured
        if np.all(np.isfinite(p)):
            c, s = math.cos(p[3]), math.sin(p[3])
            n["/device/notch"].position = o + p[:3] + [0.006 * c, 0.006 * s, -0.002]
            n["/device/notch"].wxyz = (math.cos(p[3] / 2), 0.0, 0.0, math.sin(p[3] / 2))
            i = f.currents
            n["/device/label"].text = (f"tactor ({p[0] * 1e3:+.1f}, {p[1] * 1e3:+.1f}, {p[2] * 1e3:+.1f}) mm "
                                       f"θ {math.degrees(p[3]):+.1f}°\ncurrents " +
                                       ", ".join(f"{x * 1e3:+.0f}" for x in i) + " mA")

    def _show_status(self, f: ViewFrame) -> None:
        s = f.stats
        fault = f"**FAULT: {f.fault}** (currents zero)" if f.fault else "no fault"
        contact = ", ".join(state_text(c, _twist(f, i)) for i, c in enumerate(f.contact))
        self.status.content = (f"**t** {f.t:.2f} s · **contact** {contact} · {fault}  \n"
                               f"**loop** {s.rate:.0f} Hz · {s.ticks} ticks · {s.overruns} overruns · "
                               f"p99 jitter {s.jitter_p99 * 1e6:.0f} µs · work {s.compute_mean * 1e6:.0f} µs/tick")
        c = self.guard.counters
        self.counters_md.content = (f"view frames {f.seq} sent · {self.frames_shown + 1} shown  \n"
                                    f"page input: {c['accepted']} accepted · {c['nonfinite']} non-finite refused · "
                                    f"{c['clipped']} clipped · {c['flooded']} dropped (flood)")

    def _show_charts(self) -> None:
        if len(self._hist) < 2:
            return
        t = np.array([h[0] for h in self._hist])
        keep = t >= t[-1] - _HISTORY_S  # the x window (frames come slower than 60 Hz on a busy machine)
        t = t[keep]
        d = np.array([h[1] for h in self._hist])[keep]
        a = np.array([h[2] for h in self._hist])[keep]
        for k, ch in enumerate(self.charts):
            s = 1e3 if k == 3 else 1.0
            ch.scales = self._scales(np.concatenate([d[:, k], a[:, k]]) * s, k, t[-1])
            ch.data = (t, d[:, k] * s, a[:, k] * s)

    def close(self) -> None:
        """Stop the server."""
        with contextlib.redirect_stdout(io.StringIO()):  # viser says "Server stopped" on stdout: not a command's output
            self.server.stop()
