"""Multi-objective optimisation of a design space with pymoo's NSGA-II, each generation evaluated on Dask.

pymoo's ask-and-tell interface hands out a population; :class:`~origami_haptics.design.sweep.DesignRunner`
evaluates it (designs already in the results folder are read back, so an interrupted optimisation re-runs the
finished generations from the store at no cost and resumes where it stopped, given the same seed) and the
objectives and constraints are told back. Objectives are the space's ``objectives`` (a "-" prefix maximises);
constraints are the requirement's thresholds (shear, normal force, torque over the box). An infeasible design
(no assembly, no box, ...) gets a constraint violation of 1e3 and objectives of 1e30, so NSGA-II ranks it
behind every design that evaluated.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from origami_haptics.design.evaluate import DesignStatus
from origami_haptics.design.sweep import DesignRunner, ResultStore, SweepSummary
from origami_haptics.errors import InputError

if TYPE_CHECKING:
    from origami_haptics.design.space import DesignSpace

__all__ = ["OptimiseSummary", "run_optimise", "objectives_and_constraints"]

_BIG = 1e30
_NG = 7  # constraints: shear, normal, torque, speed, box side, footprint, height


def objectives_and_constraints(space: "DesignSpace", rows: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    """(F, G) for pymoo: F to minimise, G ≤ 0 where a threshold is met.

    Parameters
    ----------
    space : DesignSpace
        The space (its ``objectives`` and requirement thresholds).
    rows : list of dict
        Result rows of :func:`~origami_haptics.design.evaluate.evaluate_design`.

    Returns
    -------
    F : numpy.ndarray, shape (n, len(space.objectives))
        Objectives in the units of ``OBJECTIVES`` (SI), negated for a "-" objective; 1e30 where the design did not
        evaluate or the value is not finite.
    G : numpy.ndarray, shape (n, 7)
        Threshold minus value for shear [N], normal force [N], torque [N·mm] and speed [mm/s] (the speed only when
        the requirement sets one), the box's least side [mm]; value minus limit of the footprint and the height
        [mm] (0 where no limit is set); 1e3 where not evaluated.
    """
    req = space.requirement
    F = np.full((len(rows), len(space.objectives)), _BIG)
    G = np.full((len(rows), _NG), 1e3)
    for i, r in enumerate(rows):
        if r["status"] != DesignStatus.OK.value:
            continue
        F[i] = [(-r[o[1:]] if o.startswith("-") else r[o]) for o in space.objectives]
        speed = req.min_speed_mm_s - r.get("min_speed", np.nan) * 1e3 if req.min_speed_mm_s > 0 else 0.0
        side = req.min_box_side_mm - min(r["box_x"], r["box_y"], r["box_z"]) * 1e3 if req.min_box_side_mm > 0 else 0.0
        base = r["base_size"] * 1e3 - req.max_base_mm if np.isfinite(req.max_base_mm) else 0.0
        height = r["height"] * 1e3 - req.max_height_mm if np.isfinite(req.max_height_mm) else 0.0
        G[i] = [req.min_shear_N - r["min_shear"], req.min_normal_N - r["min_normal"],
                req.min_torque_Nmm - r["min_torque"] * 1e3, speed, side, base, height]
    F[~np.isfinite(F)] = _BIG
    G[~np.isfinite(G)] = 1e3
    return F, G


@dataclass(frozen=True)
class OptimiseSummary:
    """Generations run, designs evaluated (new) and skipped (found in the store), wall-clock [s].

    Attributes
    ----------
    generations : int
        Generations run.
    evaluated, skipped : int
        Designs evaluated in this run, and designs read back from the store (the paper's design included).
    seconds : float
        Wall-clock time of the run [s].
    front_size : int
        Designs in pymoo's final result (its non-dominated set).
    """

    generations: int
    evaluated: int
    skipped: int
    seconds: float
    front_size: int

    def to_dict(self) -> dict[str, Any]:
        """The summary as plain data.

        Returns
        -------
        dict
            The five fields by name (``seconds`` [s], the others counts).
        """
        return {"generations": self.generations, "evaluated": self.evaluated, "skipped": self.skipped,
                "seconds": self.seconds, "front_size": self.front_size}


def run_optimise(space: "DesignSpace", out: str | Path, *, generations: int = 20, population: int = 40,
                 seed: int = 0, **runner_kw: Any) -> OptimiseSummary:
    """NSGA-II over ``space`` for ``generations`` generations of ``population`` designs; rows go to ``out``.

    The paper's design is evaluated first (so that every results folder holds it). Keyword arguments go to
    :class:`~origami_haptics.design.sweep.DesignRunner`.

    Parameters
    ----------
    space : DesignSpace
        The space to optimise (bounds, objectives, thresholds).
    out : str or Path
        Results folder (a :class:`~origami_haptics.design.sweep.ResultStore`; reused rows are not re-evaluated).
    generations : int
        Number of generations (≥ 1).
    population : int
        Designs per generation (≥ 4).
    seed : int
        Seed of NSGA-II (the same seed resumes an interrupted run).
    **runner_kw
        Keyword arguments of :class:`~origami_haptics.design.sweep.DesignRunner`.

    Returns
    -------
    OptimiseSummary
        What the run did.

    Raises
    ------
    ValueError
        ``generations`` or ``population`` not an integer in range.
    """
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.evaluator import Evaluator
    from pymoo.core.problem import Problem
    from pymoo.problems.static import StaticProblem

    for name, v, lo in (("generations", generations, 1), ("population", population, 4)):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise InputError(f"{name} must be an integer >= {lo}, got {v!r}")
    lo, hi = space.bounds()
    problem = Problem(n_var=lo.size, n_obj=len(space.objectives), n_ieq_constr=_NG, xl=lo, xu=hi)
    algorithm = NSGA2(pop_size=population)
    algorithm.setup(problem, termination=("n_gen", generations), seed=seed, verbose=False)
    runner = DesignRunner(space, None, **runner_kw)  # type: ignore[arg-type] - checks the options before any file
    runner.store = ResultStore(out, space)
    evaluated = skipped = gens = 0
    import time

    t0 = time.perf_counter()
    with runner:
        _, s0 = runner.evaluate([space.paper_values()], desc="paper design")
        evaluated += s0.evaluated
        skipped += s0.skipped
        while algorithm.has_next():
            pop = algorithm.ask()
            X = pop.get("X")
            rows, s = runner.evaluate([space.values(x) for x in X], desc=f"generation {gens + 1}/{generations}")
            summary: SweepSummary = s
            evaluated += summary.evaluated
            skipped += summary.skipped
            F, G = objectives_and_constraints(space, rows)
            Evaluator().eval(StaticProblem(problem, F=F, G=G), pop)
            algorithm.tell(infills=pop)
            gens += 1
    res = algorithm.result()
    front = 0 if res.F is None else int(np.atleast_2d(res.F).shape[0])
    return OptimiseSummary(generations=gens, evaluated=evaluated, skipped=skipped,
                           seconds=time.perf_counter() - t0, front_size=front)
