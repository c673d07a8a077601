"""One trial of the discrimination task on the one haptic pipeline (direct wrench commands, no world).

The wrench of a trial: the base wrench ramps in over ``ramp`` (raised cosine), ``settle`` seconds pass, the cue
(``level`` × sign on the cue's component) ramps in over ``ramp``, stays ``duration``, ramps out over ``ramp``,
``settle`` seconds pass and the base ramps out. The pipeline masks the condition's DoFs before its clip rule. The
DELIVERED cue, which the simulated observer judges, is the cue component of the wrench the simulated fingerpad
receives averaged over the plateau, less its average over the settle before the cue: what reached the finger, after
the mask, the clip, the skin model, the PID and the plant. On a device ticked in real time (:mod:`study.live`) the
same profile (:func:`trial_wrench`) is played by the device's loop, and the finger's wrench is the skin model's
estimate from the encoders (a real device has no force sensor).
"""

from __future__ import annotations

import math

import numpy as np

from origami_haptics.study.spec import DOFS, Discrimination
from origami_haptics.study.ticks import Guard, TickLog

__all__ = ["trial_profile", "trial_wrench", "delivered_cue", "run_discrimination_trial"]


def _rise(u: np.ndarray) -> np.ndarray:
    """Raised cosine 0 → 1 over u in [0, 1]."""
    u = np.clip(u, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(math.pi * u)


def trial_profile(task: Discrimination, rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The base gain, the cue gain (0..1) per tick, and the plateau and baseline masks of a trial at ``rate`` [Hz].

    Parameters
    ----------
    task : spec.Discrimination
        Its ``ramp``, ``settle`` and ``duration`` [s] set the profile.
    rate : float [Hz]
        The pipeline's tick rate; n = ceil((4 ramp + 2 settle + duration) · rate) ticks.

    Returns
    -------
    base, cue : numpy.ndarray, shape (n,)
    plateau, baseline : numpy.ndarray of bool, shape (n,)
    """
    r, s, d = task.ramp, task.settle, task.duration
    total = 4 * r + 2 * s + d
    t = np.arange(1, int(math.ceil(total * rate)) + 1) / rate
    c0 = r + s
    if r > 0:
        base = _rise(t / r) * (1.0 - _rise((t - (total - r)) / r))
        cue = _rise((t - c0) / r) * (1.0 - _rise((t - (c0 + r + d)) / r))
    else:
        base = ((t > 0) & (t <= total)).astype(float)
        cue = ((t > c0) & (t <= c0 + d)).astype(float)
    plateau = (t > c0 + r) & (t <= c0 + r + d)
    baseline = (t > r) & (t <= c0)
    return base, cue, plateau, baseline


def trial_wrench(task: Discrimination, level: float, sign: int, rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The wrench commanded on each tick of a trial: the base wrench on its gain plus the signed cue on its gain.

    Parameters
    ----------
    task : Discrimination
    level : float
        Cue magnitude [N or N·m].
    sign : int
        +1 or −1.
    rate : float [Hz]
        The pipeline's tick rate.

    Returns
    -------
    wrench : numpy.ndarray, shape (n, 4)
        [N, N, N, N·m] per tick.
    plateau, baseline : numpy.ndarray of bool, shape (n,)
        The cue's plateau and the settle before it (:func:`trial_profile`).
    """
    base_g, cue_g, plateau, baseline = trial_profile(task, rate)
    e = np.zeros(4)
    e[DOFS.index(task.cue)] = sign * level
    return np.outer(base_g, np.array(task.base_wrench, dtype=float)) + np.outer(cue_g, e), plateau, baseline


def delivered_cue(task: Discrimination, pad: np.ndarray, plateau: np.ndarray, baseline: np.ndarray) -> float:
    """The delivered signed cue (module docstring): the cue component of the finger's wrench averaged over the
    plateau, less its average over the settle before the cue.

    Parameters
    ----------
    task : Discrimination
    pad : numpy.ndarray, shape (n, 4)
        Wrench on the finger per tick [N, N, N, N·m].
    plateau, baseline : numpy.ndarray of bool, shape (n,)

    Returns
    -------
    float
        [N or N·m].
    """
    k = DOFS.index(task.cue)
    return float(pad[plateau, k].mean() - pad[baseline, k].mean())


def run_discrimination_trial(pipe: object, task: Discrimination, level: float, sign: int, guard: Guard,
                             log: TickLog) -> float:
    """Run one trial on ``pipe`` (enabled, its mask the condition's) in simulated time and return the delivered
    signed cue.

    Parameters
    ----------
    pipe : control.haptic.HapticPipeline
        On a simulated backend (the delivered cue is its fingerpad's).
    task : Discrimination
    level : float
        Cue magnitude [N or N·m].
    sign : int
        +1 or −1.
    guard : Guard
        The stop button, the heartbeat and the participant's limits, checked every tick.
    log : TickLog

    Returns
    -------
    float
        Delivered signed cue [N or N·m] (module docstring).
    """
    wrench, plateau, baseline = trial_wrench(task, level, sign, pipe.rate)
    pad = np.zeros((wrench.shape[0], 4))
    plant = pipe.backend.plant
    for i in range(wrench.shape[0]):
        if guard.fresh(pipe.t + pipe.period):  # a lapsed heartbeat: no refresh, the pipeline fades the force out
            pipe.command_wrench(wrench[i], lifetime=pipe.hold)
        rec = pipe.step()
        pad[i] = plant.fingerpad_wrench()
        log.add(rec, pad[i])  # logged first: the record of a tick that stops the run is kept
        guard.check(rec)
    return delivered_cue(task, pad, plateau, baseline)
