"""Characterisation of real measurements: tracker pose logs into the paper's base frame, and force tables.

Base frame (paper Section IV): z normal to the motor-base plane (a plane fitted by SVD to points on the base, or a
normal given directly); x the first principal direction (SVD) of the tactor positions recorded while x was
commanded, projected into that plane; y = z × x. The rotation θ is the twist of the tactor's orientation about
base z (swing-twist decomposition). The results feed :func:`origami_haptics.experiments.frequency.frequency_response`.

Force tables (paper Table II): a force/torque log is split into repetitions per direction (excursions of the
commanded axis beyond a threshold, separated by returns toward zero); per direction the mean and standard deviation
of the repetitions' maxima.

Files a user gives are untrusted: every reader names the file, the row and the problem.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from origami_haptics._util.rotations import quat_to_matrix
from origami_haptics.errors import InputError

__all__ = [
    "PoseLog", "read_pose_log", "BaseFrame", "fit_base_frame", "swing_twist", "poses_in_base",
    "ForceLog", "read_force_log", "ForceTable", "force_table",
]

_TIME = ("t", "time", "time_s", "timestamp", "t_s")
_POS = (("x", "y", "z"), ("x_m", "y_m", "z_m"), ("x_mm", "y_mm", "z_mm"))
_QUAT = (("qw", "qx", "qy", "qz"), ("q0", "q1", "q2", "q3"))
_MAT = tuple(f"r{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3))


def _read_table(path: Path) -> tuple[list[str], np.ndarray]:
    from origami_haptics._util.tables import read_table

    table = read_table(path, header="required")  # the package's one CSV reader (names lower-case)
    return list(table.names), table.data


def _col(header: list[str], names: tuple[str, ...]) -> int | None:
    for n in names:
        if n in header:
            return header.index(n)
    return None


def _check_time(path: Path, t: np.ndarray) -> None:
    d = np.diff(t)
    if np.any(d == 0):
        raise InputError(f"{path}, row {int(np.argmax(d == 0)) + 3}: duplicate time stamp {t[np.argmax(d == 0) + 1]:g}")
    if np.any(d < 0):
        k = int(np.argmax(d < 0))
        raise InputError(f"{path}, row {k + 3}: time stamp {t[k + 1]:g} goes backward (previous {t[k]:g})")


@dataclass(frozen=True)
class PoseLog:
    """Tracker samples in tracker coordinates.

    Attributes
    ----------
    t : numpy.ndarray, shape (n,)
        Time stamps, strictly increasing [s].
    position : numpy.ndarray, shape (n, 3)
        Tactor position [m].
    rotation : numpy.ndarray, shape (n, 3, 3)
        Tactor orientation as rotation matrices (dimensionless).
    """

    t: np.ndarray
    position: np.ndarray
    rotation: np.ndarray


def read_pose_log(path: str | Path, *, units: str = "auto") -> PoseLog:
    """Read a pose CSV: a time column (t, time, timestamp…), x, y, z (or x_mm…), and either a quaternion
    (qw, qx, qy, qz) or a rotation matrix (r11 … r33).

    ``units``: "m", "mm" or "auto" (column names ending in _mm mean mm; otherwise positions larger than 1 in
    magnitude are refused as implausible for metres, with a hint to say ``units="mm"``).

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file (header row required).
    units : str
        Unit of the position columns: "m", "mm" or "auto".

    Returns
    -------
    PoseLog
        Time [s], positions converted to m, rotation matrices.
    """
    p = Path(path)
    header, a = _read_table(p)
    it = _col(header, _TIME)
    if it is None:
        raise InputError(f"{p}: no time column (one of {', '.join(_TIME)}); columns are {header}")
    pos_cols = next((c for c in _POS if all(n in header for n in c)), None)
    if pos_cols is None:
        raise InputError(f"{p}: missing position columns x, y, z (or x_mm, y_mm, z_mm); columns are {header}")
    t = a[:, it]
    _check_time(p, t)
    pos = a[:, [header.index(n) for n in pos_cols]]
    mm = units == "mm" or (units == "auto" and pos_cols[0].endswith("_mm"))
    if units not in ("auto", "m", "mm"):
        raise InputError(f"units must be 'auto', 'm' or 'mm', got {units!r}")
    if mm:
        pos = pos * 1e-3
    elif units == "auto" and np.max(np.abs(pos)) > 1.0:
        raise InputError(f"{p}: positions up to {np.max(np.abs(pos)):g} are implausible in metres for this device; "
                         "if the file is in millimetres, say units='mm'")
    qc = next((c for c in _QUAT if all(n in header for n in c)), None)
    if qc is not None:
        q = a[:, [header.index(n) for n in qc]]
        nrm = np.linalg.norm(q, axis=1)
        if np.any(nrm < 1e-9):
            raise InputError(f"{p}, row {int(np.argmax(nrm < 1e-9)) + 2}: zero quaternion")
        R = quat_to_matrix(q / nrm[:, None])
    elif all(n in header for n in _MAT):
        R = a[:, [header.index(n) for n in _MAT]].reshape(-1, 3, 3)
        err = np.abs(np.einsum("nij,nkj->nik", R, R) - np.eye(3)).max(axis=(1, 2))
        if np.any(err > 1e-3):
            raise InputError(f"{p}, row {int(np.argmax(err > 1e-3)) + 2}: rotation matrix is not orthonormal")
    else:
        raise InputError(f"{p}: missing orientation: a quaternion (qw, qx, qy, qz) or a matrix (r11 … r33)")
    return PoseLog(t=t, position=pos, rotation=R)


@dataclass(frozen=True)
class BaseFrame:
    """The paper's base frame in tracker coordinates.

    Attributes
    ----------
    R : numpy.ndarray, shape (3, 3)
        Rotation whose columns are base x, y, z in tracker coordinates (dimensionless).
    origin : numpy.ndarray, shape (3,)
        Origin of the base frame in tracker coordinates [m].
    """

    R: np.ndarray
    origin: np.ndarray

    def to_base(self, points: np.ndarray) -> np.ndarray:
        """Points from tracker into base coordinates.

        Parameters
        ----------
        points : array_like, shape (..., 3)
            Points in tracker coordinates [m].

        Returns
        -------
        numpy.ndarray, shape (..., 3)
            The points in base coordinates [m].
        """
        return (np.asarray(points) - self.origin) @ self.R


def fit_base_frame(x_motion: np.ndarray, *, base_points: np.ndarray | None = None, normal: np.ndarray | None = None,
                   origin: np.ndarray | None = None, commanded_x: np.ndarray | None = None) -> BaseFrame:
    """Base frame from tactor positions recorded during commanded-x motion and the motor-base plane.

    Parameters
    ----------
    x_motion : (n, 3)
        Tactor positions [m] while only x was commanded.
    base_points : (m ≥ 3, 3), optional
        Points on the motor-base plane [m]; the plane's normal (smallest singular direction) is base z, oriented
        toward the side away from the tactor.
    normal : (3,), optional
        Base z given directly instead (any length, dimensionless direction).
    origin : (3,), optional
        Origin of the base frame in tracker coordinates [m]; default the centroid of ``base_points``, or the
        tracker's origin when ``normal`` is given.
    commanded_x : (n,), optional
        The commanded x at each sample [m] (only its variation matters): fixes the sign of x (the SVD leaves it
        free) so that motion follows the command. Without it x points along the displacement from the first sample
        to the farthest one.

    Returns
    -------
    BaseFrame
        Rotation and origin [m] of the base frame in tracker coordinates.
    """
    x_motion = np.asarray(x_motion, dtype=float)
    if x_motion.ndim != 2 or x_motion.shape[1] != 3 or x_motion.shape[0] < 3:
        raise InputError(f"x_motion must be at least 3 positions (n, 3), got shape {x_motion.shape}")
    if (base_points is None) == (normal is None):
        raise InputError("give exactly one of base_points (to fit the plane) or normal")
    if base_points is not None:
        bp = np.asarray(base_points, dtype=float)
        if bp.ndim != 2 or bp.shape[1] != 3 or bp.shape[0] < 3:
            raise InputError(f"base_points must be at least 3 points (m, 3), got shape {bp.shape}")
        c = bp.mean(axis=0)
        _, s, vt = np.linalg.svd(bp - c)
        if s[1] < 1e-9 * max(s[0], 1e-300):
            raise InputError("base_points are collinear: they do not define a plane")
        z = vt[2]
        # orient z away from the tactor (the tactor hangs below the base)
        if (x_motion.mean(axis=0) - c) @ z > 0:
            z = -z
        o = c if origin is None else np.asarray(origin, dtype=float)
    else:
        z = np.asarray(normal, dtype=float)
        if z.shape != (3,) or np.linalg.norm(z) == 0:
            raise InputError("normal must be a non-zero 3-vector")
        z = z / np.linalg.norm(z)
        o = np.zeros(3) if origin is None else np.asarray(origin, dtype=float)
    m = x_motion - x_motion.mean(axis=0)
    _, s, vt = np.linalg.svd(m, full_matrices=False)
    d = vt[0]
    d = d - (d @ z) * z  # projected into the base plane
    if np.linalg.norm(d) < 1e-6:
        raise InputError("the commanded-x motion is along the base normal: it cannot define x")
    x = d / np.linalg.norm(d)
    # the SVD leaves the sign free
    if commanded_x is not None:
        c_x = np.asarray(commanded_x, dtype=float)
        if c_x.shape != (x_motion.shape[0],):
            raise InputError(f"commanded_x must have one value per sample ({x_motion.shape[0]}), got {c_x.shape}")
        if (m @ x) @ (c_x - c_x.mean()) < 0:
            x = -x
    else:
        far = int(np.argmax(np.abs(m @ x)))
        if (x_motion[far] - x_motion[0]) @ x < 0:
            x = -x
    y = np.cross(z, x)
    return BaseFrame(R=np.column_stack([x, y, z]), origin=o)


def swing_twist(R: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Twist angle [rad] about unit ``axis`` of rotation matrices R (…, 3, 3): with R = swing · twist and the
    quaternion (w, v) of R, the twist is 2 atan2(v · axis, w) (Dobrowolski 2015, as the paper uses).

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices (dimensionless).
    axis : array_like, shape (3,)
        Twist axis (normalised here; dimensionless).

    Returns
    -------
    numpy.ndarray, shape (...)
        Twist angles in [−π, π) [rad].
    """
    from scipy.spatial.transform import Rotation

    R = np.asarray(R, dtype=float)
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    q = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat()  # (x, y, z, w)
    ang = 2 * np.arctan2(q[:, :3] @ axis, q[:, 3])
    ang = np.remainder(ang + np.pi, 2 * np.pi) - np.pi
    return ang.reshape(R.shape[:-2])


