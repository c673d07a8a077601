"""Evaluation of one design: its model, the largest constant-orientation box at the required tactor rotation, and
the objectives over that box. An infeasible design is returned with its status and the reason, never dropped.

The box is searched coarse-to-fine (:func:`origami_haptics.workspace.convergence.coarse_to_fine`: the full grid at
``coarse_step_mm``, then only the positions near the boundary at each halving; a θ subset first), so that one design at
the 1 mm grid over the default bounds costs about half a million poses instead of the full grid's 5.2 million. The
objectives are computed from every grid pose inside the box at every θ sample of the requirement, with the same
kernels and settings as :func:`origami_haptics.workspace.analysis.analyse_workspace` (a test checks the paper's design
against it on the same grid).

Speed (issue 24, item 8; README "Re-dimension the device", benchmarks/design.py): the default (batched) path gives
the rows of the reference path (``batched=False``, design by design through evaluate_poses) bit for bit, with less
work: the fine levels' reach test stops at a position's first failing θ (:func:`_until_first_failure`), and the
objectives over the box are worst values that are computed exactly only at the poses where a cheap bound or
estimate says they can be the worst (:func:`_box_objectives_fused`, :mod:`origami_haptics.design._bounds`). Tests:
tests/test_design_speed.py (1 mm rows of 33 designs as the code before wrote them; fast = reference on random
designs).

Rotation amplification r (``transmission.rotation_amplification``, see :mod:`origami_haptics.design.space`):
the tactor turns r θ when the plate turns θ. The requirement ±R at the tactor is ±R/r at the plate, sampled so
that the tactor samples are ``theta_step_deg`` apart; the torque at the tactor is Mz/r (a lossless stage); the
condition number uses diag(1, 1, 1, r h/2)·J; the rotational inertia the tactor sees is Λ_θθ / r².
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from origami_haptics.design._box_reference import _box_objectives, _box_points, _grid_poses, _min_speed, _reflected
from origami_haptics.design.objectives import OBJECTIVES, DesignStatus
from origami_haptics.errors import ModelError

if TYPE_CHECKING:
    from origami_haptics.design.space import DesignSpace
    from origami_haptics.model.params import DeviceModel

__all__ = ["DesignStatus", "OBJECTIVES", "evaluate_design", "evaluate_chunk", "design_analysis_settings"]

_DEG = math.pi / 180


def design_analysis_settings(space: "DesignSpace", extra: dict[str, float]) -> dict[str, Any]:
    """The workspace settings a design is analysed with: constraints, rotation requirement, θ grid, bounds.

    Parameters
    ----------
    space : DesignSpace
        The space (its ``requirement`` is used).
    extra : dict of str to float
        Design-only values from :func:`~origami_haptics.design.space.apply_design`: rotation amplification r
        (dimensionless) and ``constraints.theta_limit`` [rad].

    Returns
    -------
    dict
        ``constraints`` (Constraints, θ within ±theta_limit), ``rotation`` (RotationRequirement ±R/r at the plate
        [rad]), ``theta_step`` (plate θ step [rad]), ``bounds`` ((low, high) per axis [m]), ``step`` and
        ``coarse_step`` [m], ``amplification`` (r, dimensionless) and ``theta_limit`` [rad].
    """
    from origami_haptics.workspace.grid import Constraints, RotationRequirement

    req = space.requirement
    r = extra["transmission.rotation_amplification"]
    tl = extra["constraints.theta_limit"]
    half = req.rotation_deg * _DEG / r
    cons = Constraints(theta_limits=(-tl, tl), force_limit=req.force_limit)
    rot = RotationRequirement(mode="range", low=-half, high=half)
    return {
        "constraints": cons,
        "rotation": rot,
        "theta_step": req.theta_step_deg * _DEG / r,
        "bounds": tuple((lo * 1e-3, hi * 1e-3) for lo, hi in req.bounds_mm),
        "step": req.step_mm * 1e-3,
        "coarse_step": req.coarse_step_mm * 1e-3,
        "amplification": r,
        "theta_limit": tl,
    }


def _classify(exc: ModelError) -> DesignStatus:
    msg = str(exc)
    if "cannot assemble" in msg:
        return DesignStatus.NO_ASSEMBLY
    if "four-bar" in msg:
        return DesignStatus.FOURBAR
    if "home_pose" in msg or "neutral_pose" in msg:
        return DesignStatus.HOME
    return DesignStatus.INVALID


def _place_home(model: "DeviceModel") -> "DeviceModel":
    """Keep a reachable home pose; else put it at x = y = θ = 0 where the legs are nearest the paper's home angle."""
    import dataclasses

    from origami_haptics.design.space import PAPER_HOME_LEG_ANGLE
    from origami_haptics.mechanism import _chain_kernels as CH
    from origami_haptics.mechanism import _ik_kernels as K

    gp = CH.pack_geometry(model.geometry)
    lim = model.limits
    opts = np.array([lim.leg_angle_min, lim.leg_angle_max, 1.0, 0.0, 1.0])

    def reach(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q, st = np.empty(poses.shape), np.empty(poses.shape, dtype=np.int8)
        K.ik_into(gp, np.ascontiguousarray(poses), opts, q, st)
        return q, np.all(st == 0, axis=1)

    home = np.array(lim.home_pose, dtype=float)
    _, ok = reach(home.reshape(1, 4))
    if not ok[0]:
        zs = np.linspace(-2.0 * (model.geometry.arm_length + model.geometry.rod_length), 0.0, 801)
        scan = np.zeros((zs.size, 4))
        scan[:, 2] = zs
        q, ok = reach(scan)
        if ok.any():
            err = np.where(ok, np.max(np.abs(q - PAPER_HOME_LEG_ANGLE), axis=1), np.inf)
            home = scan[int(np.argmin(err))]
            lim = dataclasses.replace(lim, home_pose=tuple(home.tolist()))
    _, nok = reach(np.array(lim.neutral_pose, dtype=float).reshape(1, 4))
    if not nok[0]:
        lim = dataclasses.replace(lim, neutral_pose=tuple(home.tolist()))
    return model if lim is model.limits else dataclasses.replace(model, limits=lim)


def compile_design(model: "DeviceModel") -> "DeviceModel":
    """Compile (check) a design's model; a neutral pose the device cannot reach in its assembly mode (which only
    the compiled model knows) is moved to the home pose. Returns the model that compiled.

    Raises
    ------
    ModelError
        Any other rule broken (no assembly, home pose unreachable, four-bar).
    """
    import dataclasses

    from origami_haptics.mechanism.compiled import compiled

    try:
        compiled(model)
        return model
    except ModelError as exc:
        if "neutral_pose" not in str(exc) or model.limits.neutral_pose == model.limits.home_pose:
            raise
    model = dataclasses.replace(model, limits=dataclasses.replace(model.limits, neutral_pose=model.limits.home_pose))
    compiled(model)
    return model


def _blank_row(values: dict[str, float]) -> dict[str, Any]:
    from origami_haptics.design.space import design_id

    row: dict[str, Any] = {"design_id": design_id(values), "status": DesignStatus.OK.value, "reason": ""}
    row.update({f"p:{k}": float(v) for k, v in values.items()})
    row.update({k: math.nan for k in OBJECTIVES})
    row.update({f"box_{s}_{a}": math.nan for s in ("low", "high") for a in "xyz"})
    row["home_z"] = math.nan
    return row


def _prepare(space: "DesignSpace", values: dict[str, float]) -> tuple[dict[str, Any], Any]:
    """The design's row and (model, settings), or its row marked infeasible and None."""
    from origami_haptics.design.space import apply_design

    row = _blank_row(values)
    try:
        model, extra = apply_design(space, values)
    except ModelError as exc:
        row["status"], row["reason"] = DesignStatus.INVALID.value, str(exc)
        return row, None
    try:
        if space.home == "auto":
            model = _place_home(model)
        model = compile_design(model)
    except ModelError as exc:
        row["status"], row["reason"] = _classify(exc).value, str(exc)
        return row, None
    row["home_z"] = float(model.limits.home_pose[2])
    cfg = design_analysis_settings(space, extra)
    if cfg["rotation"].high > cfg["theta_limit"] + 1e-12:
        row["status"] = DesignStatus.ROTATION.value
        row["reason"] = (f"±{space.requirement.rotation_deg:g}° at the tactor needs ±{math.degrees(cfg['rotation'].high):.4g}° "
                         f"at the plate with amplification {cfg['amplification']:g}, beyond the plate's θ limit "
                         f"±{math.degrees(cfg['theta_limit']):.4g}°")
        return row, None
    return row, (model, cfg)


def _fused_ok(cfg: dict[str, Any]) -> bool:
    """The fused reach kernel tests reach, mode, leg limits, four-bar and θ limits: usable when these are the
    enabled constraints and the leg limits are the model's (the design settings are)."""
    from origami_haptics.workspace.fused import fused_constraints

    return fused_constraints(cfg["constraints"])


def _coarse_axes(cfg: dict[str, Any]) -> tuple[np.ndarray, tuple[int, ...]]:
    """Positions of the first (full-grid) level of :func:`coarse_to_fine` (same arithmetic as there) [m]."""
    lo = np.array([b[0] for b in cfg["bounds"]])
    hi = np.array([b[1] for b in cfg["bounds"]])
    s = cfg["coarse_step"]
    axes = [lo[k] + s * np.arange(int(round((hi[k] - lo[k]) / s)) + 1) for k in range(3)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    return np.stack([X, Y, Z], axis=-1).reshape(-1, 3), tuple(a.size for a in axes)


def _finish(space: "DesignSpace", row: dict[str, Any], model: "DeviceModel", cfg: dict[str, Any],
            coarse_ok: np.ndarray | None, fused: bool) -> dict[str, Any]:
    """Box search from the coarse level on, then the objectives over the box (fills ``row``)."""
    from origami_haptics.workspace.convergence import coarse_to_fine, theta_axis_for

    r = cfg["amplification"]
    tl = cfg["constraints"].theta_limits
    if fused and coarse_ok is None:  # the batched call failed: this design's own full-grid level, all θ tested
        coarse_ok = _coarse_ok([model], [cfg])[0]
    level = None
    for level in coarse_to_fine(model, cfg["step"], coarse_step=cfg["coarse_step"], theta_step=cfg["theta_step"],
                                bounds=cfg["bounds"], constraints=cfg["constraints"], rotation=cfg["rotation"],
                                verify_all=False, verify_faces=space.requirement.verify_faces,
                                pose_test=_until_first_failure(model, tl) if fused else None, coarse_ok=coarse_ok):
        pass
    box = None if level is None else level.box
    if box is None:
        row["status"] = DesignStatus.NO_BOX.value
        row["reason"] = f"no position reaches every tactor θ in ±{space.requirement.rotation_deg:g}°"
        return row
    if min(box.dims) <= 0:
        row["status"] = DesignStatus.NO_BOX.value
        row["reason"] = (f"the constant-orientation set is thinner than one {level.step * 1e3:g} mm grid step along "
                         "some axis (a box of zero volume)")
        return row
    th = theta_axis_for(cfg["rotation"], cfg["constraints"], cfg["theta_step"]).axis("theta")
    over_box = _box_objectives_fused if fused else _box_objectives
    obj = over_box(model, _box_points(box, level.step), th, cfg, space.requirement.friction)
    if obj is None:
        row["status"] = DesignStatus.NO_BOX.value
        row["reason"] = "the box's grid poses do not pass (box shrunk off the grid)"
        return row
    f, worst, speed = obj
    d = box.dims
    row.update({
        "box_volume": box.volume, "box_x": d[0], "box_y": d[1], "box_z": d[2],
        "min_shear": float(np.min(f[:, 0:4])), "min_normal": float(np.min(f[:, 4:6])),
        "min_force_any": float(np.min(f[:, 8])), "min_torque": float(np.min(f[:, 6:8])) / r,
        "worst_condition": worst, "min_speed": speed,
    })
    row.update({f"box_{s}_{a}": float(v) for s, c in (("low", box.low), ("high", box.high)) for a, v in zip("xyz", c)})
    jc = np.abs(np.array(model.geometry.joint_centres)[:, :2])
    row["base_size"] = 2.0 * (float(jc.max()) + model.geometry.arm_length)
    row["height"] = -float(box.low[2])
    try:
        row["reflected_mass"], row["reflected_inertia"] = _reflected(model, np.array([*box.centre, 0.0]), r)
    except Exception as exc:  # noqa: BLE001 - a singular Jacobian at the centre is a result, not a crash
        row["reason"] = f"reflected inertia not available at the box centre: {exc}"
    return row


def _until_first_failure(model: "DeviceModel", theta_limits: tuple[float, float]) -> Any:
    """The fine levels' pose test with early exits (:class:`workspace.convergence.FusedReachTest`), passed only with
    ``coarse_ok``: the full-grid level, whose 4-D connectivity needs every sample, is never tested here."""
    from origami_haptics.workspace.fused import FusedReachTest

    return FusedReachTest(model, theta_limits, early_exit=True)


#: Relative slack on the estimates of design/_bounds.py: far above their rounding (about κ · 1e-16 relative) and the
#: cyclic Jacobi's own error (up to about κ² · 1e-16, 1e-8 at κ = 1e4, measured: 6e-8 at κ = 8e4); boxes with a
#: bound of κ beyond _MAX_ESTIMATED_CONDITION take the reference path (the designs' boxes measured reach 1.3e3).
_ESTIMATE_SLACK = 1e-6
_MAX_ESTIMATED_CONDITION = 1e4


def _box_objectives_fused(model: "DeviceModel", pts: np.ndarray, th: np.ndarray, cfg: dict[str, Any],
                          friction: bool) -> tuple[np.ndarray, float, float] | None:
    """:func:`_box_objectives` with the same numbers (its rows of forces: only those of the poses that can hold a
    least force), for a design whose constraints the fused kernel tests.

    Every objective over the box is a worst value over its poses. Which poses pass: the fused reach kernel (equal to
    evaluate_poses' ``ok``, tests/test_design_batch.py). At every passing pose, the loop-closure system (A, B) and
    the four-bar ratio give cheap estimates of dp/dq, of the forces (the capability kernel on that estimate), of a
    bound of κ and of the speed's row norm (:mod:`origami_haptics.design._bounds`); the exact values, from the
    kernels evaluate_poses calls (dp/dq, capability, κ) and from :func:`_min_speed`, are then computed only at the
    poses whose estimate can be the worst. An estimate that is not finite (a singular pose) or a huge κ sends the
    box to the reference path.
    """
    from origami_haptics.design._bounds import estimate_from_system
    from origami_haptics.mechanism._ik_kernels import ik_into
    from origami_haptics.mechanism._jacobian_kernels import jacobian_into, system_into
    from origami_haptics.mechanism._singularity_kernels import condition_into
    from origami_haptics.mechanism._statics_kernels import capability_into
    from origami_haptics.mechanism._batch_ik import reach_many
    from origami_haptics.mechanism.compiled import compiled
    from origami_haptics.mechanism.fourbar import fourbar_state
    from origami_haptics.mechanism.statics import LIMIT_NAMES, leg_torque_limits_from_rate

    c = cfg["constraints"]
    ok = reach_many([model], pts, [th], [c.theta_limits])[0, :, : th.size].ravel()
    if not ok.any():
        return None
    poses = np.ascontiguousarray(_grid_poses(pts, th)[ok])
    n = poses.shape[0]
    cm = compiled(model)
    q, st = np.empty((n, 4)), np.empty((n, 4), dtype=np.int8)
    ik_into(cm.geometry, poses, cm.ik_opts(False, True), q, st)
    _, rate, _ = fourbar_state(model, q)
    A, B = np.empty((n, 4, 4)), np.empty((n, 4))
    system_into(cm.geometry, poses, q, np.empty((n, 4)), A, B)
    scale = np.array([1.0, 1.0, 1.0, cfg["amplification"] * model.geometry.rotation_length])
    J, bound, est_n = np.empty((n, 4, 4)), np.empty(n), np.empty(n)
    estimate_from_system(A, B, scale, rate, J, bound, est_n)
    if not (np.all(np.isfinite(bound)) and np.all(np.isfinite(est_n)) and bound.max() < _MAX_ESTIMATED_CONDITION):
        return _box_objectives(model, pts, th, cfg, friction)
    tau = np.ascontiguousarray(leg_torque_limits_from_rate(model, rate, friction=friction)[
        (LIMIT_NAMES + ("combined",)).index(c.force_limit)])

    def exact(sel: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """dp/dq, forces (float32 values, as evaluate_poses stores them) and κ at the poses ``sel``."""
        m = sel.size
        Je = np.empty((m, 4, 4))
        jacobian_into(cm.geometry, np.ascontiguousarray(poses[sel]), np.ascontiguousarray(q[sel]), Je, np.empty(m))
        return Je, _forces(Je, np.ascontiguousarray(tau[sel])), _condition(Je, scale)

    est = np.ascontiguousarray(_forces(J, tau).T)  # columns as rows: the minima below run over whole rows
    least = [np.min(est[rows], axis=0) for rows in (slice(0, 4), slice(4, 6), slice(8, 9), slice(6, 8))]
    top = np.array([int(np.argmax(bound))])
    _, _, k_top = exact(top)  # κ where its bound is largest: no worse than the worst, so any pose bounded below it
    near = np.any([v <= v.min() * (1 + _ESTIMATE_SLACK) for v in least], axis=0) | (
        bound * (1 + _ESTIMATE_SLACK) >= k_top[0])
    near[top] = True  # in the κ candidates even if its own κ came out above its bound (it cannot, but it costs nothing)
    sel = np.flatnonzero(near)
    _, f, k = exact(sel)
    speed = _min_speed(model, poses[est_n >= est_n.max() * (1 - _ESTIMATE_SLACK)])
    return f, float(np.max(k.astype(np.float32))), speed


def _forces(J: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """FORCE_COLUMNS from dp/dq and the legs' torque limits (the capability kernel), rounded to float32 as
    evaluate_poses stores them, as float."""
    from origami_haptics.mechanism._statics_kernels import capability_into

    n = J.shape[0]
    dirs, tq, iso = np.empty((n, 6)), np.empty((n, 2)), np.empty(n)
    capability_into(J, tau, dirs, tq, iso)
    return np.column_stack([dirs, tq, iso]).astype(np.float32).astype(float)


def _condition(J: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """κ of diag(scale)·J for each J (the kernel evaluate_poses calls)."""
    from origami_haptics.mechanism._singularity_kernels import condition_into

    out = np.empty(J.shape[0])
    condition_into(np.ascontiguousarray(J), scale, out)
    return out


def evaluate_design(space: "DesignSpace", values: dict[str, float]) -> dict[str, Any]:
    """Evaluate one design of ``space`` (free-parameter ``values`` in SI units): :func:`evaluate_chunk` of one.

    Parameters
    ----------
    space : DesignSpace
        The space the design belongs to.
    values : dict of str to float
        {name: value} of the free parameters, in their SI units.

    Returns
    -------
    dict
        ``design_id``, ``status`` (a :class:`DesignStatus` value), ``reason`` (empty when ok), the parameter values
        (prefixed ``p:``), every objective of :data:`OBJECTIVES` (NaN when infeasible), the box corners
        ``box_low_x`` … ``box_high_z`` [m], the home pose z [m] and ``seconds`` (wall-clock of the evaluation).
    """
    return evaluate_chunk(space, [values])[0]


def evaluate_chunk(space: "DesignSpace", designs: list[dict[str, float]], *, batched: bool = True) -> list[dict[str, Any]]:
    """Evaluate a list of designs (one task of a sweep); the first, full-grid level of every design's box search
    is one compiled call over all the chunk's designs (:func:`origami_haptics.mechanism._batch_ik.reach_many`).

    Parameters
    ----------
    space : DesignSpace
        The space the designs belong to.
    designs : list of dict of str to float
        {name: value} of each design's free parameters, in their SI units.
    batched : bool
        Use the batched, fused reach kernel for the box search (default). False runs the reference path, design by
        design through :func:`~origami_haptics.workspace.poses.evaluate_poses` (same rows; for tests and the
        benchmark's "before").

    Returns
    -------
    list of dict
        One row of :func:`evaluate_design` per design, in order (``seconds``: the design's own wall-clock plus its
        share of the batched call).
    """
    rows, live = [], []
    for v in designs:
        t0 = time.perf_counter()
        try:
            row, prep = _prepare(space, v)
        except Exception as exc:  # noqa: BLE001 - a design that cannot be evaluated is a result, not a failed task
            row, prep = _failed(_blank_row(v), exc), None
        row["seconds"] = time.perf_counter() - t0
        rows.append(row)
        if prep is not None:
            live.append((row, *prep, _fused_ok(prep[1]) and batched))
    fused = [x for x in live if x[3]]
    coarse: dict[int, np.ndarray] = {}
    try:
        _coarse_level(fused, coarse)
    except Exception:  # noqa: BLE001 - one design broke the batched call: each design searches its own grid below
        coarse.clear()
    for row, model, cfg, fast in live:
        t0 = time.perf_counter()
        try:
            _finish(space, row, model, cfg, coarse.get(id(row)), fast)
        except Exception as exc:  # noqa: BLE001 - as above: the row says what raised, the sweep goes on
            _failed(row, exc)
        row["seconds"] += time.perf_counter() - t0
    return rows


def _failed(row: dict[str, Any], exc: BaseException) -> dict[str, Any]:
    """Mark ``row`` infeasible because its evaluation raised ``exc`` (objectives back to NaN)."""
    row.update({k: math.nan for k in OBJECTIVES})
    row.update({f"box_{s}_{a}": math.nan for s in ("low", "high") for a in "xyz"})
    row["status"] = DesignStatus.ERROR.value
    row["reason"] = f"evaluation raised {type(exc).__name__}: {exc}"[:500]
    return row


def _coarse_level(fused: list, coarse: dict[int, np.ndarray]) -> None:
    """The first, full-grid level of every fused design's box search in one batched call (into ``coarse``)."""
    if fused:
        t0 = time.perf_counter()
        oks = _coarse_ok([m for _, m, _, _ in fused], [c for _, _, c, _ in fused])
        share = (time.perf_counter() - t0) / len(fused)
        for (row, _, _, _), o in zip(fused, oks):
            coarse[id(row)] = o
            row["seconds"] += share


def _coarse_ok(models: list, cfgs: list[dict[str, Any]]) -> list[np.ndarray]:
    """The fused reach test on the first level's full grid for each design (one call), each (nx, ny, nz, nθ)."""
    from origami_haptics.mechanism._batch_ik import reach_many
    from origami_haptics.workspace.convergence import theta_axis_for

    pts, shape = _coarse_axes(cfgs[0])  # the requirement (bounds, coarse step) is the space's: one grid
    ths = [theta_axis_for(c["rotation"], c["constraints"], c["theta_step"]).axis("theta") for c in cfgs]
    ok = reach_many(models, pts, ths, [c["constraints"].theta_limits for c in cfgs])
    return [o[:, : th.size].reshape(shape + (th.size,)) for o, th in zip(ok, ths)]
