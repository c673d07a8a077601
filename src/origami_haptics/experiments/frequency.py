"""Frequency-response analysis of commanded and measured poses: sine fits, Bode data, −3 dB cut-offs.

The functions take plain time series (any sampling, regular or not), so the same code serves the simulated
device and real tracker logs.

Gain and phase at a frequency f come from a least-squares fit of y(t) ≈ a sin ωt + b cos ωt + c + d t
(ω = 2πf; the offset and a linear drift are fitted away) to the commanded and to the measured signal over the
same window; the gain is A_measured / A_commanded and the phase their difference. Sweeps are averaged as in the
paper (magnitudes and phases averaged, paper Section IV). The −3 dB cut-off is where the magnitude first falls
3 dB below its value at the lowest frequency, interpolated linearly in log-frequency.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from origami_haptics.errors import InputError

__all__ = ["SineFit", "sine_fit", "Segment", "BandwidthResult", "frequency_response", "cutoff_frequency", "DOF_NAMES"]

DOF_NAMES = ("x", "y", "z", "theta")


@dataclass(frozen=True)
class SineFit:
    """y ≈ amplitude · sin(ω t + phase) + offset + drift · t, with t the absolute time [s].

    Attributes
    ----------
    amplitude : float
        Amplitude (≥ 0) [unit of y].
    phase : float
        Phase at t = 0, wrapped to (−π, π] [rad].
    offset : float
        Offset at t = 0 [unit of y].
    drift : float
        Linear drift [unit of y per s].
    rms_residual : float
        RMS of the fit's residual [unit of y].
    """

    amplitude: float
    phase: float
    offset: float
    drift: float
    rms_residual: float


def sine_fit(t: np.ndarray, y: np.ndarray, frequency: float) -> SineFit:
    """Least-squares fit of a sinusoid of known ``frequency`` [Hz] (with offset and drift) to y(t).

    Parameters
    ----------
    t : numpy.ndarray, shape (n,)
        Sample times [s] (any spacing), covering at least one period.
    y : numpy.ndarray, shape (n,)
        Samples, in any unit (the fit's amplitude, offset and residual are in it).
    frequency : float
        Frequency of the sinusoid [Hz].

    Returns
    -------
    SineFit
        Amplitude, phase [rad], offset, drift and RMS residual.

    Raises
    ------
    ValueError
        Non-finite data, fewer than 5 samples, or a window shorter than one period.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1:
        raise InputError(f"t and y must be 1-D of one length, got {t.shape} and {y.shape}")
    if t.size < 5:
        raise InputError(f"a sine fit needs at least 5 samples, got {t.size}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise InputError("t and y must be finite")
    if not (math.isfinite(frequency) and frequency > 0):
        raise InputError(f"frequency must be a finite number > 0 Hz, got {frequency}")
    span = t[-1] - t[0]
    if span * frequency < 1 - 1e-9:
        raise InputError(f"the window ({span:.3g} s) must cover at least one period of {frequency:g} Hz")
    w = 2 * math.pi * frequency
    tc = t - t[0]
    X = np.column_stack([np.sin(w * tc), np.cos(w * tc), np.ones_like(tc), tc])
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    a, b, c, d = coef
    res = y - X @ coef
    # a sin + b cos = A sin(ωt + φ) with A = √(a² + b²), φ = atan2(b, a); referred back to absolute time t
    phase = math.atan2(b, a) - w * t[0]
    return SineFit(float(math.hypot(a, b)), float(_wrap(phase)), float(c - d * t[0]), float(d),
                   float(np.sqrt(np.mean(res**2))))


def _wrap(a: float) -> float:
    return math.pi - (math.pi - a) % (2 * math.pi)


@dataclass(frozen=True)
class Segment:
    """A window of a log in which DoF ``dof`` (0..3 = x, y, z, θ) was driven at ``frequency`` [Hz].

    Attributes
    ----------
    dof : int
        Driven DoF, 0..3 = x, y, z, θ (dimensionless index).
    frequency : float
        Drive frequency [Hz].
    t_start, t_end : float
        Window of the log that is fitted [s].
    sweep : int
        Index of the sweep this window belongs to (dimensionless; sweeps are averaged).
    """

    dof: int
    frequency: float
    t_start: float
    t_end: float
    sweep: int = 0


@dataclass(frozen=True)
class BandwidthResult:
    """Bode data per DoF, averaged over sweeps.

    Attributes
    ----------
    frequencies : numpy.ndarray, shape (F,)
        Measured frequencies, increasing [Hz].
    magnitude_db : numpy.ndarray, shape (4, F)
        20 log10(gain) averaged over sweeps (NaN where a DoF was not measured at that frequency).
    phase_deg : numpy.ndarray, shape (4, F)
        Phase of measured re. commanded [deg], unwrapped along frequency and averaged over sweeps.
    gain_sweeps, phase_sweeps : numpy.ndarray, shape (4, S, F)
        Per sweep (gain as a dimensionless ratio, phase in degrees).
    cutoff_hz : numpy.ndarray, shape (4,)
        −3 dB cut-off per DoF relative to its lowest-frequency magnitude [Hz]; +inf if it stays above within the
        range, NaN for a DoF not measured.
    notes : list of str
        Remarks on the result (e.g. a cut-off above the measured range).
    """

    frequencies: np.ndarray
    magnitude_db: np.ndarray
    phase_deg: np.ndarray
    gain_sweeps: np.ndarray
    phase_sweeps: np.ndarray
    cutoff_hz: np.ndarray
    notes: list = field(default_factory=list)

    @property
    def overall_cutoff_hz(self) -> float:
        """The device's bandwidth: the lowest cut-off over the measured DoFs."""
        c = self.cutoff_hz[np.isfinite(self.cutoff_hz) | np.isinf(self.cutoff_hz)]
        return float(np.min(c)) if c.size else math.nan

    @property
    def limiting_dof(self) -> str:
        """Name of the DoF with the lowest cut-off ("x", "y", "z" or "theta")."""
        return DOF_NAMES[int(np.argmin(np.where(np.isnan(self.cutoff_hz), np.inf, self.cutoff_hz)))]

    def as_frd(self, dof: int):  # noqa: ANN201 - control.FrequencyResponseData
        """The averaged response of one DoF as a python-control ``FrequencyResponseData``.

        Parameters
        ----------
        dof : int
            DoF index, 0..3 = x, y, z, θ (dimensionless).

        Returns
        -------
        control.FrequencyResponseData
            Complex gain (dimensionless) at the measured frequencies, given in rad/s as python-control expects.
        """
        import control

        ok = np.isfinite(self.magnitude_db[dof])
        resp = 10 ** (self.magnitude_db[dof, ok] / 20) * np.exp(1j * np.radians(self.phase_deg[dof, ok]))
        return control.frd(resp, 2 * np.pi * self.frequencies[ok])

    def to_dict(self) -> dict:
        """Plain-JSON numbers: a cut-off above the measured range is null with ``cutoff_above_range`` true.

        Returns
        -------
        dict
            Frequencies and cut-offs [Hz], magnitudes [dB] and phases [deg] per DoF name, the limiting DoF and the
            notes.
        """

        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        def clean(a: np.ndarray) -> list:
            return [num(v) for v in a.tolist()]

        return {
            "frequencies_hz": self.frequencies.tolist(),
            "magnitude_db": {n: clean(self.magnitude_db[i]) for i, n in enumerate(DOF_NAMES)},
            "phase_deg": {n: clean(self.phase_deg[i]) for i, n in enumerate(DOF_NAMES)},
            "cutoff_hz": {n: num(c) for n, c in zip(DOF_NAMES, self.cutoff_hz.tolist())},
            "cutoff_above_range": {n: bool(np.isinf(c)) for n, c in zip(DOF_NAMES, self.cutoff_hz.tolist())},
            "overall_cutoff_hz": num(self.overall_cutoff_hz),
            "limiting_dof": self.limiting_dof,
            "highest_frequency_hz": float(self.frequencies[-1]),
            "notes": list(self.notes),
        }

    def plot(self, paper_cutoff_hz: float | None = None):  # noqa: ANN201 - matplotlib figure
        """Bode plot of the result (:func:`experiments.plots.plot_bode`).

        Parameters
        ----------
        paper_cutoff_hz : float, optional
            A reference cut-off drawn as a line [Hz] (the paper layer passes the paper's 9 Hz); None: no line.

        Returns
        -------
        matplotlib.figure.Figure
            Magnitude [dB] and phase [deg] against frequency [Hz].
        """
        from origami_haptics.experiments.plots import plot_bode

        return plot_bode(self, paper_cutoff_hz)


def cutoff_frequency(frequencies: np.ndarray, magnitude_db: np.ndarray, drop_db: float = 3.0) -> float:
    """First frequency where ``magnitude_db`` falls ``drop_db`` below its first value (log-linear interpolation).

    Parameters
    ----------
    frequencies : numpy.ndarray, shape (F,)
        Frequencies, increasing [Hz].
    magnitude_db : numpy.ndarray, shape (F,)
        Magnitude [dB]; NaN entries are skipped.
    drop_db : float
        Drop below the first finite value [dB].

    Returns
    -------
    float
        Cut-off [Hz]; +inf if the magnitude never drops that far, NaN if there is no data.
    """
    f = np.asarray(frequencies, dtype=float)
    m = np.asarray(magnitude_db, dtype=float)
    ok = np.isfinite(m)
    f, m = f[ok], m[ok]
    if f.size == 0:
        return math.nan
    level = m[0] - drop_db
    below = np.flatnonzero(m <= level)
    if below.size == 0:
        return math.inf
    k = below[0]
    if k == 0:
        return float(f[0])
    lf0, lf1 = math.log(f[k - 1]), math.log(f[k])
    frac = (m[k - 1] - level) / (m[k - 1] - m[k])
    return float(math.exp(lf0 + frac * (lf1 - lf0)))


def frequency_response(
    t: np.ndarray, commanded: np.ndarray, measured: np.ndarray, segments: list[Segment]
) -> BandwidthResult:
    """Bode data from a log of commanded and measured poses (n, 4) at times t (n,), for the given segments.

    Each segment's window is fitted at its frequency on its DoF (θ in the pose's own unit); sweeps (the
    ``sweep`` index) are averaged per DoF and frequency.

    Parameters
    ----------
    t : numpy.ndarray, shape (n,)
        Time stamps, strictly increasing [s].
    commanded, measured : numpy.ndarray, shape (n, 4)
        Commanded and measured poses (x, y, z [m], θ [rad]; any one unit per DoF serves, the gain is a ratio).
    segments : list of Segment
        Windows to analyse, each with its DoF, frequency [Hz] and sweep.

    Returns
    -------
    BandwidthResult
        Bode data (magnitude [dB], phase [deg]) and −3 dB cut-offs [Hz] per DoF.
    """
    t = np.asarray(t, dtype=float)
    commanded = np.asarray(commanded, dtype=float)
    measured = np.asarray(measured, dtype=float)
    if commanded.shape != measured.shape or commanded.shape[0] != t.size or commanded.shape[-1] != 4:
        raise InputError(f"commanded {commanded.shape} and measured {measured.shape} must be (n, 4) with n = {t.size}")
    if not segments:
        raise InputError("no segments to analyse")
    if np.any(np.diff(t) <= 0):
        raise InputError("time stamps must increase strictly")
    freqs = np.array(sorted({s.frequency for s in segments}))
    nsw = max(s.sweep for s in segments) + 1
    gain = np.full((4, nsw, freqs.size), np.nan)
    phase = np.full((4, nsw, freqs.size), np.nan)
    for s in segments:
        sel = (t >= s.t_start) & (t <= s.t_end)
        tt = t[sel]
        fc = sine_fit(tt, commanded[sel, s.dof], s.frequency)
        fm = sine_fit(tt, measured[sel, s.dof], s.frequency)
        if fc.amplitude <= 0:
            raise InputError(f"segment at {s.frequency:g} Hz on DoF {DOF_NAMES[s.dof]} has no commanded motion")
        j = int(np.searchsorted(freqs, s.frequency))
        gain[s.dof, s.sweep, j] = fm.amplitude / fc.amplitude
        phase[s.dof, s.sweep, j] = math.degrees(_wrap(fm.phase - fc.phase))
    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN slices: DoFs not measured at a frequency
        mag_db = np.nanmean(20 * np.log10(gain), axis=1) if nsw > 1 else 20 * np.log10(gain[:, 0])
        # phases are unwrapped along frequency before averaging, so a lag past −180° stays a lag
        ph = np.degrees(np.unwrap(np.radians(phase), axis=-1))
        ph_mean = np.nanmean(ph, axis=1) if nsw > 1 else ph[:, 0]
    cut = np.array([cutoff_frequency(freqs, mag_db[d]) for d in range(4)])
    notes = []
    for d in range(4):
        if np.isinf(cut[d]):
            notes.append(f"{DOF_NAMES[d]}: magnitude stays within 3 dB up to {freqs[-1]:g} Hz (cut-off above the range)")
    return BandwidthResult(freqs, mag_db, ph_mean, gain, phase, cut, notes)
