"""Frames of the haptic loop, explicit and calibratable: world, tracker, fingertip, device (tactor).

A tracker reports its sensor's pose in the tracker frame; ``world_from_tracker`` places the tracker in the virtual
world, ``sensor_from_fingertip`` puts the fingertip centre relative to the sensor on the finger, and
``fingertip_from_device`` is how the device's base frame sits on the fingertip (the device is strapped to the
finger, so this is fixed). The wrench sent to the device is the wrench ON the finger expressed in the device
frame: F_device = R_world_deviceᵀ F_world. No hand-tuned rotation constants: every transform is a field that a
calibration sets (defaults: identity, i.e. the device frame has its z axis along the world's up when the finger
is level, pad down).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from origami_haptics.errors import InputError

__all__ = ["Transform", "FingerFrames", "frames_from_dict", "load_frames"]


def _rot(R: object) -> np.ndarray:
    a = np.asarray(R, dtype=float)
    if a.shape != (3, 3) or not np.all(np.isfinite(a)):
        raise InputError(f"a rotation must be a finite 3×3 matrix, got shape {a.shape}")
    if not np.allclose(a @ a.T, np.eye(3), atol=1e-6) or np.linalg.det(a) < 0:
        raise InputError("a rotation matrix must be orthonormal with determinant +1")
    return a


@dataclass(frozen=True)
class Transform:
    """A rigid transform x_parent = R x_child + t [m].

    Attributes
    ----------
    R : numpy.ndarray, shape (3, 3)
        Rotation, child to parent (dimensionless, orthonormal, det +1; default identity).
    t : numpy.ndarray, shape (3,)
        Translation: the child's origin in the parent [m] (default zero).
    """

    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    t: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        object.__setattr__(self, "R", _rot(self.R))
        t = np.asarray(self.t, dtype=float)
        if t.shape != (3,) or not np.all(np.isfinite(t)):
            raise InputError(f"a translation must be 3 finite numbers, got {self.t!r}")
        object.__setattr__(self, "t", t)

    def __matmul__(self, other: "Transform") -> "Transform":
        return Transform(self.R @ other.R, self.R @ other.t + self.t)

    def inverse(self) -> "Transform":
        """The inverse transform.

        Returns
        -------
        Transform
            x_child = Rᵀ x_parent − Rᵀ t [m].
        """
        return Transform(self.R.T, -self.R.T @ self.t)

    def apply(self, x: np.ndarray) -> np.ndarray:
        """Map a point from the child frame to the parent frame.

        Parameters
        ----------
        x : array_like, shape (3,)
            Point in the child frame [m].

        Returns
        -------
        numpy.ndarray, shape (3,)
            R x + t [m].
        """
        return self.R @ np.asarray(x, dtype=float) + self.t


@dataclass(frozen=True)
class FingerFrames:
    """The transform chain from tracker readings to the device frame (see the module docstring).

    Attributes
    ----------
    world_from_tracker : Transform
        The tracker frame in the virtual world [m].
    sensor_from_fingertip : Transform
        The fingertip centre relative to the sensor on the finger [m].
    fingertip_from_device : Transform
        The device's base frame on the fingertip (fixed: the device is strapped to the finger) [m].
    """

    world_from_tracker: Transform = field(default_factory=Transform)
    sensor_from_fingertip: Transform = field(default_factory=Transform)
    fingertip_from_device: Transform = field(default_factory=Transform)

    def world_from_fingertip(self, tracker_from_sensor: Transform) -> Transform:
        """Pose of the fingertip centre in the world for a tracker reading.

        Parameters
        ----------
        tracker_from_sensor : Transform
            The sensor's pose in the tracker frame [m].

        Returns
        -------
        Transform
            world_from_fingertip [m].
        """
        return self.world_from_tracker @ tracker_from_sensor @ self.sensor_from_fingertip

    def fingertip_in_world(self, p_sensor: np.ndarray, R_sensor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(position [m], rotation) of the fingertip centre in the world for a tracker reading (sensor position
        and rotation in the tracker frame), without re-validating the reading (the haptic tick's path).

        Parameters
        ----------
        p_sensor : array_like, shape (3,)
            Sensor position in the tracker frame [m].
        R_sensor : array_like, shape (3, 3)
            Sensor rotation in the tracker frame (dimensionless).

        Returns
        -------
        p : numpy.ndarray, shape (3,)
            Fingertip centre in the world [m].
        R : numpy.ndarray, shape (3, 3)
            Fingertip orientation in the world (dimensionless).
        """
        wt, sf = self.world_from_tracker, self.sensor_from_fingertip
        R_ts = np.asarray(R_sensor, dtype=float)
        p = wt.R @ (R_ts @ sf.t + np.asarray(p_sensor, dtype=float)) + wt.t
        return p, wt.R @ R_ts @ sf.R

    def world_from_device(self, world_R_fingertip: np.ndarray) -> np.ndarray:
        """Rotation of the device frame in the world, given the fingertip's orientation in the world (a rotation
        the caller has already validated: this runs every haptic tick).

        Parameters
        ----------
        world_R_fingertip : numpy.ndarray, shape (3, 3)
            Fingertip orientation in the world (dimensionless).

        Returns
        -------
        numpy.ndarray, shape (3, 3)
            world_R_device (dimensionless).
        """
        return world_R_fingertip @ self.fingertip_from_device.R

    def wrench_to_device(self, force_world: np.ndarray, torque_world: np.ndarray, world_R_fingertip: np.ndarray,
                         *, validate: bool = True) -> np.ndarray:
        """(Fx, Fy, Fz, Mz) in the device frame from a force and torque on the finger in world coordinates.

        ``validate=False`` skips the rotation check, for the haptic loop where the orientation is already checked.

        Parameters
        ----------
        force_world : array_like, shape (3,)
            Force on the finger, world coordinates [N].
        torque_world : array_like, shape (3,)
            Torque on the finger, world coordinates [N·m].
        world_R_fingertip : array_like, shape (3, 3)
            Fingertip orientation in the world (dimensionless).
        validate : bool
            Check that ``world_R_fingertip`` is a rotation.

        Returns
        -------
        numpy.ndarray, shape (4,)
            Fx, Fy, Fz [N] and Mz [N·m] in the device frame.
        """
        Rd = self.world_from_device(_rot(world_R_fingertip) if validate else world_R_fingertip)
        f = Rd.T @ np.asarray(force_world, dtype=float)
        m = Rd.T @ np.asarray(torque_world, dtype=float)
        return np.array([f[0], f[1], f[2], m[2]])


