"""Lab Streaming Layer outlets (optional extra ``[lab]``: pylsl with its liblsl), so that a study records finger
poses, wrenches, the device pose and events in sync with EEG or motion capture (LabRecorder and the like).

Streams (type, channels; SI units, as their channel labels say):

* ``ohd_fingers`` (``MoCap``): x, y, z [m], qw, qx, qy, qz per finger, world frame (NaN: not seen);
* ``ohd_wrench`` (``Force``): commanded Fx, Fy, Fz [N], Mz [N·m], then the achieved estimate, device frame;
* ``ohd_device`` (``Position``): the tactor pose x, y, z [m], θ [rad] and the four motor currents [A];
* ``ohd_events`` (``Markers``, irregular): device state changes ("running", "fading", "idle", "fault: …").

Samples are stamped with LSL's clock at the moment they are pushed (from a thread of the loop's process, at ``lsl_rate``),
not with the haptic tick's time; the tick number is not carried.
"""

from __future__ import annotations

import math

import numpy as np
from origami_haptics.errors import InputError

__all__ = ["LabStreams"]


class LabStreams:
    """The four outlets (see the module docstring).

    Parameters
    ----------
    n_fingers : int
    rate : float
        Nominal sampling rate announced for the regular streams [Hz].
    source_id : str
        LSL source id (lets a recorder pick the streams up again after a restart).
    """

    def __init__(self, n_fingers: int = 1, rate: float = 250.0, source_id: str = "origami-haptics-bridge") -> None:
        import pylsl

        if isinstance(n_fingers, bool) or not isinstance(n_fingers, int) or not 1 <= n_fingers <= 8:
            raise InputError(f"n_fingers must be an integer in [1, 8], got {n_fingers!r}")
        if not (math.isfinite(rate) and rate > 0):
            raise InputError(f"LSL rate must be a finite number > 0 Hz, got {rate!r}")
        self._lsl = pylsl
        self.n_fingers = n_fingers

        def outlet(name: str, kind: str, labels: list, fmt: object, srate: float) -> object:
            info = pylsl.StreamInfo(name, kind, len(labels), srate, fmt, f"{source_id}-{name}")
            chans = info.desc().append_child("channels")
            for lab in labels:
                chans.append_child("channel").append_child_value("label", lab)
            return pylsl.StreamOutlet(info)

        f_labels = [f"finger{i}_{c}" for i in range(n_fingers) for c in ("x_m", "y_m", "z_m", "qw", "qx", "qy", "qz")]
        self.fingers = outlet("ohd_fingers", "MoCap", f_labels, pylsl.cf_float32, rate)
        self.wrench = outlet("ohd_wrench", "Force", ["Fx_N", "Fy_N", "Fz_N", "Mz_Nm", "Fx_achieved_N",
                                                      "Fy_achieved_N", "Fz_achieved_N", "Mz_achieved_Nm"],
                             pylsl.cf_float32, rate)
        self.device = outlet("ohd_device", "Position", ["x_m", "y_m", "z_m", "theta_rad", "i1_A", "i2_A", "i3_A",
                                                        "i4_A"], pylsl.cf_float32, rate)
        self.events = outlet("ohd_events", "Markers", ["event"], pylsl.cf_string, pylsl.IRREGULAR_RATE)
        self._last_state: str | None = None

    def push(self, snap: object) -> None:
        """Push one snapshot to the outlets (the events outlet only when the device's state changed).

        Parameters
        ----------
        snap : origami_haptics.bridge.core.Snapshot
        """
        now = self._lsl.local_clock()
        f = np.full((self.n_fingers, 7), np.nan)
        n = min(self.n_fingers, len(snap.fingers))
        f[:n] = snap.fingers[:n]
        self.fingers.push_sample(f.ravel().tolist(), now)
        rec = snap.record
        if rec is not None:
            stopped = snap.state in ("idle", "fault")
            w = np.zeros(4) if stopped else rec.wrench_command
            self.wrench.push_sample([*map(float, w), *map(float, rec.wrench_achieved)], now)
            self.device.push_sample([*map(float, rec.pose_measured), *map(float, rec.currents)], now)
        state = snap.state if rec is None or rec.fault is None else f"fault: {rec.fault}"
        if state != self._last_state:
            self.events.push_sample([state], now)
            self._last_state = state
