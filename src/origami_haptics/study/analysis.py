"""Analysis of a study's data folders: ``ohd study analyse FOLDER…``.

Discrimination: per participant and condition, the psychometric function of :mod:`study.observer` (psignifit's
"norm" sigmoid, two-alternative, guess rate 1/2) fitted to the main trials' COMMANDED levels with psignifit
(Bayesian, its default priors; MAP estimate with the 95 % credible interval of the threshold from the marginal
posterior). Overdispersion (psignifit's η) is fixed at 0, a binomial observer, unless ``overdispersion=True``.
The transmission (delivered ÷ commanded cue, mean over trials) is reported beside each fit.

Group statistics (pingouin): a one-way repeated-measures ANOVA across conditions, one value per participant and
condition (participants with a missing cell are left out), which assumes normally distributed residuals and
sphericity; Mauchly's test and the Greenhouse–Geisser corrected p are reported with it, and Holm-corrected paired
t-tests between conditions. The same for each manipulation metric (participant means per condition).
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from origami_haptics.errors import StudyFileError
from origami_haptics.study.manipulation import MANIPULATION_METRICS
from origami_haptics.study.spec import cue_unit

__all__ = ["PsychometricFit", "GroupTest", "StudyAnalysis", "fit_psychometric", "load_trials", "analyse",
           "MANIPULATION_METRICS", "cue_unit"]

@dataclass(frozen=True)
class PsychometricFit:
    """One participant × condition fit (SI units of the cue: N or N·m).

    Attributes
    ----------
    participant, condition : str
    threshold : float
        Where the sigmoid is half way (P = 0.75 − λ/2).
    ci : tuple of float
        95 % credible interval of the threshold.
    width : float
        5 %–95 % range of the sigmoid.
    lapse : float
    n_trials : int
    data : list of (level, correct, total)
    transmission : float
        Mean delivered ÷ commanded cue (NaN if not recorded).
    censored : bool
        The interval reaches the largest level: the threshold is not within the levels tested.
    """

    participant: str
    condition: str
    threshold: float
    ci: tuple
    width: float
    lapse: float
    n_trials: int
    data: list
    transmission: float = math.nan
    censored: bool = False

    def covers(self, value: float) -> bool:
        """Whether the 95 % interval covers ``value``.

        Parameters
        ----------
        value : float
            A threshold [cue's SI unit, N or N·m], e.g. the simulated one.

        Returns
        -------
        bool
        """
        return self.ci[0] <= value <= self.ci[1]


@dataclass(frozen=True)
class GroupTest:
    """A repeated-measures ANOVA over conditions (module docstring) and its pairwise tests, as plain records.

    Attributes
    ----------
    dv : str
        The dependent variable: ``threshold`` or a manipulation metric's column.
    n_participants : int
        Participants with every condition (the ones tested).
    anova, pairwise : list of dict
        The ANOVA table (pingouin's, with Mauchly's test and the Greenhouse–Geisser p; statsmodels' F test when
        sphericity is not testable) and pingouin's Holm-corrected paired t-tests, as records.
    design : str
        The design and the test's assumptions, in words.
    """

    dv: str
    n_participants: int
    anova: list
    pairwise: list
    design: str = ("one within-participant factor (condition), one value per participant and condition; normal "
                   "residuals; sphericity tested (Mauchly), Greenhouse-Geisser corrected p")


@dataclass(frozen=True)
class StudyAnalysis:
    """Everything ``ohd study analyse`` computes; ``.plot()`` draws it, ``.write()`` writes the report.

    Attributes
    ----------
    study : str
        The study's name.
    kind : {"discrimination", "manipulation"}
    cue : str
        The discrimination cue (spec.DOFS); "" for manipulation.
    conditions : tuple of str
        Condition names.
    fits : tuple of PsychometricFit
        Per participant × condition (discrimination; else empty).
    metrics : list of dict
        Participant × condition means of the manipulation metrics (SI units; else empty).
    tests : tuple of GroupTest
    folders : tuple of pathlib.Path
        The session folders analysed.
    """

    study: str
    kind: str
    cue: str
    conditions: tuple
    fits: tuple = ()
    metrics: list = field(default_factory=list)
    tests: tuple = ()
    folders: tuple = ()

    def to_dict(self) -> dict:
        """Plain numbers for JSON (SI units; the report converts).

        Returns
        -------
        dict
            study, kind, cue, conditions, fits, manipulation (the metrics), tests and folders (as str).
        """
        return {"study": self.study, "kind": self.kind, "cue": self.cue, "conditions": list(self.conditions),
                "fits": [asdict(f) for f in self.fits], "manipulation": self.metrics,
                "tests": [asdict(t) for t in self.tests], "folders": [str(f) for f in self.folders]}

    def plot(self) -> list:
        """The figures (:mod:`study.plots`).

        Returns
        -------
        list of (str, matplotlib.figure.Figure)
            File stem and figure.
        """
        from origami_haptics.study.plots import plot_analysis

        return plot_analysis(self)

    def write(self, out: object) -> list[Path]:
        """Write ``results.json``, ``report.txt`` and the figures (PNG) into ``out``.

        Parameters
        ----------
        out : str or pathlib.Path
            The report's folder (made if missing).

        Returns
        -------
        list of pathlib.Path
            The files written (absolute).
        """
        from origami_haptics.study.report import write_report

        return write_report(self, Path(out))


@functools.cache
def _normal_sigmoid_class() -> type:
    """psignifit's "norm" sigmoid with its normal CDF, PDF and quantile taken from :mod:`scipy.special` directly.

    psignifit's own Gaussian goes through ``scipy.stats.norm``, whose argument checks and broadcasting cost ~0.3 ms a
    call; a fit makes thousands of scalar calls in its Nelder–Mead search, so a 10-level fit took 1.4 s on the CI
    machine and 0.45 s with this class. The arithmetic is the one ``scipy.stats.norm`` does (``ndtri(q)·scale + loc``,
    ``ndtr((x − loc)/scale)``, ``exp(−z²/2)/√(2π)/scale``; NaN where scale ≤ 0), so the fits are bit-identical
    (tests/test_study_recovery.py). Subclassing :class:`psignifit.sigmoids.Sigmoid` is psignifit's documented way
    to give it a sigmoid.
    """
    from psignifit import sigmoids
    from scipy import special

    class NormalSigmoid(sigmoids.Gaussian):
        def _ppf(self, x, loc=0, scale=1):
            scale = np.asarray(scale, dtype=float)
            return np.where(scale > 0, special.ndtri(np.asarray(x, dtype=float)) * scale + loc, np.nan)[()]

        def _cdf(self, x, loc=0, scale=1):
            scale = np.asarray(scale, dtype=float)
            return np.where(scale > 0, special.ndtr((np.asarray(x, dtype=float) - loc) / scale), np.nan)[()]

        def _pdf(self, x, loc=0, scale=1):
            scale = np.asarray(scale, dtype=float)
            z = (np.asarray(x, dtype=float) - loc) / scale
            return np.where(scale > 0, np.exp(-z**2 / 2.0) / np.sqrt(2 * np.pi) / scale, np.nan)[()]

    return NormalSigmoid


def fit_psychometric(levels: np.ndarray, correct: np.ndarray, *, overdispersion: bool = False,
                     sigmoid: object = None) -> dict:
    """Fit :mod:`study.observer`'s psychometric function to trials with psignifit.

    Parameters
    ----------
    levels : numpy.ndarray (n,)
        Cue magnitudes.
    correct : numpy.ndarray (n,) of bool
    overdispersion : bool
        Let psignifit fit η (else fixed at 0).
    sigmoid : str or psignifit.sigmoids.Sigmoid, optional
        What psignifit fits; by default psignifit's "norm" sigmoid computed without ``scipy.stats``' overhead
        (:func:`_normal_sigmoid_class`, the same numbers). Pass ``"norm"`` for psignifit's own.

    Returns
    -------
    dict
        threshold, ci (95 %), width, lapse, data ([level, correct, total] rows).
    """
    import psignifit

    lv = np.asarray(levels, dtype=float)
    ok = np.asarray(correct, dtype=bool)
    u = np.unique(lv)
    data = np.array([[v, ok[lv == v].sum(), (lv == v).sum()] for v in u], dtype=float)
    kw = {} if overdispersion else {"fixed_parameters": {"eta": 0.0}}
    if sigmoid is None:
        sigmoid = _normal_sigmoid_class()()  # a new one per fit: psignifit sets its PC and alpha in place
    res = psignifit.psignifit(data, sigmoid=sigmoid, experiment_type="2AFC", verbose=False, **kw)
    est = res.parameter_estimate_MAP
    lo, hi = res.confidence_intervals["threshold"]["0.95"]
    return {"threshold": float(est["threshold"]), "ci": (float(lo), float(hi)), "width": float(est["width"]),
            "lapse": float(est["lambda"]), "data": data.tolist()}


def load_trials(folders: list) -> tuple:
    """The trials of every session under ``folders`` (each a ``sub-…/ses-…`` folder or a folder above them).

    Parameters
    ----------
    folders : list of str or pathlib.Path

    Returns
    -------
    (pandas.DataFrame, list of dict, list of Path)
        All trials with ``participant`` and ``session`` columns, the sessions' ``session.json``, the folders.

    Raises
    ------
    StudyFileError
        No session found, or sessions of different studies.
    """
    import pandas as pd

    metas, frames, found = [], [], []
    for f in folders:
        f = Path(f)
        for m in sorted([f / "session.json"] if (f / "session.json").exists() else f.rglob("session.json")):
            meta = json.loads(m.read_text(encoding="utf-8"))
            tables = sorted(m.parent.glob("*_trials.parquet"))
            if not tables:
                continue
            df = pd.read_parquet(tables[0])
            df.insert(0, "session", meta["session"])
            df.insert(0, "participant", meta["participant"])
            frames.append(df)
            metas.append(meta)
            found.append(m.parent)
    if not frames:
        raise StudyFileError(f"no study session (session.json with a trials table) under {', '.join(map(str, folders))}")
    if len({(m["study"], m["study_sha256"]) for m in metas}) > 1:
        raise StudyFileError("the folders hold sessions of different study files: analyse one study at a time")
    return pd.concat(frames, ignore_index=True), metas, found


def _group(df: object, dv: str, conditions: list) -> GroupTest | None:
    """rm-ANOVA + pairwise tests on participant × condition values of ``dv`` (complete participants only)."""
    import pingouin as pg

    wide = df.pivot_table(index="participant", columns="condition", values=dv, aggfunc="mean")
    wide = wide.reindex(columns=conditions).dropna()
    if len(wide) < 2 or len(conditions) < 2:
        return None
    # the additive model's residuals (participant + condition): none at all makes F infinite, not meaningful
    w = wide.to_numpy()
    resid = w - w.mean(axis=1, keepdims=True) - w.mean(axis=0, keepdims=True) + w.mean()
    if np.abs(resid).max() <= 1e-9 * max(1.0, np.abs(w).max()):
        return None
    long = wide.reset_index().melt(id_vars="participant", var_name="condition", value_name=dv)
    # Mauchly's test needs more participants than conditions; with fewer, sphericity is assumed, not tested
    testable = len(wide) > len(conditions)
    clean = lambda t: json.loads(t.to_json(orient="records"))  # noqa: E731 - NaN → null, numpy → float
    if testable:
        aov = clean(pg.rm_anova(data=long, dv=dv, within="condition", subject="participant", correction=True,
                                detailed=True))
    else:  # pingouin always runs Mauchly's test (it divides by zero here): statsmodels' AnovaRM, the same F test
        from statsmodels.stats.anova import AnovaRM

        t = AnovaRM(long, dv, "participant", within=["condition"]).fit().anova_table.iloc[0]
        aov = [{"Source": "condition", "DF": int(t["Num DF"]), "F": float(t["F Value"]), "p_unc": float(t["Pr > F"])}]
    pw = pg.pairwise_tests(data=long, dv=dv, within="condition", subject="participant", padjust="holm")
    design = GroupTest.design if testable else (
        "one within-participant factor (condition), one value per participant and condition; normal residuals; "
        f"sphericity ASSUMED (not testable with {len(wide)} participants for {len(conditions)} conditions)")
    return GroupTest(dv, len(wide), aov, clean(pw), design)


def analyse(folders: list, *, overdispersion: bool = False, progress: bool = False) -> StudyAnalysis:
    """Analyse the sessions under ``folders`` (module docstring).

    Parameters
    ----------
    folders : list of str or Path
    overdispersion : bool
        Let psignifit fit overdispersion.
    progress : bool
        A tqdm bar over the fits.

    Returns
    -------
    StudyAnalysis
    """
    df, metas, found = load_trials(folders)
    study = metas[0]["study"]
    conditions = list(dict.fromkeys(c for m in metas for c in m["order"]))
    main = df[~df["practice"].astype(bool)]
    if "level" in df.columns:
        cue = str(df["cue"].iloc[0])
        groups = list(main.groupby(["participant", "condition"], sort=True))
        it = groups
        if progress:
            from tqdm import tqdm

            it = tqdm(groups, unit="fit", desc="psignifit")
        fits = []
        for (p, c), g in it:
            r = fit_psychometric(g["level"].to_numpy(), g["correct"].to_numpy() == 1, overdispersion=overdispersion)
            trans = float(np.mean(g["delivered"].to_numpy() * g["sign"].to_numpy() / g["level"].to_numpy()))
            fits.append(PsychometricFit(p, c, r["threshold"], r["ci"], r["width"], r["lapse"], len(g), r["data"],
                                        trans, r["ci"][1] >= float(g["level"].max())))
        import pandas as pd

        tab = pd.DataFrame([{"participant": f.participant, "condition": f.condition, "threshold": f.threshold}
                            for f in fits])
        test = _group(tab, "threshold", conditions)
        return StudyAnalysis(study, "discrimination", cue, tuple(conditions), tuple(fits), [],
                             (test,) if test else (), tuple(found))
    per = main.copy()
    per["dropped"] = per["dropped"].astype(float)
    cols = [m for m, _, _ in MANIPULATION_METRICS]
    agg = per.groupby(["participant", "condition"], sort=True)[cols].mean().reset_index()
    tests = tuple(t for t in (_group(agg, m, conditions) for m in cols) if t is not None)
    return StudyAnalysis(study, "manipulation", "", tuple(conditions), (), json.loads(agg.to_json(orient="records")),
                         tests, tuple(found))

