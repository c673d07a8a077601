"""A run log in the view with a time slider and a play button.

What is drawn depends on the log's columns (SI, as ``ohd run`` writes them): the tactor pose ``x_m, y_m, z_m,
theta_rad`` and the currents ``i1_A..i4_A`` (every run log has them); the finger ``finger_x_m..`` and proxy
``proxy_x_m..``, the wrenches ``Fx_des_N, Fy_des_N, Fz_des_N, Mz_des_Nm`` and ``Fx_ach_N..``, the contact state
``contact`` and the target ``x_target_m..`` when the log has them (missing ones are shown as zero / not seen, and
:func:`replay_columns` says which were found).
"""

from __future__ import annotations

import threading
import time

import numpy as np

from origami_haptics.control.loopstats import LoopStats
from origami_haptics.view.channel import ViewFrame
from origami_haptics.view.spec import SceneSpec
from origami_haptics.errors import InputError

__all__ = ["replay_columns", "frame_at", "ReplayView", "GROUPS"]

GROUPS = {
    "pose_measured": ("x_m", "y_m", "z_m", "theta_rad"),
    "pose_target": ("x_target_m", "y_target_m", "z_target_m", "theta_target_rad"),
    "currents": ("i1_A", "i2_A", "i3_A", "i4_A"),
    "finger": ("finger_x_m", "finger_y_m", "finger_z_m"),
    "proxy": ("proxy_x_m", "proxy_y_m", "proxy_z_m"),
    "wrench_desired": ("Fx_des_N", "Fy_des_N", "Fz_des_N", "Mz_des_Nm"),
    "wrench_achieved": ("Fx_ach_N", "Fy_ach_N", "Fz_ach_N", "Mz_ach_Nm"),
}


def replay_columns(columns: dict) -> dict[str, bool]:
    """Which groups of :data:`GROUPS` (and ``contact``) the log has in full.

    Parameters
    ----------
    columns : dict of str to numpy.ndarray
        A run log, column name → array (SI units).

    Returns
    -------
    dict of str to bool
        Group name → whether all its columns are present.
    """
    have = {g: all(c in columns for c in cs) for g, cs in GROUPS.items()}
    have["contact"] = "contact" in columns
    return have


def frame_at(columns: dict, k: int) -> ViewFrame:
    """The view frame of row ``k`` of a run log.

    Parameters
    ----------
    columns : dict of str to numpy.ndarray
        A run log, column name → array (SI units; ``t_s`` [s] required).
    k : int
        Row index.

    Returns
    -------
    ViewFrame
        Missing groups are NaN (poses, finger, proxy) or zero (wrenches, currents).
    """
    def group(g: str, fill: float) -> np.ndarray:
        cs = GROUPS[g]
        if all(c in columns for c in cs):
            return np.array([float(columns[c][k]) for c in cs])
        return np.full(len(cs), fill)

    finger = group("finger", np.nan).reshape(1, 3)
    proxy = group("proxy", np.nan).reshape(1, 3)
    contact = np.array([int(columns["contact"][k]) if "contact" in columns else 0])
    pm = group("pose_measured", np.nan)
    pt = group("pose_target", np.nan)
    return ViewFrame(float(columns["t_s"][k]), finger, np.array([[1.0, 0, 0, 0]]), proxy, contact,
                     group("wrench_desired", 0.0), group("wrench_desired", 0.0), group("wrench_achieved", 0.0),
                     pt, pm, group("currents", 0.0), np.zeros((0, 7)), None, LoopStats(), k)


class ReplayView:
    """Serve a run log: a slider over its time, play/pause; the view shows the row at the slider's time.

    Parameters
    ----------
    columns : dict — column name → 1-D array (``t_s`` required, increasing)
    spec : SceneSpec — the scene (an empty one when the run had no scene)
    host, port : bind address and port (loopback and a free port by default)
    token : str or None — the shared token (needed for a non-loopback host; see :mod:`origami_haptics.view.proxy`)
    """

    def __init__(self, columns: dict, spec: SceneSpec, *, host: str = "127.0.0.1", port: int = 0,
                 token: str | None = None) -> None:
        from origami_haptics.view.proxy import serve_view

        if "t_s" not in columns:
            raise InputError(f"a run log needs a t_s column; columns are {sorted(columns)}")
        t = np.asarray(columns["t_s"], dtype=float)
        if t.size == 0 or not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
            raise InputError("the log's t_s must be finite and non-decreasing, with at least one row")
        self.columns, self.t = columns, t
        self.view, self._proxy, self._url, _ = serve_view(spec, host=host, port=port, token=token)
        gui = self.view.server.gui
        self.slider = gui.add_slider("time [s]", min=float(t[0]), max=float(max(t[-1], t[0] + 1e-3)),
                                     step=float(max((t[-1] - t[0]) / 1000, 1e-4)), initial_value=float(t[0]))
        self.playing = gui.add_checkbox("play", initial_value=False)
        self.slider.on_update(lambda _e: self.show_time(self.slider.value))
        self._stop = threading.Event()
        self.show_time(float(t[0]))

    @property
    def url(self) -> str:
        """Address to open (with the token, if any)."""
        return self._url

    def show_time(self, when: float) -> ViewFrame:
        """Show the last row at or before ``when``.

        Parameters
        ----------
        when : float
            Log time [s].

        Returns
        -------
        ViewFrame
            The frame shown.
        """
        k = int(np.clip(np.searchsorted(self.t, when, side="right") - 1, 0, self.t.size - 1))
        f = frame_at(self.columns, k)
        self.view.show(f)
        return f

    def serve(self, duration: float | None = None, rate: float = 30.0) -> None:
        """Serve until Ctrl-C (or ``duration``); advances the slider in real time while "play" is ticked.

        Parameters
        ----------
        duration : float, optional
            How long to serve [s]; None: until stopped.
        rate : float
            Redraw rate [Hz].
        """
        end = np.inf if duration is None else time.monotonic() + duration
        last = time.monotonic()
        while not self._stop.is_set() and time.monotonic() < end:
            time.sleep(1.0 / rate)
            now = time.monotonic()
            if self.playing.value:
                nxt = self.slider.value + (now - last)
                self.slider.value = float(self.t[0]) if nxt > self.t[-1] else nxt
                self.show_time(self.slider.value)
            last = now

    def close(self) -> None:
        """Stop serving."""
        self._stop.set()
        if self._proxy is not None:
            self._proxy.close()
        self.view.close()