def _transform(where: str, spec: object) -> Transform:
    if not isinstance(spec, dict) or set(spec) - {"rotation", "translation"}:
        raise InputError(f"{where}: expected a table with 'rotation' (3 × 3) and/or 'translation' (3, m)")
    try:
        return Transform(np.asarray(spec.get("rotation", np.eye(3)), dtype=float),
                         np.asarray(spec.get("translation", np.zeros(3)), dtype=float))
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}: {exc}") from None


def frames_from_dict(data: dict, source: str = "frames") -> FingerFrames:
    """Frames from plain data: tables ``world_from_tracker``, ``sensor_from_fingertip`` and
    ``fingertip_from_device``, each with an optional ``rotation`` (3 × 3, orthonormal, det +1) and ``translation``
    [m]; a missing table is the identity. Unknown tables and bad values are errors naming them.

    Parameters
    ----------
    data : dict
        The tables.
    source : str
        Name of the data's origin, for error messages.

    Returns
    -------
    FingerFrames
        The frames.
    """
    names = ("world_from_tracker", "sensor_from_fingertip", "fingertip_from_device")
    if not isinstance(data, dict) or set(data) - set(names):
        bad = sorted(set(data) - set(names)) if isinstance(data, dict) else data
        raise InputError(f"{source}: unknown table(s) {bad}; expected {list(names)}")
    return FingerFrames(**{n: _transform(f"{source}: {n}", data[n]) for n in names if n in data})


def load_frames(path) -> FingerFrames:  # noqa: ANN001 - str or Path
    """Read the frames calibration from a TOML file (see :func:`frames_from_dict`).

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML file (translations in m).

    Returns
    -------
    FingerFrames
        The frames.
    """
    from origami_haptics._util.checks import read_toml

    return frames_from_dict(read_toml(path, "frames"), str(path))
