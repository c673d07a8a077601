"""The paper's experiments, run on the simulated device.

Bandwidth (paper Section IV, Fig. 4): sinusoids of 2 mm (x, y, z) and 14° (θ) about the neutral pose at 0.1, 0.25,
0.5 and 1..15 Hz in 1 Hz steps, three sweeps; pose from a tracker (here the simulated one: the true pose sampled at
the tracker rate with Gaussian noise, a different noise sequence per sweep); magnitude and phase from sine fits
(:mod:`origami_haptics.experiments.frequency`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from origami_haptics.experiments.frequency import BandwidthResult, Segment, frequency_response
from origami_haptics.control.pid import PIDGains
from origami_haptics.sim.closed_loop import closed_loop
from origami_haptics.mechanism.kinematics import solve_ik
from origami_haptics.sim.plant import SimulatedPlant
from origami_haptics.mechanism.fourbar import fourbar_state
from origami_haptics.errors import InputError

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["BandwidthProtocol", "PAPER_FREQUENCIES", "EXTENDED_FREQUENCIES", "run_bandwidth",
           "pd_poles", "LoopSettings", "authors_torque_to_current", "SensitivityStudy", "sensitivity_study",
           "STUDY_FREQUENCIES"]

#: The paper's protocol frequencies [Hz] (§IV-A), an input owned here; its result (9 Hz on z) is in paper.numbers.
PAPER_FREQUENCIES = (0.1, 0.25, 0.5) + tuple(float(f) for f in range(1, 16))
#: The paper's frequencies and more past 15 Hz, so a cut-off above the paper's range is measured, not assumed.
EXTENDED_FREQUENCIES = PAPER_FREQUENCIES + (17.5, 20.0, 25.0, 30.0, 40.0, 50.0)
#: The −3 dB reference: the magnitude at the lowest frequency of the protocol (0.1 Hz in the paper's protocol).
REFERENCE_LEVEL = "magnitude at the lowest measured frequency"


def authors_torque_to_current(model: "DeviceModel") -> float:
    """The authors' torque → current conversion 1/(57 k_t) [A/(N·m)]: rounded ratio, no gearhead efficiency
    (docs/device-facts.md §3 tq.authors_eta). The project's is 1/(N η k_t), 1/0.685 times larger.

    Parameters
    ----------
    model : DeviceModel

    Returns
    -------
    float [A/(N·m)]"""
    return 1.0 / (57.0 * model.motor.torque_constant)


@dataclass(frozen=True)
class LoopSettings:
    """How the simulated loop runs in a bandwidth experiment.

    Attributes
    ----------
    conversion : str
        Torque → current: "project" (1/(N η k_t)) or "authors" (1/(57 k_t), :func:`authors_torque_to_current`).
    derivative_cutoff_hz : float or None [Hz]
        Cut-off of the derivative low-pass; None keeps the model's (an assumption, 100 Hz); 0 means no filter (raw
        backward difference: the velocity estimate of a program that does not filter, which is what the authors'
        preset uses -- docs/device-facts.md records no velocity filter of theirs).
    command_filter_hz : float or None [Hz]
        A first-order low-pass on the commanded pose (None: none), standing for any smoothing between the command
        and the motor targets."""

    conversion: str = "project"
    derivative_cutoff_hz: float | None = None
    command_filter_hz: float | None = None

    def __post_init__(self) -> None:
        if self.conversion not in ("project", "authors"):
            raise InputError(f"conversion must be 'project' or 'authors', got {self.conversion!r}")
        for name in ("derivative_cutoff_hz", "command_filter_hz"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0):
                raise InputError(f"{name} must be None or a finite number >= 0 Hz, got {v!r}")
        if self.command_filter_hz == 0:
            raise InputError("command_filter_hz must be > 0 Hz (None for no filter)")

    @classmethod
    def authors(cls) -> "LoopSettings":
        """The authors' conversion and an unfiltered derivative.

        Returns
        -------
        LoopSettings"""
        return cls(conversion="authors", derivative_cutoff_hz=0.0)

    def loop_arguments(self, model: "DeviceModel") -> dict:
        """Keyword arguments of :func:`closed_loop` (gains, torque_to_current, unfiltered_derivative).

        Parameters
        ----------
        model : DeviceModel

        Returns
        -------
        dict
            Only the arguments these settings change (``torque_to_current`` in A/(N·m))."""
        kw: dict = {}
        if self.conversion == "authors":
            kw["torque_to_current"] = authors_torque_to_current(model)
        if self.derivative_cutoff_hz == 0:
            kw["unfiltered_derivative"] = True
        elif self.derivative_cutoff_hz is not None:
            kw["gains"] = PIDGains.from_model(model, derivative_cutoff=self.derivative_cutoff_hz)
        return kw

    def filter_command(self, poses: np.ndarray, rate: float) -> np.ndarray:
        """The commanded poses through the command low-pass (exact discretisation of the pole), from rest.

        Parameters
        ----------
        poses : numpy.ndarray, shape (n, 4)
            Commanded poses (x, y, z [m], θ [rad]), one per control tick.
        rate : float [Hz]

        Returns
        -------
        numpy.ndarray, shape (n, 4)
            Filtered poses [m, rad] (``poses`` itself without a command filter)."""
        if self.command_filter_hz is None:
            return poses
        a = math.exp(-2 * math.pi * self.command_filter_hz / rate)
        out = np.empty_like(poses)
        y = poses[0].copy()
        for k in range(poses.shape[0]):
            y = a * y + (1 - a) * poses[k]
            out[k] = y
        return out


@dataclass(frozen=True)
class BandwidthProtocol:
    """Settings of the bandwidth experiment (SI units).

    Attributes
    ----------
    frequencies : tuple of float [Hz]
    amplitudes : tuple of 4 floats
        Amplitude per DoF (x, y, z [m], θ [rad]).
    dofs, sweeps : tuple of int, int
        DoFs driven (0..3 = x, y, z, θ); sweeps per DoF (dimensionless, averaged).
    cycles, min_fit : float
        Periods fitted per frequency (dimensionless), lasting at least ``min_fit`` [s].
    settle, min_settle : float
        Periods discarded first (dimensionless), lasting at least ``min_settle`` [s].
    tracker_rate : float or None [Hz]
        Tracker sample rate; None = every control tick.
    tracker_noise : tuple of 2 floats
        Standard deviation of the tracker noise per sample: position [m], θ [rad].
    seed : int
        Seed of the noise generator."""

    frequencies: tuple[float, ...] = PAPER_FREQUENCIES
    amplitudes: tuple[float, float, float, float] = (0.002, 0.002, 0.002, math.radians(14))
    dofs: tuple[int, ...] = (0, 1, 2, 3)
    sweeps: int = 3
    cycles: float = 2.0
    min_fit: float = 0.5
    settle: float = 0.25
    min_settle: float = 0.3
    tracker_rate: float | None = None
    tracker_noise: tuple[float, float] = (2e-5, math.radians(0.1))
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.frequencies:
            raise InputError("the protocol needs at least one frequency")
        for f in self.frequencies:
            if not (math.isfinite(f) and f > 0):
                raise InputError(f"frequencies must be finite and > 0 Hz, got {f}")
        for a in self.amplitudes:
            if not (math.isfinite(a) and a > 0):
                raise InputError(f"amplitudes must be finite and > 0, got {a}")
        if not self.dofs or any(d not in (0, 1, 2, 3) for d in self.dofs):
            raise InputError(f"dofs must be a subset of 0..3 (x, y, z, θ), got {self.dofs}")
        if isinstance(self.sweeps, bool) or not isinstance(self.sweeps, int) or self.sweeps < 1:
            raise InputError(f"sweeps must be a positive integer, got {self.sweeps!r}")
        for name in ("cycles", "min_fit", "settle", "min_settle"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"{name} must be finite and >= 0, got {v}")
        if self.cycles < 1:
            raise InputError(f"cycles must be at least 1 (a sine fit needs a full period), got {self.cycles}")
        if self.tracker_rate is not None and not (math.isfinite(self.tracker_rate) and self.tracker_rate > 0):
            raise InputError(f"tracker_rate must be finite and > 0 Hz, got {self.tracker_rate}")
        if any(not (math.isfinite(s) and s >= 0) for s in self.tracker_noise):
            raise InputError(f"tracker_noise must be finite and >= 0, got {self.tracker_noise}")

    def segment_duration(self, f: float) -> tuple[float, float]:
        """(settle, fit) durations [s] at frequency f.

        Parameters
        ----------
        f : float [Hz]

        Returns
        -------
        tuple of 2 floats [s]"""
        return max(self.settle / f, self.min_settle), max(self.cycles / f, self.min_fit)


def pd_poles(model: "DeviceModel", gains: PIDGains | None = None) -> dict[str, float]:
    """What sets the simulated bandwidth: the PD loop on the reflected rotor inertia J = N² J_rotor.

    Characteristic equation J s² + Kd s + Kp = 0 (the torque command reaches the output as Kp e + Kd ė when the
    motor drives the load; the integral gain is negligible at these frequencies); returns J, ζ, ω_n and the
    slow pole in Hz, and the −3 dB cut-offs of that linear loop without (``pd_cutoff_hz``) and with
    (``pd_filtered_cutoff_hz``) the first-order derivative filter. Dry friction, the gearhead's braking efficiency,
    the current limit and quantisation are not in these numbers; the simulation has them.

    Parameters
    ----------
    model : DeviceModel
    gains : PIDGains, optional
        Gains (Kp [N·m/rad], Kd [N·m·s/rad], derivative cut-off [Hz]); default the model's.

    Returns
    -------
    dict of str to float
        ``reflected_inertia`` [kg·m²], ``damping_ratio`` (dimensionless), ``natural_hz``, ``slow_pole_hz``,
        ``pd_cutoff_hz``, ``pd_filtered_cutoff_hz`` [Hz]."""
    g = gains or PIDGains.from_model(model)
    J = model.gearhead.ratio**2 * model.motor.rotor_inertia
    wn = math.sqrt(g.kp / J)
    zeta = g.kd / (2 * math.sqrt(g.kp * J))
    disc = complex(zeta * zeta - 1) ** 0.5
    slow = abs((-zeta + disc.real) * wn) if zeta >= 1 else zeta * wn
    w = 2 * math.pi * np.geomspace(0.1, 500.0, 20001)
    s = 1j * w
    wf = 2 * math.pi * g.derivative_cutoff
    # derivative on the measurement: the closed loop is Kp / (J s² + D(s) s + Kp), D = Kd or Kd/(1 + s/ω_f)
    plain = np.abs(g.kp / (J * s * s + g.kd * s + g.kp))
    filt = np.abs(g.kp / (J * s * s + g.kd * s / (1 + s / wf) + g.kp))

    def cut(mag: np.ndarray) -> float:
        k = int(np.argmax(mag <= mag[0] / math.sqrt(2)))
        return float(w[k] / (2 * math.pi))

    return {"reflected_inertia": J, "damping_ratio": zeta, "natural_hz": wn / (2 * math.pi),
            "slow_pole_hz": slow / (2 * math.pi), "pd_cutoff_hz": cut(plain), "pd_filtered_cutoff_hz": cut(filt)}


def _check_against_model(model: "DeviceModel", proto: BandwidthProtocol) -> None:
    rate = model.controller.rate
    sample = proto.tracker_rate or rate
    for f in proto.frequencies:
        if f >= rate / 2:
            raise InputError(f"{f:g} Hz is at or above the Nyquist rate of the {rate:g} Hz control loop")
        if f >= sample / 2:
            raise InputError(f"{f:g} Hz is at or above the Nyquist rate of the {sample:g} Hz tracker")
    neutral = np.array(model.limits.neutral_pose)
    for d in proto.dofs:
        for sgn in (1, -1):
            p = neutral.copy()
            p[d] += sgn * proto.amplitudes[d]
            sol = solve_ik(model, p)
            if not sol.reachable:
                unit, scale = ("°", 180 / math.pi) if d == 3 else ("mm", 1e3)
                raise InputError(
                    f"amplitude {proto.amplitudes[d] * scale:g} {unit} on {'xyzθ'[d]} leaves the workspace at the "
                    f"neutral pose: {sol.explain()}"
                )


def run_bandwidth(
    model: "DeviceModel",
    protocol: BandwidthProtocol = BandwidthProtocol(),
    *,
    gains: PIDGains | None = None,
    substeps: int = 4,
    progress: Callable[[int], None] | None = None,
    settings: LoopSettings | None = None,
) -> BandwidthResult:
    """The paper's bandwidth protocol on the simulated device (PID at the model's loop rate, no finger).

    Each (DoF, sweep, frequency) runs from rest at the neutral pose: a settling part is discarded, the rest is
    fitted. ``progress`` is called with 1 after each run. ``settings`` chooses the torque → current conversion,
    the derivative filter and a command filter (:class:`LoopSettings`); ``gains`` given here win over the
    settings' derivative cut-off.

    Parameters
    ----------
    model : DeviceModel
    protocol : BandwidthProtocol
        Frequencies [Hz], amplitudes [m, rad], sweeps and tracker.
    gains : PIDGains, optional
    substeps : int
        Plant integration steps per control tick (dimensionless).
    progress : callable, optional
    settings : LoopSettings, optional

    Returns
    -------
    BandwidthResult
        Bode data (magnitude [dB], phase [deg]) and −3 dB cut-offs [Hz] per DoF."""
    _check_against_model(model, protocol)
    settings = settings or LoopSettings()
    loop_kw = settings.loop_arguments(model)
    if gains is not None:
        loop_kw["gains"] = gains
    rate = model.controller.rate
    neutral = np.array(model.limits.neutral_pose)
    rng = np.random.default_rng(protocol.seed)
    ts, cmds, meas, segs = [], [], [], []
    t_offset = 0.0
    for d in protocol.dofs:
        for s in range(protocol.sweeps):
            for f in protocol.frequencies:
                settle, fit = protocol.segment_duration(f)
                n = int(math.ceil((settle + fit) * rate))
                t = np.arange(n) / rate
                poses = np.tile(neutral, (n, 1))
                poses[:, d] += protocol.amplitudes[d] * np.sin(2 * math.pi * f * t)
                sol = solve_ik(model, settings.filter_command(poses, rate))
                psi, _, ok = fourbar_state(model, sol.q)
                if not (sol.reachable.all() and ok.all()):
                    raise InputError(f"the {f:g} Hz command on {'xyzθ'[d]} leaves the workspace")
                plant = SimulatedPlant(model, neutral, substeps=substeps)
                run = closed_loop(model, plant, psi, **loop_kw)
                if not run.completed:
                    raise RuntimeError(f"the simulated mechanism jammed at {f:g} Hz on {'xyzθ'[d]}")
                measured = run.pose.copy()
                keep = np.ones(n, dtype=bool)
                if protocol.tracker_rate is not None:
                    # sample-and-hold at the tracker's rate: only the samples a tracker would deliver are kept
                    step = rate / protocol.tracker_rate
                    keep[:] = False
                    keep[np.unique(np.round(np.arange(0, n, step)).astype(int).clip(0, n - 1))] = True
                noise = np.empty((n, 4))
                noise[:, :3] = rng.normal(0.0, protocol.tracker_noise[0], (n, 3))
                noise[:, 3] = rng.normal(0.0, protocol.tracker_noise[1], n)
                measured += noise
                tk = t[keep] + t_offset
                ts.append(tk)
                cmds.append(poses[keep])
                meas.append(measured[keep])
                segs.append(Segment(d, f, t_offset + settle, t_offset + t[-1], s))
                t_offset += t[-1] + 1.0 / rate
                if progress is not None:
                    progress(1)
    return frequency_response(np.concatenate(ts), np.vstack(cmds), np.vstack(meas), segs)


# ----------------------------------------------------------------------------------------------- sensitivity

#: Frequencies of the sensitivity study [Hz]: dense around the paper's 9 Hz and past the model's cut-off.
STUDY_FREQUENCIES = (0.5, 2.0, 4.0, 6.0, 8.0, 9.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0, 23.0, 26.0, 30.0, 35.0, 40.0)


@dataclass(frozen=True)
class SensitivityStudy:
    """What moves the simulated z cut-off: one row per variant of the loop or the model.

    Attributes
    ----------
    dof : str
        The DoF studied ("z").
    frequencies : tuple of float [Hz]
    rows : tuple of dict
        Per variant: ``group``, ``variant``, ``cutoff_hz`` [Hz] (None above the range), ``peak_db`` [dB] (largest
        magnitude over the range re. the lowest frequency, > 0 = a resonance peak), ``magnitude_db`` [dB] (per
        frequency).
    baseline_cutoff_hz, paper_cutoff_hz : float [Hz]
        Cut-off of the baseline (project defaults) and the paper's as the caller gave it (NaN: none).
    reference : str
        What the −3 dB is measured from."""

    dof: str
    frequencies: tuple[float, ...]
    rows: tuple[dict, ...]
    baseline_cutoff_hz: float
    paper_cutoff_hz: float
    reference: str

    def to_dict(self) -> dict:
        """Plain-JSON form.

        Returns
        -------
        dict
            The fields, and ``reaches_paper``: the variants with a cut-off within 1 Hz of the paper's."""
        return {"dof": self.dof, "frequencies_hz": list(self.frequencies), "rows": [dict(r) for r in self.rows],
                "baseline_cutoff_hz": self.baseline_cutoff_hz, "paper_cutoff_hz": self.paper_cutoff_hz,
                "reference": self.reference, "reaches_paper": [r["variant"] for r in self.rows
                                                              if r["cutoff_hz"] is not None and abs(r["cutoff_hz"] - self.paper_cutoff_hz) <= 1.0]}

    def table(self) -> str:
        """The rows as aligned text (Hz, dB).

        Returns
        -------
        str
            One line per variant: group, variant, cut-off [Hz], peak [dB]."""
        lines = [f"{'group':<18}{'variant':<34}{'cut-off [Hz]':>13}{'peak [dB]':>11}"]
        for r in self.rows:
            c = "> %g" % self.frequencies[-1] if r["cutoff_hz"] is None else f"{r['cutoff_hz']:.2f}"
            lines.append(f"{r['group']:<18}{r['variant']:<34}{c:>13}{r['peak_db']:>11.2f}")
        return "\n".join(lines)

    def plot(self):  # noqa: ANN201 - matplotlib figure
        """Figure of the study (:func:`experiments.plots.plot_sensitivity`): cut-offs [Hz], magnitudes [dB].

        Returns
        -------
        matplotlib.figure.Figure"""
        from origami_haptics.experiments.plots import plot_sensitivity

        return plot_sensitivity(self)


