"""The incremental encoders on the motor shafts: angle ↔ counts, one owner of the formula (docs/device-facts.md §3).

An encoder of ``counts_per_turn`` counts per motor turn (quadrature: lines × 4 edges) behind a gearhead of ratio N
resolves 2π / (counts_per_turn · N) radians of gearhead output per count. The functions are compiled, so the
closed-loop kernel, the simulated plant, the compiled model's ``rad_per_count`` and the pipeline's sensing all use
this one formula.
"""

from __future__ import annotations

import math

from origami_haptics._util.jit import jit as _jit

__all__ = ["encoder_counts", "encoder_counts_into", "counts_to_output_angle"]


@_jit
def encoder_counts(motor_angle: float, counts_per_turn: int) -> int:
    """Quadrature counts for a motor-shaft angle [rad] measured from the zero (floor: a count changes on an edge).

    Parameters
    ----------
    motor_angle : float
        Motor-shaft angle from the zero [rad] (gearhead output angle × N).
    counts_per_turn : int
        Encoder counts per motor turn (dimensionless; 512 for 128 lines × 4 edges).

    Returns
    -------
    int
        Encoder counts (dimensionless).
    """
    return int(math.floor(motor_angle / (2.0 * math.pi) * counts_per_turn))


@_jit
def encoder_counts_into(output_angles, zero_angles, ratio: float, counts_per_turn: int, out) -> None:
    """:func:`encoder_counts` of several motors at once, from gearhead output angles: motor-shaft angle = ratio ×
    (output angle − its zero); one compiled call for the four motors of a tick.

    Parameters
    ----------
    output_angles, zero_angles : numpy.ndarray, shape (n,)
        Gearhead output angles and the angles at the encoders' zero [rad].
    ratio : float
        Gear ratio N (dimensionless).
    counts_per_turn : int
        Encoder counts per motor turn (dimensionless).
    out : numpy.ndarray of int64, shape (n,)
        Receives the counts (dimensionless).
    """
    for i in range(output_angles.shape[0]):
        out[i] = encoder_counts((output_angles[i] - zero_angles[i]) * ratio, counts_per_turn)


@_jit
def counts_to_output_angle(counts: int, counts_per_turn: int, ratio: float) -> float:
    """Gearhead output angle [rad] for encoder counts (counts × 2π / (counts_per_turn · N)).

    Parameters
    ----------
    counts : int
        Encoder counts (dimensionless).
    counts_per_turn : int
        Encoder counts per motor turn (dimensionless).
    ratio : float
        Gear ratio N (dimensionless).

    Returns
    -------
    float
        Gearhead output angle [rad].
    """
    return counts * 2.0 * math.pi / (counts_per_turn * ratio)
