"""Finger trackers: the trakSTAR through its C API, a replay of a recorded file, and the dropout policy.

A tracker gives :class:`TrackerSample` s: the tracker's own time stamp, a position [m] and a unit quaternion
(w, x, y, z) in the tracker's frame, and whether the sample is valid (with the reason when not).

:class:`FingerInput` is what the real-time loop uses, whatever the tracker. Its dropout policy (documented here,
tested in ``tests/test_drivers.py``):

* a sample that is invalid, or whose time stamp has not advanced (the tracker stopped answering), counts as
  missing; for up to ``hold`` seconds after the last valid sample that pose is held and the force goes on as rendered (short gaps
  of a few samples at the trakSTAR's 80-255 Hz are common and harmless);
* after ``hold`` the finger is *lost*: the rendered wrench is faded to zero over ``fade`` seconds (no step, so no
  jolt on the finger) and stays zero;
* when valid samples return, the wrench fades back in over ``fade`` seconds, so a finger that moved deep into an
  object while it was lost does not get the full penetration force at once.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from origami_haptics._util.rotations import quat_to_matrix
from origami_haptics._util.vendor import VendorLibraryError, load_vendor_library
from origami_haptics.errors import InputError, OrigamiHapticsError, TrackerError  # noqa: F401 - re-exported
from origami_haptics.haptics.recording import read_finger_samples

__all__ = ["TrackerSample", "Tracker", "TrackerError", "ReplayTracker", "TrakStarTracker", "FingerInput", "TrackedFinger",
           "read_finger_samples", "VendorLibraryError"]


@dataclass(frozen=True)
class TrackerSample:
    """One tracker reading.

    Attributes
    ----------
    t : float
        Time stamp [s] (the tracker's clock).
    position : numpy.ndarray, shape (3,)
        Position in the tracker's frame [m].
    quaternion : numpy.ndarray, shape (4,)
        Unit quaternion (w, x, y, z), dimensionless.
    valid : bool
        Whether the sample may be used.
    reason : str
        Why not, when invalid.
    quality : int
        The tracker's quality figure (trakSTAR; dimensionless, 0 when not given).
    """

    t: float
    position: np.ndarray
    quaternion: np.ndarray
    valid: bool
    reason: str = ""
    quality: int = 0


class Tracker(Protocol):
    """What the loop needs from a finger tracker.

    Parameters
    ----------
    *args, **kwargs
        A protocol is not instantiated; each tracker documents its own constructor.
    """

    def open(self) -> None:
        """Start the tracker."""
        ...

    def read(self, now: float) -> TrackerSample:
        """The latest sample.

        Parameters
        ----------
        now : float
            Loop time [s] (a live tracker may ignore it: it has its own clock).

        Returns
        -------
        TrackerSample
        """
        ...

    def close(self) -> None:
        """Stop the tracker."""
        ...


class ReplayTracker:
    """Replays a recorded fingertip file as if it were a live tracker.

    ``read(now)`` returns the latest recorded sample at or before ``now`` seconds after the recording's first
    stamp. Where the recording has a gap longer than ``max_gap`` the samples are reported invalid ("dropout"), as
    a live tracker would, so the loop's dropout policy is exercised by real files; after the last sample the
    tracker reports "end of recording".

    Parameters
    ----------
    path : str or pathlib.Path
        The recorded fingertip file (:func:`read_finger_samples`).
    max_gap : float
        Longest gap between samples still reported valid [s].
    """

    name = "replay"

    def __init__(self, path: str | Path, *, max_gap: float = 0.05) -> None:
        if not (math.isfinite(max_gap) and max_gap > 0):
            raise InputError(f"max_gap must be a finite number > 0 s, got {max_gap!r}")
        self.path = Path(path)
        self.max_gap = max_gap
        self.rows = read_finger_samples(self.path)
        self.t = self.rows[:, 0] - self.rows[0, 0]
        self._last = 0

    @property
    def duration(self) -> float:
        """Length of the recording [s]."""
        return float(self.t[-1])

    def open(self) -> None:
        """Rewind (nothing to open)."""
        self._last = 0

    def close(self) -> None:
        """Nothing to close."""
        pass

    def read(self, now: float) -> TrackerSample:
        """The latest recorded sample at or before ``now``.

        Parameters
        ----------
        now : float
            Time since the recording's first stamp [s].

        Returns
        -------
        TrackerSample
            Invalid ("dropout", "end of recording") where the recording has no sample within ``max_gap``.
        """
        k = int(np.searchsorted(self.t, now, side="right")) - 1
        k = max(k, 0)
        r = self.rows[k]
        if now > self.t[-1] + self.max_gap:
            return TrackerSample(float(self.t[-1]), r[1:4].copy(), r[4:8].copy(), False, "end of recording")
        nxt = self.t[k + 1] if k + 1 < len(self.t) else math.inf
        if now - self.t[k] > self.max_gap and nxt - self.t[k] > self.max_gap:
            return TrackerSample(float(self.t[k]), r[1:4].copy(), r[4:8].copy(), False,
                                 f"dropout: no sample for {now - self.t[k]:.3f} s")
        return TrackerSample(float(self.t[k]), r[1:4].copy(), r[4:8].copy(), True)


# --- trakSTAR (Ascension / NDI 3D Guidance, ATC3DG API) ---------------------------------------------------------

class _SystemConfiguration(ctypes.Structure):
    _fields_ = [("measurementRate", ctypes.c_double), ("powerLineFrequency", ctypes.c_double),
                ("maximumRange", ctypes.c_double), ("agcMode", ctypes.c_int), ("numberBoards", ctypes.c_int),
                ("numberSensors", ctypes.c_int), ("numberTransmitters", ctypes.c_int),
                ("transmitterIDRunning", ctypes.c_int), ("metric", ctypes.c_int)]


class _PositionQuaternionTimeQ(ctypes.Structure):
    """DOUBLE_POSITION_QUATERNION_TIME_Q_RECORD of ATC3DG.h."""

    _fields_ = [("x", ctypes.c_double), ("y", ctypes.c_double), ("z", ctypes.c_double),
                ("q", ctypes.c_double * 4), ("time", ctypes.c_double), ("quality", ctypes.c_ushort)]


_DATA_FORMAT = 0  # SENSOR_PARAMETER_TYPE DATA_FORMAT
_DOUBLE_POSITION_QUATERNION_TIME_Q = 28  # DATA_FORMAT_TYPE
_SELECT_TRANSMITTER, _MEASUREMENT_RATE, _METRIC = 0, 3, 5  # SYSTEM_PARAMETER_TYPE
_ERROR_FLAG = 0x80000000
_VALID_STATUS = 0
_STATUS_BITS = {0x1: "global error", 0x2: "sensor not attached", 0x4: "sensor saturated", 0x8: "bad EEPROM",
                0x10: "hardware error", 0x20: "non-existent", 0x40: "uninitialised", 0x80: "no transmitter running",
                0x100: "bad 12 V supply", 0x200: "CPU timeout", 0x400: "invalid device",
                0x800: "no transmitter attached", 0x1000: "out of the motion box", 0x2000: "algorithm initialising"}
_U16 = ctypes.c_ushort
_ATC_PROTOTYPES = {
    "InitializeBIRDSystem": (ctypes.c_int, []),
    "GetBIRDSystemConfiguration": (ctypes.c_int, [ctypes.POINTER(_SystemConfiguration)]),
    "SetSystemParameter": (ctypes.c_int, [ctypes.c_int, ctypes.c_void_p, ctypes.c_int]),
    "SetSensorParameter": (ctypes.c_int, [_U16, ctypes.c_int, ctypes.c_void_p, ctypes.c_int]),
    "GetAsynchronousRecord": (ctypes.c_int, [_U16, ctypes.c_void_p, ctypes.c_int]),
    "GetSensorStatus": (ctypes.c_ulong, [_U16]),
    "GetErrorText": (ctypes.c_int, [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_int]),
    "CloseBIRDSystem": (ctypes.c_int, []),
}
_ATC_INSTALL = ("Install the 3D Guidance (trakSTAR) driver and API from NDI/Ascension (libATC3DG64.so on Linux, "
                "ATC3DG64.DLL on Windows).")


def _status_text(status: int) -> str:
    return ", ".join(t for b, t in _STATUS_BITS.items() if status & b) or f"status {status:#x}"


class TrakStarTracker:
    """An Ascension/NDI trakSTAR sensor through the ATC3DG C API.

    :meth:`open` calls ``InitializeBIRDSystem`` (it takes a few seconds), reads the system configuration,
    selects the transmitter, sets metric units (mm), the measurement rate if given, and the sensor's record format
    ``DOUBLE_POSITION_QUATERNION_TIME_Q``. :meth:`read` calls ``GetAsynchronousRecord`` and ``GetSensorStatus``:
    an error code, a status other than valid, or a time stamp that did not advance gives an invalid sample (the
    loop's :class:`FingerInput` decides what to do), never an exception in the loop. :meth:`close` switches the
    transmitter off (``SELECT_TRANSMITTER`` −1) and calls ``CloseBIRDSystem``.

    The quaternion is passed on as the API gives it (q0 the scalar part); its frame convention is one of the
    things the characterisation's base-frame fit (:func:`characterisation.fit_base_frame`) absorbs. Written against
    the published ATC3DG.h; not run on a real trakSTAR here.

    Parameters
    ----------
    sensor : int
        Sensor port (0-7).
    transmitter : int
        Transmitter (0-7).
    rate : float, optional
        Measurement rate [Hz] (20-255); default the system's.
    library : path, optional
        The ATC3DG library; default ``$OHD_ATC3DG_LIB``, then ``ATC3DG64`` / ``ATC3DG`` on the loader's path.
    """

    name = "trakstar"

    def __init__(self, *, sensor: int = 0, transmitter: int = 0, rate: float | None = None,
                 library: object | None = None) -> None:
        for nm, v in (("sensor", sensor), ("transmitter", transmitter)):
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 7:
                raise InputError(f"{nm} must be an integer 0..7, got {v!r}")
        if rate is not None and not (math.isfinite(rate) and 20.0 <= rate <= 255.0):
            raise InputError(f"trakSTAR measurement rate must be within 20..255 Hz, got {rate!r}")
        self.sensor, self.transmitter, self.rate, self.library = sensor, transmitter, rate, library
        self._lib: ctypes.CDLL | None = None
        self._rec = _PositionQuaternionTimeQ()
        self._last_t = -math.inf
        self.config: dict | None = None

    def _text(self, code: int) -> str:
        buf = ctypes.create_string_buffer(256)
        self._lib.GetErrorText(code, buf, 256, 0)
        return buf.value.decode(errors="replace").strip() or f"code {code & 0xFFFFFFFF:#x}"

    def _check(self, code: int, what: str) -> None:
        if code != 0:
            raise TrackerError(f"trakSTAR {what} failed: {self._text(code)} (code {code & 0xFFFFFFFF:#x})")

    def open(self) -> None:
        """Initialise the system and configure transmitter, units, rate and record format; raises
        :class:`TrackerError` on a failed call."""
        lib = load_vendor_library("trakSTAR ATC3DG", explicit=self.library, env_var="OHD_ATC3DG_LIB",
                                  names=("ATC3DG64", "ATC3DG"), install_hint=_ATC_INSTALL, prototypes=_ATC_PROTOTYPES)
        self._lib = lib
        try:
            self._check(lib.InitializeBIRDSystem(), "InitializeBIRDSystem")
            cfg = _SystemConfiguration()
            self._check(lib.GetBIRDSystemConfiguration(ctypes.byref(cfg)), "GetBIRDSystemConfiguration")
            if self.sensor >= cfg.numberSensors:
                raise TrackerError(f"trakSTAR sensor {self.sensor} does not exist: the system has "
                                   f"{cfg.numberSensors} sensor port(s)")
            if self.transmitter >= cfg.numberTransmitters:
                raise TrackerError(f"trakSTAR transmitter {self.transmitter} does not exist: the system has "
                                   f"{cfg.numberTransmitters}")
            tx = ctypes.c_short(self.transmitter)
            self._check(lib.SetSystemParameter(_SELECT_TRANSMITTER, ctypes.byref(tx), 2), "SELECT_TRANSMITTER")
            metric = ctypes.c_int(1)
            self._check(lib.SetSystemParameter(_METRIC, ctypes.byref(metric), 4), "METRIC")
            if self.rate is not None:
                r = ctypes.c_double(self.rate)
                self._check(lib.SetSystemParameter(_MEASUREMENT_RATE, ctypes.byref(r), 8), "MEASUREMENT_RATE")
            fmt = ctypes.c_int(_DOUBLE_POSITION_QUATERNION_TIME_Q)
            self._check(lib.SetSensorParameter(self.sensor, _DATA_FORMAT, ctypes.byref(fmt), 4), "DATA_FORMAT")
            self.config = {"measurement_rate": cfg.measurementRate, "sensors": cfg.numberSensors,
                           "transmitters": cfg.numberTransmitters, "boards": cfg.numberBoards}
        except BaseException:
            self.close()
            raise
        self._last_t = -math.inf

    def read(self, now: float) -> TrackerSample:  # noqa: ARG002 - the tracker has its own clock
        """The sensor's latest record; an error, a bad status or a stale time stamp gives an invalid sample.

        Parameters
        ----------
        now : float
            Loop time [s]; unused (the tracker has its own clock).

        Returns
        -------
        TrackerSample
            Position [m] (the API's mm converted), unit quaternion (q0 the scalar part), the tracker's time stamp [s].
        """
        if self._lib is None:
            raise TrackerError("the trakSTAR is not open")
        r = self._rec
        code = self._lib.GetAsynchronousRecord(self.sensor, ctypes.byref(r), ctypes.sizeof(r))
        pos = np.array([r.x, r.y, r.z]) * 1e-3  # metric: mm
        q = np.array(r.q[:])
        if code != 0:
            return TrackerSample(self._last_t, pos, q, False, f"GetAsynchronousRecord: {self._text(code)}")
        status = int(self._lib.GetSensorStatus(self.sensor))
        if status != _VALID_STATUS:
            return TrackerSample(r.time, pos, q, False, f"sensor {self.sensor}: {_status_text(status)}", r.quality)
        n = float(np.linalg.norm(q))
        if not (np.all(np.isfinite(pos)) and math.isfinite(n) and n > 1e-9):
            return TrackerSample(r.time, pos, q, False, "non-finite or zero record")
        if r.time <= self._last_t:
            return TrackerSample(r.time, pos, q / n, False, "stale: the time stamp did not advance")
        self._last_t = r.time
        return TrackerSample(r.time, pos, q / n, True, "", r.quality)

    def close(self) -> None:
        """Switch the transmitter off and close the system (if open)."""
        if self._lib is None:
            return
        try:
            off = ctypes.c_short(-1)  # transmitter off
            self._lib.SetSystemParameter(_SELECT_TRANSMITTER, ctypes.byref(off), 2)
        finally:
            self._lib.CloseBIRDSystem()
            self._lib = None


@dataclass
class FingerInput:
    """A tracker with the dropout policy of the module docstring.

    Attributes
    ----------
    tracker : Tracker
    hold : float
        Seconds the last valid pose is held through missing samples before the finger counts as lost [s].
    fade : float
        Seconds over which the wrench fades out when the finger is lost, and back in when it returns [s].
    position : numpy.ndarray, shape (3,) or None
        Position to render with [m] (the last valid one); None until the first valid sample.
    rotation : numpy.ndarray, shape (3, 3) or None
        Rotation matrix to render with (dimensionless); None until the first valid sample.
    gain : float
        Gain of the rendered wrench, 0 to 1 (dimensionless).
    dropouts : int
        How many times the finger was lost (no valid sample for longer than ``hold``).
    missing_since : float or None
        Loop time [s] of the last valid sample while samples are missing; None otherwise.
    lost : bool
        Whether the finger is lost.
    reason : str
        Why the last sample was invalid ("" when valid).
    """

    tracker: Tracker
    hold: float = 0.05
    fade: float = 0.1
    position: np.ndarray | None = None
    rotation: np.ndarray | None = None
    gain: float = 0.0
    dropouts: int = 0
    missing_since: float | None = None
    lost: bool = False
    reason: str = ""
    _last_now: float = field(default=-math.inf, repr=False)
    _last_valid: float | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        for nm in ("hold", "fade"):
            v = getattr(self, nm)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"{nm} must be a finite number ≥ 0 s, got {v!r}")

    def update(self, now: float) -> float:
        """Read the tracker at loop time ``now`` [s]; return the gain [0, 1] for the rendered wrench.

        ``position`` [m] and ``rotation`` (3 × 3) hold the pose to render with (the last valid one while held or
        lost); they are None until the first valid sample, and the gain is 0 until then.

        Parameters
        ----------
        now : float
            Loop time [s].

        Returns
        -------
        float
            Gain of the rendered wrench, 0 to 1 (dimensionless).
        """
        s = self.tracker.read(now)
        dt = 0.0 if self._last_now == -math.inf else max(now - self._last_now, 0.0)
        self._last_now = now
        if s.valid:
            self._last_valid = now
            self.position, self.rotation = s.position, quat_to_matrix(s.quaternion)
            self.missing_since = None
            self.lost = False
            self.reason = ""
            target = 1.0
        else:
            self.reason = s.reason
            if self.missing_since is None:
                # the hold time runs from the last valid sample (a 100 Hz tracker is "stale" between samples)
                self.missing_since = self._last_valid if self._last_valid is not None else now
            if (now - self.missing_since > self.hold or self.position is None) and not self.lost:
                self.lost = True
                # counted when a finger seen before is lost, not for every gap between samples
                self.dropouts += self.position is not None
            target = 0.0 if self.lost else 1.0
        step = 1.0 if self.fade == 0 else dt / self.fade
        if self.position is None:
            self.gain = 0.0
        elif target > self.gain:
            self.gain = min(target, self.gain + step)
        else:
            self.gain = max(target, self.gain - step)
        return self.gain


class TrackedFinger:
    """A tracker as the pipeline's finger source: ``source(pipeline, t)`` → (1, 7) world-frame pose (x, y, z [m], qw,
    qx, qy, qz), or a NaN row when the sample is invalid (the pipeline's heartbeat then holds and fades).

    The sample goes through ``frames`` (tracker → world, sensor → fingertip); with identity frames it is passed on
    unchanged, bit for bit (a replayed file drives the pipeline exactly as the demo that wrote it).

    Parameters
    ----------
    tracker : Tracker
    frames : haptics.frames.FingerFrames, optional
        ``world_from_tracker`` and ``sensor_from_fingertip`` transforms; None: identity.
    """

    def __init__(self, tracker: Tracker, frames: object | None = None) -> None:
        self.tracker = tracker
        self.frames = frames
        self.dropouts = 0
        self._out = np.full((1, 7), np.nan)
        self._valid = False
        ident = frames is None
        if frames is not None:
            wt, sf = frames.world_from_tracker, frames.sensor_from_fingertip
            ident = bool(np.array_equal(wt.R, np.eye(3)) and not np.any(wt.t) and np.array_equal(sf.R, np.eye(3))
                         and not np.any(sf.t))
        self._identity = ident

    def __call__(self, pipeline: object, t: float) -> np.ndarray:
        s = self.tracker.read(t)
        out = self._out
        if not s.valid:
            if self._valid:
                self.dropouts += 1
            self._valid = False
            out[:] = np.nan
            return out
        self._valid = True
        if self._identity:
            out[0, 0:3] = s.position
            out[0, 3:7] = s.quaternion
            return out
        from scipy.spatial.transform import Rotation

        p, R = self.frames.fingertip_in_world(s.position, quat_to_matrix(s.quaternion))
        q = Rotation.from_matrix(R).as_quat()
        out[0, 0:3] = p
        out[0, 3:7] = (q[3], q[0], q[1], q[2])
        return out