def _variants(model: "DeviceModel", amplitude: float) -> list[tuple[str, str, "DeviceModel", LoopSettings, float, float | None, int]]:
    """(group, label, model, settings, z amplitude [m], tracker rate [Hz], substeps) of the study."""
    import dataclasses

    base = LoopSettings()

    def with_friction(k: float) -> "DeviceModel":
        return dataclasses.replace(model, motor=dataclasses.replace(model.motor, coulomb_friction=k * model.motor.coulomb_friction))

    def with_series(ks: float) -> "DeviceModel":
        return dataclasses.replace(model, mechanism=dataclasses.replace(model.mechanism, series_stiffness=ks,
                                                                         series_damping=1e-4))

    v = [("baseline", "project defaults", model, base, amplitude, None, 4),
         ("conversion", "authors' 1/(57 k_t), raw derivative", model, LoopSettings.authors(), amplitude, None, 4),
         ("conversion", "authors' 1/(57 k_t), 100 Hz filter", model, LoopSettings(conversion="authors"), amplitude, None, 4)]
    v += [("dry friction", f"× {k:g}", with_friction(k), base, amplitude, None, 4) for k in (2.0, 3.0)]
    v += [("derivative filter", "none (raw difference)", model, LoopSettings(derivative_cutoff_hz=0.0), amplitude, None, 4)]
    v += [("derivative filter", f"{f:g} Hz", model, LoopSettings(derivative_cutoff_hz=f), amplitude, None, 4) for f in (30.0, 50.0, 300.0)]
    v += [("command filter", f"{f:g} Hz", model, LoopSettings(command_filter_hz=f), amplitude, None, 4) for f in (30.0, 15.0, 10.0)]
    for ks, sub in ((0.5, 6), (0.05, 4), (0.01, 4)):
        v.append(("series compliance", f"{ks:g} N·m/rad per leg", with_series(ks), base, amplitude, None, sub))
    v += [("tracker rate", f"{r:g} Hz", model, base, amplitude, r, 4) for r in (200.0, 100.0)]
    v += [("amplitude", f"{a * 1e3:g} mm", model, base, a, None, 4) for a in (0.0005, 0.001, 0.003)]
    v += [("combined", "authors' conversion, friction × 3", with_friction(3.0), LoopSettings.authors(), amplitude, None, 4),
          ("combined", "friction × 3, 30 Hz command filter", with_friction(3.0), LoopSettings(command_filter_hz=30.0),
           amplitude, None, 4),
          ("combined", "friction × 2, 15 Hz command filter", with_friction(2.0), LoopSettings(command_filter_hz=15.0),
           amplitude, None, 4)]
    return v


