"""The psychometric function, the simulated observer, participant codes, and the level rules (QUEST+ through the
``questplus`` package, or constant stimuli).

The psychometric function is psignifit's "norm" sigmoid for a two-alternative task (guess rate γ = 1/2):
P(correct | x) = γ + (1 − γ − λ) Φ((x − α) / σ), σ = w / (2 Φ⁻¹(0.95)), so α (the threshold) is where the sigmoid is
half way (P = 0.75 − λ/2) and w (the width) is the stimulus range over which it rises from 5 % to 95 %. The same
function drives the simulated observer, the QUEST+ likelihoods and the fit (:mod:`study.analysis`), so a recovery
test compares like with like.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

import numpy as np
from scipy.stats import norm

from origami_haptics.errors import StudyFileError
from origami_haptics.study.spec import Observer, Study

__all__ = ["GUESS", "width_to_sd", "p_correct", "SimulatedObserver", "parse_participant", "QuestPlusLevels",
           "ConstantLevels"]

#: Guess rate of a two-alternative judgement.
GUESS = 0.5
_Z95 = float(norm.ppf(0.95))
_CODE = re.compile(r"^[A-Za-z]{0,3}[0-9]{1,4}$")


def width_to_sd(width: float) -> float:
    """σ of the cumulative normal whose 5 %–95 % range is ``width`` (same unit).

    Parameters
    ----------
    width : float
        5 %–95 % range [cue unit, N or N·m].

    Returns
    -------
    float
        σ = width / (2 Φ⁻¹(0.95)), in the unit of ``width``.
    """
    return width / (2.0 * _Z95)


def p_correct(x: object, threshold: float, width: float, lapse: float) -> np.ndarray:
    """P(correct) of a two-alternative judgement at cue magnitude ``x`` (module docstring; units of the cue).

    Parameters
    ----------
    x : float or array_like
        Cue magnitude(s) [cue unit, N or N·m].
    threshold, width : float
        α and w [cue unit].
    lapse : float
        λ.

    Returns
    -------
    numpy.ndarray
        P(correct), in [1/2, 1 − λ], of the shape of ``x``.
    """
    return GUESS + (1.0 - GUESS - lapse) * norm.cdf(np.asarray(x, dtype=float), threshold, width_to_sd(width))


@dataclass(frozen=True)
class SimulatedObserver:
    """A simulated participant of a discrimination study: number ``index`` (0-based), its observer function and its
    own thresholds per condition (spec.Observer's rule, drawn once from ``seed`` and ``index``).

    Attributes
    ----------
    index : int
        0-based participant number.
    observer : spec.Observer
        The study's observer with the participant's overrides.
    thresholds : dict of str to float
        Threshold α per condition name [cue unit, N or N·m].
    """

    index: int
    observer: Observer
    thresholds: dict

    @classmethod
    def of(cls, study: Study, index: int, overrides: dict | None = None) -> "SimulatedObserver":
        """The simulated participant ``index`` of ``study`` (``overrides``: Observer fields from ``sim:…``).

        Parameters
        ----------
        study : spec.Study
            A study with a ``[simulated]`` table.
        index : int
            0-based participant number.
        overrides : dict, optional
            spec.Observer field → value (threshold, width, lapse, spread), as :func:`parse_participant` gives.

        Returns
        -------
        SimulatedObserver

        Raises
        ------
        StudyFileError
            The study has no simulated observer.
        """
        if study.observer is None:
            raise StudyFileError(f"study {study.name!r} has no [simulated] table: a simulated observer needs its "
                                 "threshold and width")
        ob = replace(study.observer, **(overrides or {}))
        from origami_haptics.study.schedule import participant_z

        z = participant_z(study.seed, index)
        th = {c.name: ob.threshold * ob.condition_scale.get(c.name, 1.0) * math.exp(ob.spread * z)
              for c in study.conditions}
        return cls(index, ob, th)

    def respond(self, condition: str, delivered: float, rng: np.random.Generator) -> int:
        """The answer (+1 or −1) to a cue whose DELIVERED signed magnitude is ``delivered`` (cue unit): the right
        sign with P(correct | |delivered|), so a cue that did not reach the finger is answered at chance.

        Parameters
        ----------
        condition : str
            The condition's name (picks the threshold).
        delivered : float
            Signed delivered cue [cue unit, N or N·m].
        rng : numpy.random.Generator
            The trial's random stream.

        Returns
        -------
        int
            +1 or −1.
        """
        s = 1 if delivered >= 0 else -1
        p = float(p_correct(abs(delivered), self.thresholds[condition], self.observer.width, self.observer.lapse))
        return s if rng.random() < p else -s


def parse_participant(text: str) -> tuple[str, int, dict | None]:
    """``P01`` → (``P01``, 0, None); ``sim``, ``sim:7`` or ``sim:7,lapse=0.05`` → (``sim07``, 6, overrides).

    A code is at most three letters and up to four digits (BIDS-safe; never a name): the folder is ``sub-CODE``.

    Parameters
    ----------
    text : str
        The ``--participant`` value.

    Returns
    -------
    (str, int, dict or None)
        The code, the 0-based participant number, and the Observer overrides (a dict, maybe empty, for ``sim``;
        None for a real participant).

    Raises
    ------
    StudyFileError
        A code that is not of that form, or an unknown or bad ``sim`` key.
    """
    if text == "sim" or text.startswith("sim:"):
        parts = [p for p in text[4:].split(",") if p] if text != "sim" else []
        number, over = 1, {}
        for p in parts:
            if "=" not in p:
                if not p.isdigit() or int(p) < 1:
                    raise StudyFileError(f"--participant {text!r}: {p!r} must be the simulated participant's number ≥ 1")
                number = int(p)
                continue
            k, v = p.split("=", 1)
            if k not in ("threshold", "width", "lapse", "spread"):
                raise StudyFileError(f"--participant {text!r}: unknown key {k!r} (threshold, width, lapse, spread)")
            try:
                over[k] = float(v)
            except ValueError:
                raise StudyFileError(f"--participant {text!r}: {k} = {v!r} must be a number") from None
            if not math.isfinite(over[k]) or over[k] < 0 or (k in ("threshold", "width") and over[k] == 0):
                raise StudyFileError(f"--participant {text!r}: {k} = {v!r} must be a finite number > 0")
        return f"sim{number:02d}", number - 1, over
    if not _CODE.match(text):
        raise StudyFileError(f"participant code {text!r}: use a code of up to 3 letters and 1-4 digits (e.g. P01), "
                             "never a name")
    from origami_haptics.study.schedule import participant_index

    return text, participant_index(text), None


class QuestPlusLevels:
    """QUEST+ (Watson 2017, the ``questplus`` package) over the study's levels for one condition: the stimulus of
    minimum expected entropy of the posterior over threshold, width and lapse of :func:`p_correct`.

    The parameter grid: thresholds at 25 points across the levels, widths on 10 log-spaced points from 1/20 to the
    whole level range, lapse 0, 0.02 or 0.05; uniform prior.

    Parameters
    ----------
    levels : tuple of float
        The study's levels [cue unit, N or N·m], increasing: the stimuli QUEST+ chooses from.
    """

    def __init__(self, levels: tuple[float, ...]) -> None:
        from questplus import QuestPlus

        lv = np.asarray(levels, dtype=float)
        span = float(lv[-1] - lv[0]) if lv.size > 1 else float(lv[0])
        self.qp = QuestPlus(
            stim_domain={"intensity": lv},
            param_domain={"mean": np.linspace(lv[0], lv[-1], 25),
                          "sd": np.geomspace(width_to_sd(span / 20), width_to_sd(span), 10),
                          "lower_asymptote": np.array([GUESS]), "lapse_rate": np.array([0.0, 0.02, 0.05])},
            outcome_domain={"response": np.array(["Correct", "Incorrect"])},
            func="norm_cdf", stim_scale="linear", stim_selection_method="min_entropy")

    def next(self, rng: np.random.Generator) -> float:  # noqa: ARG002 - the rule is deterministic
        """The next level.

        Parameters
        ----------
        rng : numpy.random.Generator
            Unused: the rule is deterministic (same call as :meth:`ConstantLevels.next`).

        Returns
        -------
        float
            The level of minimum expected entropy [cue unit, N or N·m].
        """
        return float(self.qp.next_stim["intensity"])

    def update(self, level: float, correct: bool) -> None:
        """Add one answer to the posterior.

        Parameters
        ----------
        level : float
            The level presented [cue unit].
        correct : bool
            Whether the answer was right.
        """
        self.qp.update(stim={"intensity": float(level)}, outcome={"response": "Correct" if correct else "Incorrect"})

    def estimate(self) -> tuple[float, float]:
        """Posterior-mean threshold and width.

        Returns
        -------
        (float, float)
            Threshold α and width w (5 %–95 %) [cue unit, N or N·m].
        """
        e = self.qp.param_estimate
        return float(e["mean"]), float(e["sd"]) * 2.0 * _Z95


class ConstantLevels:
    """Constant stimuli: each level equally often, in an order shuffled once per participant and condition.

    Parameters
    ----------
    levels : tuple of float
        The study's levels [cue unit, N or N·m].
    trials : int
        Main trials of the condition (a multiple of the number of levels; each level trials / len(levels) times).
    rng : numpy.random.Generator
        Draws the shuffle.
    """

    def __init__(self, levels: tuple[float, ...], trials: int, rng: np.random.Generator) -> None:
        seq = np.repeat(np.asarray(levels, dtype=float), trials // len(levels))
        self.seq = rng.permutation(seq)
        self.k = 0

    def next(self, rng: np.random.Generator) -> float:  # noqa: ARG002
        """The next level of the shuffled sequence.

        Parameters
        ----------
        rng : numpy.random.Generator
            Unused (the sequence is drawn in the constructor).

        Returns
        -------
        float
            The level [cue unit, N or N·m].
        """
        return float(self.seq[self.k % self.seq.size])

    def update(self, level: float, correct: bool) -> None:  # noqa: ARG002
        """Count one trial (the answer does not change the sequence).

        Parameters
        ----------
        level : float
            The level presented [cue unit] (unused).
        correct : bool
            Whether the answer was right (unused).
        """
        self.k += 1