def poses_in_base(log: PoseLog, frame: BaseFrame) -> np.ndarray:
    """Poses (x, y, z, θ) [m, rad] of the tactor in the base frame, θ the twist about base z, unwrapped.

    Parameters
    ----------
    log : PoseLog
        Tracker samples (positions [m]).
    frame : BaseFrame
        The base frame (:func:`fit_base_frame`).

    Returns
    -------
    numpy.ndarray, shape (n, 4)
        x, y, z [m] in the base frame and θ [rad], unwrapped and relative to the first sample.
    """
    pos = frame.to_base(log.position)
    Rb = np.einsum("ji,njk->nik", frame.R, log.rotation)  # orientation in base coordinates
    th = np.unwrap(swing_twist(Rb, np.array([0.0, 0.0, 1.0])))
    return np.column_stack([pos, th - th[0]])


# ----------------------------------------------------------------------------------------------- forces


@dataclass(frozen=True)
class ForceLog:
    """Force/torque sensor samples.

    Attributes
    ----------
    t : numpy.ndarray, shape (n,)
        Time stamps, strictly increasing [s].
    force : numpy.ndarray, shape (n, 3)
        Fx, Fy, Fz [N].
    torque : numpy.ndarray, shape (n, 3)
        Tx, Ty, Tz [N·m].
    """

    t: np.ndarray
    force: np.ndarray  # (n, 3) [N]
    torque: np.ndarray  # (n, 3) [N·m]


