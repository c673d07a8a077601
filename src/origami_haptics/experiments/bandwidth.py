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

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["BandwidthProtocol", "PAPER_FREQUENCIES", "run_bandwidth", "PAPER_BANDWIDTH", "pd_poles"]

PAPER_FREQUENCIES = (0.1, 0.25, 0.5) + tuple(float(f) for f in range(1, 16))
#: Paper Section IV: all DoFs differ; the overall limit is z, −3 dB at 9 Hz.
PAPER_BANDWIDTH = {"overall_cutoff_hz": 9.0, "limiting_dof": "z"}


@dataclass(frozen=True)
class BandwidthProtocol:
    """Settings of the bandwidth experiment (SI units).

    ``amplitudes`` per DoF (x, y, z [m], θ [rad]); ``cycles``: periods fitted per frequency (at least ``min_fit``
    seconds); ``settle``: periods discarded first (at least ``min_settle`` seconds); tracker noise is the standard
    deviation per sample; ``tracker_rate`` None = every control tick.
    """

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
            raise ValueError("the protocol needs at least one frequency")
        for f in self.frequencies:
            if not (math.isfinite(f) and f > 0):
                raise ValueError(f"frequencies must be finite and > 0 Hz, got {f}")
        for a in self.amplitudes:
            if not (math.isfinite(a) and a > 0):
                raise ValueError(f"amplitudes must be finite and > 0, got {a}")
        if not self.dofs or any(d not in (0, 1, 2, 3) for d in self.dofs):
            raise ValueError(f"dofs must be a subset of 0..3 (x, y, z, θ), got {self.dofs}")
        if isinstance(self.sweeps, bool) or not isinstance(self.sweeps, int) or self.sweeps < 1:
            raise ValueError(f"sweeps must be a positive integer, got {self.sweeps!r}")
        for name in ("cycles", "min_fit", "settle", "min_settle"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")
        if self.cycles < 1:
            raise ValueError(f"cycles must be at least 1 (a sine fit needs a full period), got {self.cycles}")
        if self.tracker_rate is not None and not (math.isfinite(self.tracker_rate) and self.tracker_rate > 0):
            raise ValueError(f"tracker_rate must be finite and > 0 Hz, got {self.tracker_rate}")
        if any(not (math.isfinite(s) and s >= 0) for s in self.tracker_noise):
            raise ValueError(f"tracker_noise must be finite and >= 0, got {self.tracker_noise}")

    def segment_duration(self, f: float) -> tuple[float, float]:
        """(settle, fit) durations [s] at frequency f."""
        return max(self.settle / f, self.min_settle), max(self.cycles / f, self.min_fit)


def pd_poles(model: "DeviceModel", gains: PIDGains | None = None) -> dict[str, float]:
    """What sets the simulated bandwidth: the PD loop on the reflected rotor inertia J = N² J_rotor.

    Characteristic equation J s² + Kd s + Kp = 0 (the torque command reaches the output as Kp e + Kd ė when the
    motor drives the load; the integral gain is negligible at these frequencies); returns J, ζ, ω_n and the
    slow pole in Hz.
    """
    g = gains or PIDGains.from_model(model)
    J = model.gearhead.ratio**2 * model.motor.rotor_inertia
    wn = math.sqrt(g.kp / J)
    zeta = g.kd / (2 * math.sqrt(g.kp * J))
    disc = complex(zeta * zeta - 1) ** 0.5
    slow = abs((-zeta + disc.real) * wn) if zeta >= 1 else zeta * wn
    return {"reflected_inertia": J, "damping_ratio": zeta, "natural_hz": wn / (2 * math.pi),
            "slow_pole_hz": slow / (2 * math.pi)}


def _check_against_model(model: "DeviceModel", proto: BandwidthProtocol) -> None:
    rate = model.controller.rate
    sample = proto.tracker_rate or rate
    for f in proto.frequencies:
        if f >= rate / 2:
            raise ValueError(f"{f:g} Hz is at or above the Nyquist rate of the {rate:g} Hz control loop")
        if f >= sample / 2:
            raise ValueError(f"{f:g} Hz is at or above the Nyquist rate of the {sample:g} Hz tracker")
    neutral = np.array(model.limits.neutral_pose)
    for d in proto.dofs:
        for sgn in (1, -1):
            p = neutral.copy()
            p[d] += sgn * proto.amplitudes[d]
            sol = solve_ik(model, p)
            if not sol.reachable:
                unit, scale = ("°", 180 / math.pi) if d == 3 else ("mm", 1e3)
                raise ValueError(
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
) -> BandwidthResult:
    """The paper's bandwidth protocol on the simulated device (PID at the model's loop rate, no finger).

    Each (DoF, sweep, frequency) runs from rest at the neutral pose: a settling part is discarded, the rest is
    fitted. ``progress`` is called with 1 after each run.
    """
    _check_against_model(model, protocol)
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
                sol = solve_ik(model, poses)
                psi, _, ok = fourbar_state(model, sol.q)
                if not (sol.reachable.all() and ok.all()):
                    raise ValueError(f"the {f:g} Hz command on {'xyzθ'[d]} leaves the workspace")
                plant = SimulatedPlant(model, neutral, substeps=substeps)
                run = closed_loop(model, plant, psi, gains=gains)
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
