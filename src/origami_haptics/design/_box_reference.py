"""The reference computation of the objectives over a design's box (through
:func:`~origami_haptics.workspace.poses.evaluate_poses`, the path ``evaluate_chunk(..., batched=False)`` takes and the
fast path of :mod:`origami_haptics.design.evaluate` must equal), the box's grid poses, the least speed and the
reflected inertia. Split from :mod:`origami_haptics.design.evaluate` (which imports every name)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__: list[str] = []  # private helpers of design.evaluate only


def _box_points(box, step: float) -> np.ndarray:  # noqa: ANN001
    """The grid positions inside ``box`` at ``step``, shape (n, 3) [m]."""
    axes = [np.arange(lo, hi + step * 1e-6, step) for lo, hi in zip(box.low, box.high)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    return np.stack([X, Y, Z], axis=-1).reshape(-1, 3)


def _grid_poses(pts: np.ndarray, thetas: np.ndarray) -> np.ndarray:
    """Every position × every θ, position-major (the order of reach_many's (position, θ) result raveled)."""
    return np.concatenate([np.repeat(pts, thetas.size, axis=0), np.tile(thetas, pts.shape[0])[:, None]], axis=1)


def _reflected(model: "DeviceModel", pose: np.ndarray, r: float) -> tuple[float, float]:
    """Task-space inertia at ``pose`` with the mass model of :mod:`origami_haptics.sim.plant` (legs, rotor through
    the gearhead, plate): Λ = Jψ⁻ᵀ diag(J_leg/(dψ/dq)² + N² J_rotor) Jψ⁻¹ + diag(m, m, m, I)."""
    from origami_haptics.mechanism.fourbar import motor_angle_rate
    from origami_haptics.mechanism.kinematics import ik, jacobian_motor

    q = ik(model, pose)
    Jpsi = jacobian_motor(model, pose, q)
    rate = motor_angle_rate(model, q)
    m_psi = np.diag(model.mechanism.leg_inertia / rate**2 + model.gearhead.ratio**2 * model.motor.rotor_inertia)
    Jinv = np.linalg.inv(Jpsi)
    lam = Jinv.T @ m_psi @ Jinv
    lam += np.diag([model.mechanism.plate_mass] * 3 + [model.mechanism.plate_inertia])
    return float(np.linalg.eigvalsh(lam[:3, :3])[-1]), float(lam[3, 3] / r**2)


def _box_objectives(model: "DeviceModel", pts: np.ndarray, th: np.ndarray, cfg: dict[str, Any],
                    friction: bool) -> tuple[np.ndarray, float, float] | None:
    """Forces (FORCE_COLUMNS, float32 values as float), the worst condition number and the least speed [m/s] over
    the passing poses of positions ``pts`` × ``th`` (the reference path, through evaluate_poses); None if none
    passes."""
    from origami_haptics.workspace.poses import evaluate_poses

    ev = evaluate_poses(model, _grid_poses(pts, th), cfg["constraints"], rotation_scale=cfg["amplification"],
                        friction=friction)
    if not ev.ok.any():
        return None
    return ev.forces[ev.ok].astype(float), float(np.max(ev.condition[ev.ok])), _min_speed(model, ev.poses[ev.ok])


def _min_speed(model: "DeviceModel", poses: np.ndarray) -> float:
    """Smallest over ``poses`` of the translational tactor speed reachable in every direction [m/s] with each
    gearhead output at most ω0/N (the motor's no-load speed through the gear, docs/device-facts.md ``mot.n0``,
    ``gh.N``): ψ̇ = Jψ⁻¹ ṗ, so along a unit u with θ̇ = 0 the speed is ω0/N / max_k |Jψ⁻¹[k, :3]·u|, and in every
    direction ω0/N / max_k ‖Jψ⁻¹[k, :3]‖ (the kinematic dual of the isotropic force min_k τ_k / ‖J[:3, k]‖)."""
    from origami_haptics.mechanism.kinematics import jacobian_motor

    try:
        inv = np.linalg.inv(jacobian_motor(model, poses))
    except np.linalg.LinAlgError:
        return 0.0  # dp/dψ singular at some pose of the box: a direction the tactor cannot move in at all
    if not np.all(np.isfinite(inv)):
        return 0.0
    w_out = model.motor.no_load_speed / model.gearhead.ratio
    return float(w_out / np.max(np.linalg.norm(inv[:, :, :3], axis=2)))