def sensitivity_study(
    model: "DeviceModel", *, frequencies: tuple[float, ...] = STUDY_FREQUENCIES, amplitude: float = 0.002,
    groups: tuple[str, ...] | None = None, progress: Callable[[int], None] | None = None, paper_cutoff_hz: float = math.nan,
) -> SensitivityStudy:
    """Cut-off of z (the paper's limiting DoF) for each variant: torque → current conversion, dry friction × 1..3,
    derivative filter, command filter, series compliance, tracker rate and amplitude (one sweep, no tracker
    noise, from rest at the neutral pose). None of these is tuned into the default model; the study shows which
    of them would move the cut-off to the paper's (given as ``paper_cutoff_hz``).

    Parameters
    ----------
    model : DeviceModel
    frequencies : tuple of float [Hz]
    amplitude : float [m]
        z amplitude.
    groups : tuple of str, optional
        Restricts the study to these groups besides the baseline (e.g. for tests).
    progress : callable, optional
        Called with 1 per frequency run.
    paper_cutoff_hz : float [Hz]
        The cut-off to compare with (the paper layer passes the paper's); NaN: none.

    Returns
    -------
    SensitivityStudy"""
    from origami_haptics.experiments.frequency import cutoff_frequency

    rows = []
    base_cut = math.nan
    for group, label, m, settings, amp, tracker, sub in _variants(model, amplitude):
        if groups is not None and group not in groups and group != "baseline":
            continue
        proto = BandwidthProtocol(frequencies=tuple(frequencies), dofs=(2,), sweeps=1,
                                  amplitudes=(0.002, 0.002, amp, math.radians(14)), tracker_rate=tracker,
                                  tracker_noise=(0.0, 0.0))
        res = run_bandwidth(m, proto, substeps=sub, progress=progress, settings=settings)
        mag = res.magnitude_db[2]
        c = cutoff_frequency(res.frequencies, mag)
        if group == "baseline":
            base_cut = c
        rows.append({"group": group, "variant": label, "cutoff_hz": c if math.isfinite(c) else None,
                     "peak_db": float(np.nanmax(mag - mag[0])), "magnitude_db": [float(x) for x in mag]})
    return SensitivityStudy("z", tuple(float(f) for f in frequencies), tuple(rows), float(base_cut),
                            float(paper_cutoff_hz), REFERENCE_LEVEL)


def study_runs(frequencies: tuple[float, ...] = STUDY_FREQUENCIES, groups: tuple[str, ...] | None = None) -> int:
    """Number of frequency runs of :func:`sensitivity_study` (the length of its progress bar)."""
    from origami_haptics.model.params import default_model

    n = sum(1 for g, *_ in _variants(default_model(), 0.002) if groups is None or g in groups or g == "baseline")
    return n * len(frequencies)
