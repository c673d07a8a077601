"""The derived, compiled form of a device model, and the model rules that need the kinematics.

A :class:`~origami_haptics.model.params.DeviceModel` is pure, immutable data. What the kernels need from it — the
packed geometry and four-bar, the IK options, the assembly mode (sign of det A at the home pose) — is derived once
into a :class:`CompiledModel` (as pinocchio separates ``Model`` from ``Data``) and cached per model object; nothing
is ever written into the model. Building it also checks the rules that only the kinematics can check: the geometry
assembles, the home and neutral poses are reachable, the four-bar closes over the leg-angle limits without a
singularity. :func:`load_model`, :func:`model_from_dict` and :func:`check_model` run those checks at once, so that a
bad file is refused when it is read.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from origami_haptics.errors import ModelError
from origami_haptics.mechanism import _chain_kernels as CH
from origami_haptics.mechanism import _fourbar_kernels as FB
from origami_haptics.mechanism import _ik_kernels as IK
from origami_haptics.mechanism import _jacobian_kernels as JK
from origami_haptics.mechanism.encoder import counts_to_output_angle
from origami_haptics.mechanism._status import IKSolution
from origami_haptics.model import io as _io
from origami_haptics.model.params import DeviceModel

__all__ = ["CompiledModel", "compiled", "check_model", "load_model", "model_from_dict"]


@dataclass(frozen=True, eq=False)
class CompiledModel:
    """What the kernels need from one model, derived once.

    Attributes
    ----------
    model : DeviceModel or None
        The model it was derived from, held weakly (None once that model is gone): the cache of :func:`compiled`
        must not keep every model a session made alive (a design sweep makes thousands).
    geometry : numpy.ndarray
        Packed geometry (``_chain_kernels.pack_geometry``), lengths in m.
    fourbar : numpy.ndarray
        Packed four-bar (``_fourbar_kernels.pack_fourbar``), lengths in m, angles in rad.
    assembly_sign : float
        Sign of det A at the home pose (+1 or −1): the device's assembly mode.
    home_pose : numpy.ndarray, shape (4,)
        ``model.limits.home_pose`` as an array [m, m, m, rad] (read-only).
    leg_range : tuple of float
        The mechanism's geometric range of a leg angle [rad]: the interval around the leg-angle limits in which
        the four-bar can be assembled (a leg cannot be driven outside it). Leg angles passed in by callers are
        checked against it.
    rad_per_count : float
        Gearhead output angle per quadrature encoder count [rad]: 2π / (counts per motor turn × gear ratio)
        (docs/device-facts.md §3); the one owner of that formula in Python code.
    """

    _model: "weakref.ref[DeviceModel]"
    geometry: np.ndarray
    fourbar: np.ndarray
    assembly_sign: float
    home_pose: np.ndarray
    leg_range: tuple[float, float]
    rad_per_count: float
    _opts: dict[tuple[bool, bool], np.ndarray]

    @property
    def model(self) -> DeviceModel | None:
        """The model it was derived from (None once it is gone)."""
        return self._model()

    def ik_opts(self, limits: bool, mode: bool) -> np.ndarray:
        """The IK kernel's options as one array.

        Parameters
        ----------
        limits : bool
            Check the leg-angle limits.
        mode : bool
            Check the assembly mode (sign of det A).

        Returns
        -------
        numpy.ndarray, shape (5,)
            (lowest leg angle [rad], highest leg angle [rad], limits flag, mode flag, sign of det A at home).
        """
        return self._opts[(bool(limits), bool(mode))]


# Keyed on the model object's identity: hashing a model's fields on every call would cost more than the kernels.
# An entry goes when its model is collected (weakref.finalize below; the entry holds the model weakly); only the
# last model used stays alive through _LAST.
_CACHE: dict[int, CompiledModel] = {}
_LAST: tuple = (None, None)


def compiled(model: DeviceModel) -> CompiledModel:
    """The compiled form of ``model`` (built and checked on first use, then cached while the model lives).

    Parameters
    ----------
    model : DeviceModel
        The device.

    Returns
    -------
    CompiledModel
        Packed geometry and four-bar, IK options, assembly sign and leg range.

    Raises
    ------
    ModelError
        The geometry does not assemble, the home or neutral pose is unreachable, or the four-bar fails.
    """
    last = _LAST  # the model of the last call, checked first: most callers use one model (~30 ns, not ~150)
    if last[0] is model:
        return last[1]
    c = _CACHE.get(id(model))
    if c is not None and c.model is model:
        _set_last(model, c)
        return c
    if not isinstance(model, DeviceModel):
        raise TypeError(f"model must be a DeviceModel, got {type(model).__name__}")
    c = _build(model)
    _CACHE[id(model)] = c
    weakref.finalize(model, _CACHE.pop, id(model), None)
    _set_last(model, c)
    return c


def _set_last(model: DeviceModel, c: CompiledModel) -> None:
    global _LAST
    _LAST = (model, c)  # one tuple, replaced whole: a thread reading it never pairs a model with another's form


def _opts(model: DeviceModel, sign: float) -> dict[tuple[bool, bool], np.ndarray]:
    lim = model.limits
    return {
        (limits, mode): np.array(
            [lim.leg_angle_min, lim.leg_angle_max, float(limits), float(mode), sign if mode else 1.0]
        )
        for limits in (False, True)
        for mode in (False, True)
    }


def _ik(gp: np.ndarray, opts: np.ndarray, pose: np.ndarray) -> IKSolution:
    flat = np.ascontiguousarray(np.asarray(pose, dtype=float).reshape(-1, 4))
    q = np.empty(flat.shape)
    status = np.empty(flat.shape, dtype=np.int8)
    IK.ik_into(gp, flat, opts, q, status)
    shape = np.shape(pose)
    return IKSolution(pose=np.asarray(pose, dtype=float), q=q.reshape(shape), status=status.reshape(shape),
                      limits_checked=bool(opts[2]))


def _build(model: DeviceModel) -> CompiledModel:
    """Pack the model and check the cross-section rules (docs/device-facts.md §1, §2)."""
    gp = CH.pack_geometry(model.geometry)
    fbp = FB.pack_fourbar(model.fourbar)
    no_sign = _opts(model, 1.0)
    home = np.array(model.limits.home_pose, dtype=float)
    sol = _ik(gp, no_sign[(True, False)], home)
    if not sol.reachable:
        # Say whether the geometry assembles anywhere, to tell a bad home pose from a bad geometry.
        zs = np.linspace(-(model.geometry.arm_length + model.geometry.rod_length) * 2, 0.0, 2001)
        scan = np.zeros((zs.size, 4))
        scan[:, 2] = zs
        if not _ik(gp, no_sign[(False, False)], scan).reachable.any():
            raise ModelError(
                "geometry cannot assemble at any pose: at x = y = θ = 0 no z in "
                f"[{zs[0] * 1e3:.1f}, 0] mm lets all four legs reach (check arm_length, rod_length, joint_centres "
                "and the plate dimensions; lengths are in metres)"
            )
        leg = int(np.argmax(sol.status != 0)) + 1
        raise ModelError(f"Limits.home_pose {tuple(home.tolist())} is not reachable: leg {leg} {sol.reason(leg - 1)}")
    f, A, B = np.empty((1, 4)), np.empty((1, 4, 4)), np.empty((1, 4, 4))
    JK.system_into(gp, home.reshape(1, 4), np.ascontiguousarray(sol.q.reshape(1, 4)), f, A, B)
    sign = float(np.sign(np.linalg.det(A[0])))
    if sign == 0:
        raise ModelError(f"Limits.home_pose {tuple(home.tolist())} is exactly at a parallel singularity (det A = 0)")
    opts = _opts(model, sign)
    neutral = np.array(model.limits.neutral_pose, dtype=float)
    nsol = _ik(gp, opts[(True, True)], neutral)
    if not nsol.reachable:
        raise ModelError(f"Limits.neutral_pose {tuple(neutral.tolist())} is not reachable: {nsol.explain()}")
    # The four-bar must close over the whole leg-angle range with no singularity inside it (dψ/dq finite and of one
    # sign): otherwise the motor cannot drive the leg through its range.
    q = np.linspace(model.limits.leg_angle_min, model.limits.leg_angle_max, 241)
    psi, rate, ok = np.empty(q.size), np.empty(q.size), np.empty(q.size, dtype=bool)
    FB.fb_motor_into(fbp, q, psi, rate, ok)
    if not np.all(ok):
        bad = float(np.degrees(q[np.argmin(ok)]))
        raise ModelError(f"four-bar cannot be assembled over the leg-angle limits: it does not close at q = {bad:.4g}°")
    if not (np.all(rate > 0) or np.all(rate < 0)):
        raise ModelError("four-bar passes a singularity (dψ/dq changes sign) inside the leg-angle limits")
    home.flags.writeable = False
    return CompiledModel(_model=weakref.ref(model), geometry=gp, fourbar=fbp, assembly_sign=sign, home_pose=home,
                         leg_range=_leg_range(fbp, model.limits.leg_angle_min, model.limits.leg_angle_max),
                         rad_per_count=counts_to_output_angle(1, model.encoder.counts_per_turn, model.gearhead.ratio),
                         _opts=opts)


def _leg_range(fbp: np.ndarray, q_lo: float, q_hi: float) -> tuple[float, float]:
    """The interval of leg angles [rad] around [q_lo, q_hi] in which the four-bar closes (q_lo..q_hi must close).

    Scanned on a 0.5° grid over one turn either side, each end then bisected to 1e-12 rad; where the four-bar
    closes for every angle (a crank that turns fully) the range is one turn either way.
    """
    grid = np.linspace(q_lo - 2 * np.pi, q_hi + 2 * np.pi, 1441)
    psi, rate, ok = np.empty(grid.size), np.empty(grid.size), np.empty(grid.size, dtype=bool)
    FB.fb_motor_into(fbp, grid, psi, rate, ok)
    inside = (grid >= q_lo) & (grid <= q_hi)
    if not inside.any():  # limits narrower than the grid step: the limits themselves close (checked before)
        return q_lo, q_hi
    lo_i, hi_i = int(np.argmax(inside)), int(grid.size - 1 - np.argmax(inside[::-1]))
    while lo_i > 0 and ok[lo_i - 1]:
        lo_i -= 1
    while hi_i < grid.size - 1 and ok[hi_i + 1]:
        hi_i += 1
    full = 2 * np.pi

    def edge(good: float, bad: float) -> float:
        for _ in range(60):
            mid = 0.5 * (good + bad)
            if FB.fb_motor(fbp, mid)[2]:
                good = mid
            else:
                bad = mid
        return good

    lo = -full if lo_i == 0 else edge(float(grid[lo_i]), float(grid[lo_i - 1]))
    hi = full if hi_i == grid.size - 1 else edge(float(grid[hi_i]), float(grid[hi_i + 1]))
    return max(lo, -full), min(hi, full)


def check_model(model: DeviceModel, source: str | None = None) -> DeviceModel:
    """Check every rule of ``model``, including those that need the kinematics; return it.

    Parameters
    ----------
    model : DeviceModel
    source : str, optional
        Where the model came from (a file name), put in front of the error message.

    Returns
    -------
    DeviceModel
        ``model`` itself.

    Raises
    ------
    ModelError
        Naming the rule, the value and (with ``source``) the file.
    """
    try:
        compiled(model)
    except ModelError as exc:
        raise ModelError(f"{source}: {exc}" if source else str(exc)) from None
    return model


def model_from_dict(data: dict[str, Any], base: DeviceModel | None = None, source: str = "model data") -> DeviceModel:
    """Build and fully check a model from a (partial) nested dict in SI units; keys not given keep ``base``'s.

    Parameters
    ----------
    data : dict
        Sections and keys as in a model TOML file (see :func:`origami_haptics.model.io.parse_model`), SI units.
    base : DeviceModel, optional
        Values for what ``data`` leaves out (default: the paper's device).
    source : str
        Where the data came from, for messages.

    Returns
    -------
    DeviceModel
        The checked model.

    Raises
    ------
    ModelError
        Naming the rule, the value and ``source``.
    """
    return check_model(_io.parse_model(data, base, source), source)


def load_model(path: str | Path) -> DeviceModel:
    """Read and fully check a device model from TOML (SI units); keys not in the file keep the paper's values.

    Parameters
    ----------
    path : str or Path
        TOML file with any of the model's sections and a top-level ``name``.

    Returns
    -------
    DeviceModel
        The checked model.

    Raises
    ------
    ModelError
        Unreadable or malformed TOML, unknown sections or keys, wrong types, or any validation rule broken; the
        message names the file.
    """
    return check_model(_io.read_model(path), str(path))