def read_force_log(path: str | Path, *, torque_units: str = "auto") -> ForceLog:
    """Read a force/torque CSV: time, Fx, Fy, Fz [N], Tx, Ty, Tz (the ATI export names; N·m, or N·mm when the
    column names end in _nmm or ``torque_units="Nmm"``).

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file (header row required).
    torque_units : str
        Unit of the torque columns: "Nmm" (N·mm), or "auto" (N·mm when the names end in _nmm, else N·m); any
        other value means N·m.

    Returns
    -------
    ForceLog
        Time [s], forces [N], torques converted to N·m.
    """
    p = Path(path)
    header, a = _read_table(p)
    it = _col(header, _TIME)
    if it is None:
        raise InputError(f"{p}: no time column (one of {', '.join(_TIME)}); columns are {header}")
    names_f = [next((h for h in header if h in (f"f{c}", f"f{c}_n")), None) for c in "xyz"]
    names_t = [next((h for h in header if h in (f"t{c}", f"t{c}_nm", f"t{c}_nmm", f"m{c}")), None) for c in "xyz"]
    if None in names_f or None in names_t:
        raise InputError(f"{p}: needs columns Fx, Fy, Fz, Tx, Ty, Tz; columns are {header}")
    t = a[:, it]
    _check_time(p, t)
    F = a[:, [header.index(n) for n in names_f]]
    T = a[:, [header.index(n) for n in names_t]]
    if torque_units == "Nmm" or (torque_units == "auto" and names_t[0].endswith("_nmm")):
        T = T * 1e-3
    if np.max(np.abs(F)) > 100:
        raise InputError(f"{p}: forces up to {np.max(np.abs(F)):g} N are implausible for this device (units?)")
    return ForceLog(t=t, force=F, torque=T)


