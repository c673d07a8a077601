"""Homing and calibration files: how the encoder zero is established, and what is kept between sessions.

Incremental encoders know nothing at power-up: the counters start at 0 wherever the legs happen to be. The
encoder zero is therefore set by a **homing procedure at a known pose**, every session:

1. Place the tactor in the homing fixture, which holds it at the fixture pose (by default the model's home pose,
   (0, 0, −31 mm, 0), where every leg is at 74.4°: docs/device-facts.md §2). The motors carry no current.
2. :meth:`hardware.Device.home` reads the encoders for ``settle`` seconds and refuses to home if any count moves
   by more than ``tolerance`` counts (the device is not seated, or someone is holding it).
3. The counts read are taken to be the motor angles of the fixture pose (through IK and the four-bar), plus the
   per-leg offsets of the calibration file; from then on the pose is computed from the encoders through the
   four-bar and FK, never taken from the command.

A **calibration file** (TOML) keeps what does not change between sessions and belongs to one physical device:
its identity, a fingerprint of the model it was made with, the fixture pose, per-leg leg-angle offsets (the
fixture's error, measured once with a tracker), the wiring directions of the motors and encoders, and the DAC
zero-current trims. Loading checks every field (type, length, finiteness, ±1 signs, a reachable fixture pose)
and, when given, that the device identity and the model match; each problem is a :class:`CalibrationError` that
names the file, the field and the value.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING

import tomli_w

from origami_haptics._util.checks import read_toml
from origami_haptics.errors import CalibrationError, HomingError, OrigamiHapticsError  # noqa: F401 - re-exported

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["Calibration", "CalibrationError", "HomingError", "model_fingerprint", "save_calibration",
           "load_calibration", "FORMAT"]

#: Version of the calibration file format.
FORMAT = 1


def model_fingerprint(model: "DeviceModel") -> str:
    """A short hash of everything that maps encoder counts to a pose: geometry, four-bar, gear ratio, encoder.

    Two models with the same fingerprint turn the same counts into the same pose; a calibration made with one
    is valid for the other.

    Parameters
    ----------
    model : DeviceModel
        The device model.

    Returns
    -------
    str
        ``"sha256:"`` and the first 16 hex digits of the hash.
    """
    parts = {k: asdict(getattr(model, k)) for k in ("geometry", "fourbar", "encoder")}
    parts["gear_ratio"] = model.gearhead.ratio
    blob = json.dumps(parts, sort_keys=True, default=float).encode()
    return "sha256:" + hashlib.sha256(blob).hexdigest()[:16]


@dataclass(frozen=True)
class Calibration:
    """What a calibration file holds (see the module docstring).

    Attributes
    ----------
    device_id : str
        The physical device's identity (its label or serial number).
    model_fingerprint : str
        :func:`model_fingerprint` of the model the calibration was made with.
    fixture_pose : tuple of 4 float [m, m, m, rad]
    leg_offsets : tuple of 4 float [rad]
        Added to the fixture's leg angles when homing.
    current_signs, encoder_signs : tuple of 4 int (±1)
    dac_offsets : tuple of 4 float [V]
    created : str
        ISO 8601 time of creation (UTC).
    notes : str
    """

    device_id: str
    model_fingerprint: str
    fixture_pose: tuple = (0.0, 0.0, -0.031, 0.0)
    leg_offsets: tuple = (0.0, 0.0, 0.0, 0.0)
    current_signs: tuple = (1, 1, 1, 1)
    encoder_signs: tuple = (1, 1, 1, 1)
    dac_offsets: tuple = (0.0, 0.0, 0.0, 0.0)
    created: str = field(default_factory=lambda: datetime.now(timezone.utc).isoformat(timespec="seconds"))
    notes: str = ""

    @classmethod
    def for_model(cls, model: "DeviceModel", device_id: str, **kw: object) -> "Calibration":
        """A calibration for ``model`` with the model's home pose as fixture pose (override any field by name).

        Parameters
        ----------
        model : DeviceModel
            Gives the fingerprint and the default fixture pose.
        device_id : str
            The physical device's identity.
        **kw : object
            Other fields of :class:`Calibration` (units as there).

        Returns
        -------
        Calibration
        """
        kw.setdefault("fixture_pose", tuple(model.limits.home_pose))
        return cls(device_id=device_id, model_fingerprint=model_fingerprint(model), **kw)


_FIELDS = {
    "device_id": str, "model_fingerprint": str, "fixture_pose": "vec4", "leg_offsets": "vec4",
    "current_signs": "sign4", "encoder_signs": "sign4", "dac_offsets": "vec4", "created": str, "notes": str,
}
_LIMITS = {"leg_offsets": math.radians(10.0), "dac_offsets": 0.5}  # beyond these a value is a typo, not a trim


def _check(where: str, data: dict) -> dict:
    unknown = sorted(set(data) - set(_FIELDS) - {"format"})
    if unknown:
        raise CalibrationError(f"{where}: unknown key(s) {unknown}; expected {sorted(_FIELDS)}")
    if data.get("format") != FORMAT:
        raise CalibrationError(f"{where}: format = {data.get('format')!r}, this version reads format {FORMAT}")
    out = {}
    for key, kind in _FIELDS.items():
        if key not in data:
            if key in ("notes",):
                continue
            raise CalibrationError(f"{where}: missing key {key!r}")
        v = data[key]
        if kind is str:
            if not isinstance(v, str) or (key == "device_id" and not v.strip()):
                raise CalibrationError(f"{where}: {key} must be a non-empty string, got {v!r}")
            out[key] = v
            continue
        if not isinstance(v, list) or len(v) != 4:
            raise CalibrationError(f"{where}: {key} must be a list of 4 numbers, got {v!r}")
        if kind == "sign4":
            if any(isinstance(x, bool) or x not in (1, -1) for x in v):
                raise CalibrationError(f"{where}: {key} must be four values of +1 or -1, got {v!r}")
            out[key] = tuple(int(x) for x in v)
            continue
        if any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in v):
            raise CalibrationError(f"{where}: {key} must be four finite numbers, got {v!r}")
        lim = _LIMITS.get(key)
        if lim is not None and any(abs(x) > lim for x in v):
            raise CalibrationError(f"{where}: {key} = {v} exceeds ±{lim:g} (units: rad for leg offsets, V for DAC)")
        out[key] = tuple(float(x) for x in v)
    return out


def save_calibration(cal: Calibration, path: str | Path) -> Path:
    """Write ``cal`` to ``path`` (TOML, with the format version); creates the folder if needed.

    Parameters
    ----------
    cal : Calibration
    path : str or pathlib.Path
        The file to write.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    CalibrationError
        The file cannot be written.
    """
    p = Path(path)
    data = {"format": FORMAT, **{k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(cal).items()}}
    text = "# origami-haptics calibration file: see origami_haptics.device.calibration\n" + tomli_w.dumps({"calibration": data})
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise CalibrationError(f"cannot write calibration file {p}: {exc.strerror or exc}") from None
    return p


def load_calibration(path: str | Path, *, model: "DeviceModel | None" = None,
                     device_id: str | None = None) -> Calibration:
    """Read and check a calibration file; with ``model`` / ``device_id``, also that it belongs to them.

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML file.
    model : DeviceModel, optional
        If given, the file's fingerprint must match it and its fixture pose be reachable.
    device_id : str, optional
        If given, the file's device identity must be this one.

    Returns
    -------
    Calibration

    Raises
    ------
    CalibrationError
        Unreadable or not TOML, missing/unknown/ill-typed keys, a fixture pose the model cannot reach, another
        device's identity, or another model's fingerprint.
    """
    p = Path(path)
    try:
        raw = read_toml(p, "calibration")
    except ValueError as exc:
        raise CalibrationError(str(exc)) from None
    if set(raw) != {"calibration"} or not isinstance(raw["calibration"], dict):
        raise CalibrationError(f"{p}: expected a single [calibration] table, found {sorted(raw)}")
    cal = Calibration(**_check(str(p), raw["calibration"]))
    if device_id is not None and cal.device_id != device_id:
        raise CalibrationError(f"{p} is the calibration of device {cal.device_id!r}, not of {device_id!r}: "
                               "calibrate this device (ohd calibrate) or give its own file")
    if model is not None:
        fp = model_fingerprint(model)
        if cal.model_fingerprint != fp:
            raise CalibrationError(
                f"{p} was made with another model (fingerprint {cal.model_fingerprint}, this model {fp}): the "
                "geometry, four-bar, gear ratio or encoder differ; re-calibrate with this model")
        from origami_haptics.mechanism.kinematics import ik
        from origami_haptics.errors import UnreachableError

        try:
            ik(model, list(cal.fixture_pose))
        except UnreachableError as exc:
            raise CalibrationError(f"{p}: fixture_pose is not reachable by this model: {exc}") from None
    return cal
