"""Recovery of known thresholds by the study's fit (psignifit) and QUEST+ (docs/study.md, "How well it recovers").

The simulated observers answer the COMMANDED level here (no device in between), so what is tested is the
statistics: the observer, the level rules and the fit, which ``ohd study`` uses unchanged on delivered cues.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import binom

from origami_haptics.study.analysis import fit_psychometric
from origami_haptics.study.observer import ConstantLevels, QuestPlusLevels, p_correct

LEVELS = tuple(np.round(np.linspace(0.4, 4.0, 10), 6))  # the torsion example's, in N·mm
WIDTH, LAPSE = 1.2, 0.02


def _observers(n: int, seed: int) -> np.ndarray:
    """Known thresholds of n observers: log-normal about 1.8 (spread 0.2), inside the levels."""
    return 1.8 * np.exp(0.2 * np.random.default_rng(seed).standard_normal(n))


def _session(rule: object, threshold: float, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    lv, ok = np.zeros(n), np.zeros(n, dtype=bool)
    for k in range(n):
        lv[k] = rule.next(rng)
        ok[k] = rng.random() < p_correct(lv[k], threshold, WIDTH, LAPSE)
        rule.update(lv[k], bool(ok[k]))
    return lv, ok


@pytest.mark.heavy
def test_the_95_percent_interval_covers_the_true_threshold_in_about_95_percent_of_50_observers():
    n_obs, trials = 50, 80  # constant stimuli: 10 levels × 8
    truth = _observers(n_obs, 1)
    rng = np.random.default_rng(2)
    covered, widths = [], []
    for th in truth:
        lv, ok = _session(ConstantLevels(LEVELS, trials, rng), th, trials, rng)
        f = fit_psychometric(lv, ok)
        covered.append(f["ci"][0] <= th <= f["ci"][1])
        widths.append(f["ci"][1] - f["ci"][0])
    k = int(np.sum(covered))
    print(f"\ncoverage of the 95 % interval: {k}/{n_obs} = {k / n_obs:.2f}; median width {np.median(widths):.2f} N·mm")
    # consistent with 95 %: outside the central 99 % of Binomial(50, 0.95) fails (≤ 42 covered); a conservative
    # interval may cover all 50
    assert k >= binom.ppf(0.005, n_obs, 0.95)


@pytest.mark.heavy
def test_quest_plus_converges_within_the_trials_the_docs_state():
    # docs/study.md: after 24 QUEST+ trials the fitted threshold of most observers is within ±25 % of the truth
    # (measured: 6 of these 8, median error 15 %) and its interval covers it (7 of 8)
    n_obs, trials = 8, 24
    truth = _observers(n_obs, 3)
    rng = np.random.default_rng(4)
    rel, covered = [], []
    for th in truth:
        lv, ok = _session(QuestPlusLevels(LEVELS), th, trials, rng)
        f = fit_psychometric(lv, ok)
        rel.append(abs(f["threshold"] - th) / th)
        covered.append(f["ci"][0] <= th <= f["ci"][1])
    rel = np.array(rel)
    print(f"\nQUEST+ {trials} trials: median |error| {100 * np.median(rel):.0f} %, within ±25 %: "
          f"{np.sum(rel <= 0.25)}/{n_obs}, covered {np.sum(covered)}/{n_obs}")
    assert np.sum(rel <= 0.25) >= 0.6 * n_obs
    assert np.sum(covered) >= binom.ppf(0.005, n_obs, 0.95)


def test_the_fit_finds_the_threshold_of_noise_free_data():
    # the limit case: expected proportions of 1000 trials per level give the threshold to a few per cent
    lv = np.repeat(LEVELS, 1000)
    p = p_correct(np.array(LEVELS), 2.0, WIDTH, LAPSE)
    ok = np.concatenate([np.arange(1000) < round(1000 * q) for q in p])
    f = fit_psychometric(lv, ok)
    assert f["threshold"] == pytest.approx(2.0, rel=0.03) and f["width"] == pytest.approx(WIDTH, rel=0.1)


@settings(max_examples=3)  # psignifit's own sigmoid takes 1.5-3 s a fit
@given(seed=st.integers(0, 2**32 - 1), th=st.floats(0.6, 3.5), n_per=st.integers(3, 12),
       overdispersion=st.booleans())
def test_the_fast_sigmoid_fits_exactly_what_psignifits_own_norm_fits(seed, th, n_per, overdispersion):
    # fit_psychometric's default sigmoid skips scipy.stats' overhead; the fit it gives must be psignifit's own
    # "norm" fit, number for number, or the speed-up has changed the analysis
    rng = np.random.default_rng(seed)
    lv = np.repeat(LEVELS, n_per)
    ok = rng.random(lv.size) < p_correct(lv, th, WIDTH, LAPSE)
    fast = fit_psychometric(lv, ok, overdispersion=overdispersion)
    slow = fit_psychometric(lv, ok, overdispersion=overdispersion, sigmoid="norm")
    assert fast == slow


def test_the_fast_sigmoid_is_scipys_normal_off_the_grid_too():
    # the three functions psignifit calls, against scipy.stats.norm itself, at the edges as well: q at 0 and 1,
    # a zero or negative scale (NaN), infinite levels
    from scipy.stats import norm

    from origami_haptics.study.analysis import _normal_sigmoid_class

    s = _normal_sigmoid_class()()
    q = np.array([0.0, 1e-300, 0.05, 0.5, 0.95, 1.0 - 1e-16, 1.0, 1.5, -0.1])
    x = np.array([-np.inf, -3.0, 0.0, 0.7, 2.5, np.inf])
    with np.errstate(all="ignore"):  # both divide by a zero scale before masking it
        for loc, scale in [(0.0, 1.0), (1.8, 0.36), (-2.0, 7.0), (0.5, 0.0), (0.5, -1.0)]:
            np.testing.assert_array_equal(s._ppf(q, loc, scale), norm.ppf(q, loc=loc, scale=scale))
            np.testing.assert_array_equal(s._cdf(x, loc, scale), norm.cdf(x, loc=loc, scale=scale))
            np.testing.assert_array_equal(s._pdf(x, loc, scale), norm.pdf(x, loc=loc, scale=scale))
    assert s._ppf(0.75, 1.8, 0.36) == norm.ppf(0.75, loc=1.8, scale=0.36)  # scalars stay scalars
