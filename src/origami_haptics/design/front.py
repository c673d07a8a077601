"""The pieces of a results table that plotting needs too: objectives as a matrix to minimise, the Pareto mask, and a
result row's device model. Apart from :mod:`design.results` so that its figures (:mod:`design.plots`, reached through
``Results.plot()``) need not import the results class back."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from origami_haptics.design.objectives import DesignStatus

if TYPE_CHECKING:
    import pandas as pd

    from origami_haptics.design.space import DesignSpace
    from origami_haptics.model.params import DeviceModel

__all__ = ["objective_matrix", "pareto_mask", "best_model"]


def objective_matrix(df: "pd.DataFrame", objectives: tuple[str, ...]) -> np.ndarray:
    """Objectives as a matrix to minimise (a "-" prefix flips the sign), shape (rows, objectives).

    Parameters
    ----------
    df : pandas.DataFrame
        Result rows (columns of :func:`~origami_haptics.design.evaluate.evaluate_design`).
    objectives : tuple of str
        Objective names, "-" prefixed to maximise.

    Returns
    -------
    numpy.ndarray, shape (len(df), len(objectives))
        Values in the units of ``OBJECTIVES`` (SI), negated for a "-" objective.
    """
    cols = []
    for o in objectives:
        v = df[o.lstrip("-")].to_numpy(dtype=float)
        cols.append(-v if o.startswith("-") else v)
    return np.column_stack(cols) if cols else np.zeros((len(df), 0))


def pareto_mask(F: np.ndarray) -> np.ndarray:
    """Rows of ``F`` (to minimise) that no other row dominates (pymoo's non-dominated sorting).

    Parameters
    ----------
    F : numpy.ndarray, shape (n, m)
        Objectives to minimise (any unit per column).

    Returns
    -------
    numpy.ndarray of bool, shape (n,)
        True on the first non-dominated front.
    """
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    mask = np.zeros(F.shape[0], dtype=bool)
    if F.shape[0]:
        mask[NonDominatedSorting().do(F, only_non_dominated_front=True)] = True
    return mask


def best_model(space: "DesignSpace", row: dict[str, Any]) -> tuple["DeviceModel", dict[str, float]]:
    """The device model of a result row, with the home pose placed as in the evaluation and the neutral pose at
    the centre of its box (θ = 0); and the design-only values (amplification, θ limit).

    Parameters
    ----------
    space : DesignSpace
        The space of the row.
    row : dict
        A result row: ``p:`` parameter columns [SI], ``status`` and the box corners ``box_low_x`` … [m].

    Returns
    -------
    model : DeviceModel
        The checked model.
    extra : dict of str to float
        Design-only values: rotation amplification (dimensionless), θ limit [rad], joint offset [m].
    """
    import dataclasses

    from origami_haptics.design.evaluate import _place_home, compile_design
    from origami_haptics.design.space import apply_design
    from origami_haptics.mechanism.compiled import check_model

    values = {k[2:]: float(v) for k, v in row.items() if k.startswith("p:") and not (isinstance(v, float) and math.isnan(v))}
    model, extra = apply_design(space, values)
    if space.home == "auto":
        model = _place_home(model)
    model = compile_design(model)
    if row.get("status") == DesignStatus.OK.value:
        centre = tuple((row[f"box_low_{a}"] + row[f"box_high_{a}"]) / 2 for a in "xyz")
        model = dataclasses.replace(model, limits=dataclasses.replace(model.limits, neutral_pose=(*centre, 0.0)))
    return check_model(model), extra