@dataclass(frozen=True)
class ForceTable:
    """Per direction ("+x", "-x", "+y", "-y", "+z", "theta+", "theta-"): the repetitions' maxima and statistics.

    Forces are in N, torques (the theta directions) in N·m; θ− is reported as a negative torque.

    Attributes
    ----------
    maxima : dict of str to list of float
        Maximum of each repetition [N or N·m].
    mean : dict of str to float
        Mean of the maxima [N or N·m].
    std : dict of str to float
        Sample standard deviation of the maxima (ddof 1; 0 for a single repetition) [N or N·m].
    """

    maxima: dict
    mean: dict
    std: dict


def _repetitions(signal: np.ndarray, threshold: float) -> list[float]:
    """Peak of each excursion above ``threshold`` that returns below threshold/2 (hysteresis)."""
    peaks, inside, peak = [], False, 0.0
    for v in signal:
        if not inside and v > threshold:
            inside, peak = True, v
        elif inside:
            peak = max(peak, v)
            if v < threshold / 2:
                peaks.append(peak)
                inside = False
    if inside:
        peaks.append(peak)
    return peaks


def force_table(log: ForceLog, *, threshold: float = 0.3, torque_threshold: float = 1.5e-3,
                min_repetitions: int = 2) -> ForceTable:
    """Table II from a log in which each direction was pushed several times (paper: 4 repetitions each).

    Repetitions are excursions beyond ``threshold`` [N] (``torque_threshold`` [N·m] for θ) on one axis;
    directions with fewer than ``min_repetitions`` are an error naming the direction.

    Parameters
    ----------
    log : ForceLog
        Forces [N] and torques [N·m].
    threshold : float
        Force threshold of a repetition [N].
    torque_threshold : float
        Torque threshold of a repetition [N·m].
    min_repetitions : int
        Fewest repetitions accepted per direction (dimensionless).

    Returns
    -------
    ForceTable
        Maxima, mean and standard deviation per direction [N, N·m].
    """
    signals = {
        "+x": log.force[:, 0], "-x": -log.force[:, 0], "+y": log.force[:, 1], "-y": -log.force[:, 1],
        "+z": log.force[:, 2], "theta+": log.torque[:, 2], "theta-": -log.torque[:, 2],
    }
    maxima, mean, std = {}, {}, {}
    for name, s in signals.items():
        thr = torque_threshold if name.startswith("theta") else threshold
        peaks = _repetitions(s, thr)
        if len(peaks) < min_repetitions:
            raise InputError(f"direction {name}: {len(peaks)} repetition(s) found above {thr:g}, need {min_repetitions}")
        sign = -1.0 if name == "theta-" else 1.0  # the paper reports θ− as a negative torque
        vals = np.array(peaks) * sign
        maxima[name] = vals.tolist()
        mean[name] = float(vals.mean())
        std[name] = float(vals.std(ddof=1)) if vals.size > 1 else 0.0
    return ForceTable(maxima=maxima, mean=mean, std=std)
