"""Reading a results folder: feasibility against the requirement, the Pareto front, the best designs, and each best
design written as a device model TOML that ``ohd run --model`` and ``ohd reproduce --model`` accept.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from origami_haptics.design.evaluate import OBJECTIVES, DesignStatus
from origami_haptics.design.space import (
    DesignSpace,
    Parameter,
    Requirement,
    Sampling,
)
from origami_haptics.design.front import best_model, objective_matrix, pareto_mask  # noqa: F401 - re-exported
from origami_haptics.errors import InputError

if TYPE_CHECKING:
    import pandas as pd

    from origami_haptics.model.params import DeviceModel

__all__ = ["Results", "load_results", "space_from_dict", "pareto_mask", "objective_matrix", "feasible_mask", "best_model",
           "write_best_models", "shortfall"]


def space_from_dict(data: dict[str, Any], base: "DeviceModel | None" = None) -> DesignSpace:
    """Inverse of :meth:`DesignSpace.to_dict` (the base model given separately).

    Parameters
    ----------
    data : dict
        A space as :meth:`DesignSpace.to_dict` writes it (``space.json`` of a results folder; SI units).
    base : DeviceModel, optional
        The base model (default: the default model).

    Returns
    -------
    DesignSpace
        The space.
    """
    from origami_haptics.model.params import default_model

    req = dict(data["requirement"])
    req["bounds_mm"] = tuple(tuple(b) for b in req["bounds_mm"])
    # folders written before the objectives were friction-aware hold frictionless figures
    req.setdefault("friction", False)
    params = tuple(Parameter(k, **{kk: vv for kk, vv in v.items() if vv is not None})
                   for k, v in data["parameters"].items())
    return DesignSpace(name=data["name"], parameters=params, requirement=Requirement(**req),
                       sampling=Sampling(**data["sampling"]), home=data["home"], objectives=tuple(data["objectives"]),
                       base=base or default_model(), source=data.get("source", ""))


def feasible_mask(df: "pd.DataFrame", req: Requirement) -> np.ndarray:
    """Designs that evaluated and meet the requirement's force and torque thresholds.

    Parameters
    ----------
    df : pandas.DataFrame
        Result rows (``min_shear``, ``min_normal`` [N] and ``min_torque`` [N·m] columns).
    req : Requirement
        The thresholds (``min_shear_N``, ``min_normal_N`` [N], ``min_torque_Nmm`` [N·mm], ``min_speed_mm_s``
        [mm/s]).

    Returns
    -------
    numpy.ndarray of bool, shape (len(df),)
        True where the status is ok and every threshold is met.
    """
    ok = (df["status"] == DesignStatus.OK.value).to_numpy().copy()
    with np.errstate(invalid="ignore"):
        ok &= df["min_shear"].to_numpy(dtype=float) >= req.min_shear_N
        ok &= df["min_normal"].to_numpy(dtype=float) >= req.min_normal_N
        ok &= df["min_torque"].to_numpy(dtype=float) * 1e3 >= req.min_torque_Nmm
        if req.min_speed_mm_s > 0:  # folders written before the speed objective have no such column: none passes
            speed = df["min_speed"].to_numpy(dtype=float) if "min_speed" in df else np.full(len(df), np.nan)
            ok &= speed * 1e3 >= req.min_speed_mm_s
        if req.min_box_side_mm > 0:
            side = np.min(df[["box_x", "box_y", "box_z"]].to_numpy(dtype=float), axis=1)
            ok &= side * 1e3 >= req.min_box_side_mm
        if math.isfinite(req.max_base_mm):
            ok &= df["base_size"].to_numpy(dtype=float) * 1e3 <= req.max_base_mm
        if math.isfinite(req.max_height_mm):
            ok &= df["height"].to_numpy(dtype=float) * 1e3 <= req.max_height_mm
    return ok


def shortfall(df: "pd.DataFrame", req: Requirement) -> np.ndarray:
    """How far each design misses the thresholds: the largest relative shortfall over them (0 when feasible, inf
    when it did not evaluate), to rank designs when none is feasible.

    Parameters
    ----------
    df : pandas.DataFrame
        Result rows.
    req : Requirement
        The thresholds.

    Returns
    -------
    numpy.ndarray, shape (len(df),)
        max over the thresholds of (threshold − value) / threshold, clipped at 0 (dimensionless).
    """
    pairs = [("min_shear", 1.0, req.min_shear_N, 1), ("min_normal", 1.0, req.min_normal_N, 1),
             ("min_torque", 1e3, req.min_torque_Nmm, 1), ("min_speed", 1e3, req.min_speed_mm_s, 1),
             ("base_size", 1e3, req.max_base_mm, -1), ("height", 1e3, req.max_height_mm, -1)]
    worst = np.zeros(len(df))
    with np.errstate(invalid="ignore", divide="ignore"):
        for col, scale, lim, sense in pairs:
            if col not in df or lim <= 0 or not math.isfinite(lim):
                continue
            v = df[col].to_numpy(dtype=float) * scale
            miss = (lim - v) / lim if sense > 0 else (v - lim) / lim
            worst = np.maximum(worst, np.where(np.isfinite(miss), miss, np.inf))
        if req.min_box_side_mm > 0:
            side = np.min(df[["box_x", "box_y", "box_z"]].to_numpy(dtype=float), axis=1) * 1e3
            worst = np.maximum(worst, np.nan_to_num((req.min_box_side_mm - side) / req.min_box_side_mm, nan=np.inf))
    worst[(df["status"] != DesignStatus.OK.value).to_numpy()] = np.inf
    return np.clip(worst, 0.0, None)


@dataclass(frozen=True)
class Results:
    """A results folder read back: every row, the space, which rows are feasible and on the Pareto front.

    Attributes
    ----------
    path : Path
        The results folder.
    space : DesignSpace
        The space of the folder (``space.json``, on ``base_model.toml`` when present).
    table : pandas.DataFrame
        One row per design (columns of :func:`~origami_haptics.design.evaluate.evaluate_design`, SI units).
    feasible : numpy.ndarray of bool, shape (len(table),)
        Evaluated and meeting the requirement's thresholds (:func:`feasible_mask`).
    front : numpy.ndarray of bool, shape (len(table),)
        On the Pareto front of the feasible designs in the space's objectives.
    paper_id : str
        ``design_id`` of the paper's design in this space.
    asked : int or None
        Designs the latest sweep into the folder asked for (None when not a sweep's folder): more than the rows
        means the results are partial.
    """

    path: Path
    space: DesignSpace
    table: "pd.DataFrame"
    feasible: np.ndarray
    front: np.ndarray
    paper_id: str
    asked: int | None = None

    def plot(self) -> dict:
        """The Pareto front and the parallel coordinates (:mod:`design.plots`).

        Returns
        -------
        dict of str to matplotlib.figure.Figure
            ``"pareto"`` and ``"parallel"``.
        """
        from origami_haptics.design.plots import plot_parallel, plot_pareto

        return {"pareto": plot_pareto(self), "parallel": plot_parallel(self)}

    def save_figures(self, out: str | Path, k: int = 3, workspaces: bool = True, reference: dict | None = None,
                     reference_label: str = "", axes: tuple[str, str] = ("base_size", "box_volume")) -> list[Path]:
        """Write the figures, and the ``k`` best designs' workspace figures, into ``out``
        (:func:`design.plots.save_design_figures`).

        Parameters
        ----------
        out : str or Path
            Output folder (created if missing).
        k : int
            Number of best designs.
        workspaces : bool
            Also run each best design's workspace analysis and save its figures.
        reference : dict, optional
            A further result row marked on the Pareto plot.
        reference_label : str
            Its legend label.
        axes : (str, str)
            Objectives of the Pareto plot's x and y axes.

        Returns
        -------
        list of Path
            The files written.
        """
        from origami_haptics.design.plots import save_design_figures

        return save_design_figures(self, out, k, workspaces=workspaces, reference=reference,
                                   reference_label=reference_label, axes=axes)

    def to_dict(self) -> dict[str, Any]:
        """The same as :meth:`summary` (JSON-ready).

        Returns
        -------
        dict
            Designs, status counts, feasible and front counts, the best designs.
        """
        return self.summary()

    def best(self, k: int = 3) -> list[dict[str, Any]]:
        """Up to ``k`` front designs: the best of each objective in turn (no repeats), then the rest of the front.

        Parameters
        ----------
        k : int
            Most designs returned (≥ 1).

        Returns
        -------
        list of dict
            Result rows (SI units); empty when the front is.
        """
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise InputError(f"number of best designs must be a positive integer, got {k!r}")
        idx = np.flatnonzero(self.front)
        if idx.size == 0:
            return self.nearest(k)
        F = objective_matrix(self.table.iloc[idx], self.space.objectives)
        order: list[int] = []
        for j in range(F.shape[1]):
            for i in np.argsort(F[:, j], kind="stable"):
                if int(idx[i]) not in order:
                    order.append(int(idx[i]))
                    break
        order += [int(i) for i in idx if int(i) not in order]
        return [self.table.iloc[i].to_dict() for i in order[:k]]

    def nearest(self, k: int = 3) -> list[dict[str, Any]]:
        """When no design is feasible: the ``k`` evaluated designs that miss the thresholds least
        (:func:`shortfall`), each with ``shortfall`` added; empty when none evaluated.

        Parameters
        ----------
        k : int
            Most designs returned.

        Returns
        -------
        list of dict
        """
        miss = shortfall(self.table, self.space.requirement)
        order = [int(i) for i in np.argsort(miss, kind="stable") if np.isfinite(miss[i])][:k]
        return [{**self.table.iloc[i].to_dict(), "shortfall": float(miss[i])} for i in order]

    def paper_row(self) -> dict[str, Any] | None:
        """The row of the paper's design.

        Returns
        -------
        dict or None
            Its result row (SI units), or None when the table lacks it.
        """
        sel = self.table[self.table["design_id"] == self.paper_id]
        return None if sel.empty else sel.iloc[0].to_dict()

    def summary(self) -> dict[str, Any]:
        """Counts of the folder.

        Returns
        -------
        dict
            ``designs``, ``status`` ({status: count}), ``feasible`` and ``pareto_front`` (counts), ``objectives``
            (names).
        """
        st = self.table["status"].value_counts().to_dict() if len(self.table) else {}
        asked = self.asked
        return {"designs": int(len(self.table)), "status": {str(k): int(v) for k, v in st.items()},
                "feasible": int(self.feasible.sum()), "pareto_front": int(self.front.sum()),
                "objectives": list(self.space.objectives), "asked": asked,
                "partial": asked is not None and len(self.table) < asked}


def load_results(path: str | Path, *, thresholds: dict[str, float] | None = None,
                 objectives: tuple[str, ...] | None = None) -> Results:
    """Read a results folder written by ``ohd design sweep`` or ``optimise``; thresholds and objectives are a view
    over the stored numbers, so other ones can be applied here without evaluating anything again.

    Parameters
    ----------
    path : str or Path
        The results folder.
    thresholds : dict of str to float, optional
        Requirement fields to replace (``min_shear_N``, ``max_base_mm``, ...; their units in the names).
    objectives : tuple of str, optional
        Objectives of the Pareto front instead of the folder's ("-" prefix to maximise).

    Returns
    -------
    Results
        Its rows, space, feasible designs and Pareto front.

    Raises
    ------
    ValueError
        Not a results folder (no ``space.json``) or no rows.
    """
    from origami_haptics.design.space import design_id
    from origami_haptics.design.sweep import ResultStore
    from origami_haptics.mechanism.compiled import load_model

    p = Path(path)
    meta = p / "space.json"
    if not meta.is_file():
        raise InputError(f"{p} is not a design results folder (no space.json)")
    base_file = p / "base_model.toml"
    meta_data = json.loads(meta.read_text(encoding="utf-8"))
    space = space_from_dict(meta_data, load_model(base_file) if base_file.is_file() else None)
    import dataclasses

    bad = sorted(k for k in (thresholds or {}) if not k.startswith(("min_", "max_")))
    if bad:
        raise InputError(f"only thresholds (min_*, max_*) can be changed when reading results, not {bad}")
    try:
        space = dataclasses.replace(space, requirement=dataclasses.replace(space.requirement, **(thresholds or {})),
                                    objectives=tuple(objectives) if objectives else space.objectives)
    except TypeError as exc:
        raise InputError(f"unknown threshold: {exc}") from None
    df = ResultStore(p).load()
    if df.empty:
        raise InputError(f"{p} holds no results yet")
    feas = feasible_mask(df, space.requirement)
    front = np.zeros(len(df), dtype=bool)
    if feas.any():
        front[np.flatnonzero(feas)[pareto_mask(objective_matrix(df[feas], space.objectives))]] = True
    return Results(path=p, space=space, table=df, feasible=feas, front=front, paper_id=design_id(space.paper_values()),
                   asked=meta_data.get("asked"))


def write_best_models(results: Results, out: str | Path, k: int = 3) -> list[Path]:
    """Write the ``k`` best designs (:meth:`Results.best`; the nearest to the thresholds when none is feasible) as
    rounded model TOML files with their provenance (:func:`origami_haptics.design.export.export_design`).

    Parameters
    ----------
    results : Results
        The results folder read back.
    out : str or Path
        Output folder (created if missing).
    k : int
        Number of best designs.

    Returns
    -------
    list of Path
        The model TOML files written.
    """
    from origami_haptics.design.export import export_design

    return [export_design(results, row, out) for row in results.best(k) if row["status"] == DesignStatus.OK.value]
