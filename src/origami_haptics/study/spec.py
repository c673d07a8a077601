"""The study file (TOML, SI units, docs/study.md): conditions as DoF masks of the rendered wrench, the task, the
design (trials, practice, breaks, counterbalancing), the participant's force and torque limits and the simulated
participant. :func:`load_study` validates every key; an error names the file, the key, the value and the rule.

The device check (:func:`check_against_device`) refuses a study whose participant limits exceed what the device can
apply at its neutral pose (the pipeline's clip rule, :func:`control.tick.wrench_limits`), or whose strongest stimulus
exceeds the participant's limits or what the four motors can hold together (:func:`control.tick.holding_torques`).
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics._util.checks import read_toml
from origami_haptics.errors import StudyFileError

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["DOFS", "Condition", "Limits", "Design", "Discrimination", "Manipulation", "Observer", "Grasp", "Study",
           "load_study", "study_from_dict", "check_against_device", "CUE_UNITS", "cue_unit"]

#: The wrench components a condition can keep, in the pipeline's order (device frame, ON the finger).
DOFS = ("fx", "fy", "fz", "mz")
#: Unit of a stimulus level on each component (SI, as the study file) and the factor to the report's unit.
CUE_UNITS = {"fx": ("N", 1.0), "fy": ("N", 1.0), "fz": ("N", 1.0), "mz": ("N·mm", 1e3)}


def cue_unit(cue: str) -> tuple[str, float]:
    """The report's unit of ``cue`` (one of :data:`DOFS`; another gets N) and the factor from SI (N·mm for mz).

    Parameters
    ----------
    cue : str

    Returns
    -------
    (str, float)
    """
    return CUE_UNITS.get(cue, ("N", 1.0))


_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_-]{0,31}$")


@dataclass(frozen=True)
class Condition:
    """One condition: the DoFs of the rendered wrench that reach the device (the others are set to exactly zero
    before the clip rule).

    Attributes
    ----------
    name : str
    dofs : tuple of str
        The kept components, out of :data:`DOFS` and in its order.
    """

    name: str
    dofs: tuple[str, ...]

    @property
    def mask(self) -> tuple[bool, bool, bool, bool]:
        """(Fx, Fy, Fz, Mz) kept."""
        return tuple(d in self.dofs for d in DOFS)  # type: ignore[return-value]


@dataclass(frozen=True)
class Limits:
    """The participant's limits, below the device's: |Fx|, |Fy| ≤ ``shear_force`` [N], |Fz| ≤ ``normal_force``
    [N], |Mz| ≤ ``torque`` [N·m]. A tick whose commanded wrench exceeds them stops the run (zero current).

    Attributes
    ----------
    normal_force, shear_force : float [N]
    torque : float [N·m]
    """

    normal_force: float
    shear_force: float
    torque: float

    @property
    def vector(self) -> np.ndarray:
        """(Fx, Fy, Fz, Mz) limits [N, N, N, N·m]."""
        return np.array([self.shear_force, self.shear_force, self.normal_force, self.torque])


@dataclass(frozen=True)
class Design:
    """Trials per condition, practice trials before each condition's block, a break every ``break_every`` trials
    (0: none) of ``break_seconds``, and the counterbalancing of the condition order across participants.

    Attributes
    ----------
    trials_per_condition, practice_trials, break_every : int
    break_seconds : float [s]
    counterbalance : {"williams", "latin", "none"}
    """

    trials_per_condition: int
    practice_trials: int = 0
    break_every: int = 0
    break_seconds: float = 30.0
    counterbalance: str = "williams"


@dataclass(frozen=True)
class Discrimination:
    """Two-alternative direction judgement of a cue on one wrench component: the cue is ``level`` × a random sign
    on ``cue``, added to ``base_wrench`` for ``duration`` seconds between raised-cosine ramps of ``ramp`` seconds;
    the answer is the sign. Levels [cue's SI unit] by QUEST+ (``method = "quest+"``) or constant stimuli.

    Attributes
    ----------
    cue : {"fx", "fy", "fz", "mz"}
    levels : tuple of float [N, or N·m for mz]
    method : {"quest+", "constant"}
    base_wrench : tuple of 4 float [N, N, N, N·m]
    duration, ramp, settle : float [s]
        Cue plateau, each ramp, pause between the base's and the cue's ramps.
    kind : str, "discrimination"
    """

    cue: str
    levels: tuple[float, ...]
    method: str = "quest+"
    base_wrench: tuple[float, float, float, float] = (0.0, 0.0, 0.5, 0.0)
    duration: float = 0.3
    ramp: float = 0.1
    settle: float = 0.1
    kind: str = "discrimination"

    @property
    def peak_wrench(self) -> np.ndarray:
        """The strongest wrench a trial asks for: the base plus the largest level on the cue [N, N, N, N·m]."""
        w = np.abs(np.array(self.base_wrench, dtype=float))
        w[DOFS.index(self.cue)] += max(self.levels)
        return w


@dataclass(frozen=True)
class Manipulation:
    """Pick a block up with index finger (in the device) and thumb, lift it to ``target_height`` [m], hold it for
    ``hold`` [s] and put it back down; a trial ends after ``timeout`` [s] at most.

    Attributes
    ----------
    target_height : float [m]
    hold, timeout : float [s]
    block_mass : float [kg]
    block_size : tuple of 3 float [m] (full extents x, y, z)
    friction : float
        Static friction coefficient of the contacts (dimensionless; dynamic 0.9 × it).
    stiffness : float [N/m]
    kind : str, "manipulation"
    """

    target_height: float = 0.03
    hold: float = 1.5
    timeout: float = 12.0
    block_mass: float = 0.05
    block_size: tuple[float, float, float] = (0.04, 0.03, 0.04)
    friction: float = 2.0
    stiffness: float = 500.0
    kind: str = "manipulation"


@dataclass(frozen=True)
class Observer:
    """The simulated observer's psychometric function of the DELIVERED cue (what the fingerpad receives):
    P(correct) = 1/2 + (1/2 − λ) Φ((x − α) / σ) with σ = ``width`` / (2 · 1.645) (psignifit's "norm" sigmoid:
    ``threshold`` α at half its range, ``width`` from 5 % to 95 %), ``lapse`` λ; participant k's threshold is α ·
    ``condition_scale[condition]`` · exp(``spread`` · z_k), z_k standard normal from the participant's seed.

    Attributes
    ----------
    threshold, width : float [cue's SI unit, N or N·m]
    lapse, spread : float
    condition_scale : dict of str to float
        Threshold factor per condition name (1 for a condition not named).
    """

    threshold: float
    width: float
    lapse: float = 0.02
    spread: float = 0.0
    condition_scale: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Grasp:
    """The simulated participant's grasp: squeeze until the normal force FELT at the device reaches ``target_grip``
    [N] (at most ``max_squeeze`` [m] into the block); without that feedback (Fz masked) it squeezes to
    ``max_squeeze`` and waits ``wait`` [s] before lifting. Participant k's target is ``target_grip`` ·
    exp(``spread`` · z_k), z_k standard normal from the seed and k, with a trial-to-trial jitter of 5 % (log sd).

    Attributes
    ----------
    target_grip : float [N]
    max_squeeze : float [m]
    wait : float [s]
    spread : float
    """

    target_grip: float = 0.6
    max_squeeze: float = 0.004
    wait: float = 1.0
    spread: float = 0.15


@dataclass(frozen=True)
class Study:
    """A validated study file (module docstring); ``source`` is the file's text, ``digest`` its SHA-256 (hex).

    Attributes
    ----------
    name, description : str
    conditions : tuple of Condition
    task : Discrimination or Manipulation
    design : Design
    limits : Limits
    observer : Observer or None
        The ``[simulated]`` observer of a discrimination study; None without one.
    grasp : Grasp
    seed : int
    source, digest : str
    """

    name: str
    conditions: tuple[Condition, ...]
    task: Discrimination | Manipulation
    design: Design
    limits: Limits
    observer: Observer | None
    grasp: Grasp
    seed: int = 0
    description: str = ""
    source: str = ""
    digest: str = ""

    def condition(self, name: str) -> Condition:
        """The condition called ``name`` (StudyFileError if there is none).

        Parameters
        ----------
        name : str

        Returns
        -------
        Condition
        """
        for c in self.conditions:
            if c.name == name:
                return c
        raise StudyFileError(f"study {self.name!r} has no condition {name!r}")


class _Reader:
    """Takes keys out of one table, checking type and rule; :meth:`done` refuses the keys left over."""

    def __init__(self, where: str, table: object, key: str) -> None:
        self.where, self.key = where, key
        if not isinstance(table, dict):
            self.fail(key, table, "must be a table")
        self.t = dict(table)

    def fail(self, key: str, value: object, rule: str) -> None:
        full = f"{self.key}.{key}" if self.key and key != self.key else key
        raise StudyFileError(f"{self.where}: {full} = {value!r}: {rule}")

    def num(self, key: str, default: float | None = None, *, lo: float = 0.0, lo_open: bool = True,
            hi: float = math.inf, unit: str = "", slip: str = "") -> float:
        v = self.t.pop(key, default)
        if v is None:
            self.fail(key, v, "is required")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self.fail(key, v, f"must be a finite number{' [' + unit + ']' if unit else ''}")
        if (v <= lo if lo_open else v < lo) or v > hi:
            rule = f"must be {'>' if lo_open else '≥'} {lo:g}" + (f" and ≤ {hi:g}" if math.isfinite(hi) else "")
            self.fail(key, v, rule + (f" [{unit}]" if unit else "") + (f" ({slip})" if slip and v > hi else ""))
        return float(v)

    def int(self, key: str, default: int | None = None, *, lo: int = 0) -> int:
        v = self.t.pop(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            self.fail(key, v, f"must be an integer ≥ {lo}")
        return int(v)

    def str(self, key: str, default: str | None = None, choices: tuple = ()) -> str:
        v = self.t.pop(key, default)
        if not isinstance(v, str) or (choices and v not in choices):
            self.fail(key, v, f"must be one of {', '.join(map(repr, choices))}" if choices else "must be a string")
        return v

    def nums(self, key: str, default: object = None, *, n: int | None = None, unit: str = "") -> tuple[float, ...]:
        v = self.t.pop(key, default)
        ok = isinstance(v, (list, tuple)) and (n is None or len(v) == n) and len(v) > 0 and all(
            not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) for x in v)
        if not ok:
            self.fail(key, v, f"must be a list of {n or 'one or more'} finite numbers" + (f" [{unit}]" if unit else ""))
        return tuple(float(x) for x in v)

    def done(self) -> None:
        if self.t:
            k = sorted(self.t)[0]
            self.fail(k, self.t[k], "is not a key of the study file (docs/study.md lists them)")


def load_study(path: object, model: "DeviceModel | None" = None) -> Study:
    """Read and validate a study file; with ``model``, also check it against the device (:func:`check_against_device`).

    Parameters
    ----------
    path : str or os.PathLike
    model : DeviceModel, optional

    Returns
    -------
    Study

    Raises
    ------
    StudyFileError
        A key that breaks the schema (named with its value and rule), or a study the device cannot give.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise StudyFileError(f"cannot read study file {p}: {exc.strerror or exc}") from None
    try:
        doc = read_toml(p, "study")
    except ValueError as exc:
        raise StudyFileError(str(exc)) from None
    s = study_from_dict(doc, where=str(p), source=text)
    if model is not None:
        check_against_device(s, model, where=str(p))
    return s


def study_from_dict(doc: dict, *, where: str = "study", source: str = "") -> Study:
    """Validate a parsed study file (:func:`load_study` reads it); errors as there.

    Parameters
    ----------
    doc : dict
    where : str
        The file, for the messages.
    source : str
        The file's text (kept in the Study and hashed into its digest).

    Returns
    -------
    Study
    """
    top = _Reader(where, doc, "")
    name = top.str("name")
    if not _NAME.match(name):
        top.fail("name", name, "must start with a letter and hold only letters, digits, '-' and '_' (≤ 32)")
    description = top.str("description", "")
    seed = top.int("seed", 0)
    conds_raw = top.t.pop("conditions", None)
    if not isinstance(conds_raw, list) or not conds_raw:
        top.fail("conditions", conds_raw, "must be an array of tables ([[conditions]]), at least one")
    conditions = []
    for i, c in enumerate(conds_raw):
        r = _Reader(where, c, f"conditions[{i}]")
        cname = r.str("name")
        if not _NAME.match(cname) or any(cname == o.name for o in conditions):
            r.fail("name", cname, "must be a unique name (a letter, then letters, digits, '-' or '_')")
        dofs = r.t.pop("dofs", None)
        if (not isinstance(dofs, list) or not dofs or any(d not in DOFS for d in dofs)
                or len(set(dofs)) != len(dofs)):
            r.fail("dofs", dofs, f"must be a non-empty list of distinct DoFs out of {', '.join(DOFS)}")
        r.done()
        conditions.append(Condition(cname, tuple(d for d in DOFS if d in dofs)))

    lr = _Reader(where, top.t.pop("limits", None), "limits")
    slip_n = "did you pass millinewtons?"
    limits = Limits(lr.num("normal_force", unit="N", hi=20.0, slip=slip_n),
                    lr.num("shear_force", unit="N", hi=20.0, slip=slip_n),
                    lr.num("torque", unit="N·m", hi=0.5, slip="did you pass N·mm?"))
    lr.done()

    dr = _Reader(where, top.t.pop("design", None), "design")
    design = Design(dr.int("trials_per_condition", lo=1), dr.int("practice_trials", 0), dr.int("break_every", 0),
                    dr.num("break_seconds", 30.0, lo=0.0, lo_open=False, unit="s"),
                    dr.str("counterbalance", "williams", ("williams", "latin", "none")))
    dr.done()

    tr = _Reader(where, top.t.pop("task", None), "task")
    kind = tr.str("kind", None, ("discrimination", "manipulation"))
    if kind == "discrimination":
        cue = tr.str("cue", None, DOFS)
        unit = "N·m" if cue == "mz" else "N"
        levels = tr.nums("levels", unit=unit)
        if any(v <= 0 for v in levels) or list(levels) != sorted(set(levels)):
            tr.fail("levels", list(levels), "must be increasing numbers > 0 (the cue's magnitude)")
        method = tr.str("method", "quest+", ("quest+", "constant"))
        task: Discrimination | Manipulation = Discrimination(
            cue, levels, method, tr.nums("base_wrench", (0.0, 0.0, 0.5, 0.0), n=4, unit="N, N, N, N·m"),  # type: ignore[arg-type]
            tr.num("duration", 0.3, unit="s", hi=10.0), tr.num("ramp", 0.1, lo=0.0, lo_open=False, unit="s", hi=5.0),
            tr.num("settle", 0.1, lo=0.0, lo_open=False, unit="s", hi=5.0))
        if method == "constant" and design.trials_per_condition % len(levels):
            dr.fail("trials_per_condition", design.trials_per_condition,
                    f"must be a multiple of the {len(levels)} levels with method = 'constant'")
    else:
        size = tr.nums("block_size", (0.04, 0.03, 0.04), n=3, unit="m")
        if any(not 0.005 <= v <= 0.2 for v in size):
            tr.fail("block_size", list(size), "must be three lengths within 0.005..0.2 m (did you pass mm?)")
        task = Manipulation(tr.num("target_height", 0.03, unit="m", hi=0.2, slip="did you pass mm?"),
                            tr.num("hold", 1.5, unit="s", hi=60.0), tr.num("timeout", 12.0, unit="s", hi=300.0),
                            tr.num("block_mass", 0.05, unit="kg", hi=2.0), size,  # type: ignore[arg-type]
                            tr.num("friction", 2.0, unit="dimensionless", hi=10.0),
                            tr.num("stiffness", 500.0, unit="N/m", hi=1e5))
    tr.done()

    observer = None
    grasp = Grasp()
    sim = top.t.pop("simulated", None)
    if sim is not None:
        sr = _Reader(where, sim, "simulated")
        if kind == "discrimination":
            scale = sr.t.pop("condition_scale", {})
            if not isinstance(scale, dict) or any(k not in {c.name for c in conditions} for k in scale) or any(
                    isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0 for v in scale.values()):
                sr.fail("condition_scale", scale, "must be a table of condition name = factor > 0")
            observer = Observer(sr.num("threshold", unit=unit), sr.num("width", unit=unit),
                                sr.num("lapse", 0.02, lo=0.0, lo_open=False, hi=0.2),
                                sr.num("spread", 0.0, lo=0.0, lo_open=False, hi=2.0),
                                {k: float(v) for k, v in scale.items()})
        else:
            grasp = Grasp(sr.num("target_grip", 0.6, unit="N", hi=20.0), sr.num("max_squeeze", 0.004, unit="m", hi=0.02),
                          sr.num("wait", 1.0, lo=0.0, lo_open=False, unit="s", hi=10.0),
                          sr.num("spread", 0.15, lo=0.0, lo_open=False, hi=2.0))
        sr.done()
    top.done()
    return Study(name, tuple(conditions), task, design, limits, observer, grasp, seed, description, source,
                 hashlib.sha256(source.encode()).hexdigest())


def check_against_device(study: Study, model: "DeviceModel", *, where: str = "study") -> None:
    """Refuse a study that asks for more than the device (or the participant's limits) allows.

    Parameters
    ----------
    study : Study
    model : DeviceModel
    where : str
        The file, for the message.

    Raises
    ------
    StudyFileError
        A participant limit above the device's limit on that axis (at the neutral pose, the clip rule), or a
        discrimination stimulus whose peak exceeds the participant's limits, or that the four motors cannot hold
        together (it would be scaled back by the clip rule, so the participant would feel less than the level).
    """
    from origami_haptics.control.tick import holding_torques, wrench_limits

    dev = wrench_limits(model)
    lim = study.limits
    for key, value, axis in (("normal_force", lim.normal_force, [2]), ("shear_force", lim.shear_force, [0, 1]),
                             ("torque", lim.torque, [3])):
        cap = float(min(dev[axis]))
        if value > cap:
            unit = "N·m" if key == "torque" else "N"
            raise StudyFileError(f"{where}: limits.{key} = {value:g} {unit}: more than the device can apply at its "
                                 f"neutral pose ({cap:.4g} {unit}, the pipeline's clip rule)")
    task = study.task
    if isinstance(task, Discrimination):
        JT, tau_max = holding_torques(model)
        for c in study.conditions:
            w = task.peak_wrench * np.array(c.mask, dtype=float)
            over = np.flatnonzero(w > lim.vector * (1 + 1e-12))
            if over.size:
                k = int(over[0])
                raise StudyFileError(f"{where}: task.levels / task.base_wrench: condition {c.name!r} asks for "
                                     f"{DOFS[k]} = {w[k]:g} (SI), above the participant's limit {lim.vector[k]:g}")
            # the clip rule's second half on both signs of the strongest cue: the legs' holding torques must stay
            # within their limits, else the pipeline scales the wrench back and the participant feels less
            k = DOFS.index(task.cue)
            load = 0.0
            for sign in (1.0, -1.0):
                ws = np.array(task.base_wrench, dtype=float)
                ws[k] += sign * max(task.levels)
                ws *= np.array(c.mask, dtype=float)
                load = max(load, float(np.max(np.abs(JT @ ws) / tau_max)))
            if load > 1.0:
                raise StudyFileError(
                    f"{where}: task.levels / task.base_wrench: condition {c.name!r}'s strongest stimulus needs "
                    f"{100 * load:.0f} % of a leg's torque limit at the neutral pose: the device cannot give it (lower "
                    f"the largest level or the base wrench)")
