"""Bandwidth (issue 13 finding 7): the analysis against python-control on a known system, the authors' loop
settings, the extended range and a reduced sensitivity study."""

import math

import control
import numpy as np
import pytest
from scipy import signal

from origami_haptics.control.pipeline import PoseCommander
from origami_haptics.experiments.bandwidth import (
    EXTENDED_FREQUENCIES, PAPER_FREQUENCIES, BandwidthProtocol, LoopSettings, authors_torque_to_current, pd_poles,
    run_bandwidth, sensitivity_study)
from origami_haptics.experiments.frequency import Segment, cutoff_frequency, frequency_response
from origami_haptics.sim.closed_loop import closed_loop
from origami_haptics.sim.plant import SimulatedPlant


def test_frequency_response_matches_python_control_on_a_known_system():
    wn, zeta = 2 * math.pi * 12.0, 0.3  # a resonant second-order system: a peak, then −40 dB/decade
    G = control.tf([wn * wn], [1, 2 * zeta * wn, wn * wn])
    sys = signal.lti([wn * wn], [1, 2 * zeta * wn, wn * wn])
    freqs = (0.5, 3.0, 8.0, 12.0, 20.0, 40.0)
    rate = 5000.0
    ts, cmd, meas, segs, t0 = [], [], [], [], 0.0
    for f in freqs:
        t = np.arange(0, 3.0 + 4 / f, 1 / rate)
        u = 1e-3 * np.sin(2 * math.pi * f * t)
        _, y, _ = signal.lsim(sys, u, t)
        c = np.zeros((t.size, 4))
        m = np.zeros((t.size, 4))
        c[:, 2], m[:, 2] = u, y
        ts.append(t + t0)
        cmd.append(c)
        meas.append(m)
        segs.append(Segment(2, f, t0 + 3.0, t0 + t[-1]))  # after 3 s the transient (τ = 44 ms) is gone
        t0 += t[-1] + 1 / rate
    res = frequency_response(np.concatenate(ts), np.vstack(cmd), np.vstack(meas), segs)
    mag, phase, _ = control.frequency_response(G, 2 * np.pi * np.array(freqs))
    assert np.allclose(res.magnitude_db[2], 20 * np.log10(mag), atol=0.02)
    assert np.allclose(res.phase_deg[2], np.degrees(np.unwrap(phase)), atol=0.3)
    # and the −3 dB point of the analysis agrees with python-control's bandwidth() on the same samples' trend
    fine = np.geomspace(0.5, 60, 4000)
    m_fine = 20 * np.log10(control.frequency_response(G, 2 * np.pi * fine)[0])
    assert math.isclose(cutoff_frequency(fine, m_fine), control.bandwidth(G) / (2 * math.pi), rel_tol=2e-3)


def test_authors_conversion_sets_the_current_of_the_first_tick(model):
    neutral = np.array(model.limits.neutral_pose)
    psi = PoseCommander(model).motor_targets(neutral)
    step = 2e-3  # rad at the gearhead output: a small error, far from saturation
    for kw, factor in (({}, 1 / (57.385 * 0.68 * 1.56e-3)), ({"torque_to_current": authors_torque_to_current(model)},
                                                              1 / (57.0 * 1.56e-3))):
        plant = SimulatedPlant(model, neutral)
        run = closed_loop(model, plant, np.tile(psi + step, (1, 1)), **kw)
        # first tick: the derivative has no history, the integral holds one tick; Kp e dominates
        e = psi + step - run.measured[0]
        expected = (0.4 * e + 1e-4 * e / 1900) * factor
        assert np.allclose(run.current[0], expected, rtol=1e-3, atol=2e-5)
    assert math.isclose(authors_torque_to_current(model) * 57.385 * 0.68 * 1.56e-3, 57.385 * 0.68 / 57, rel_tol=1e-12)


def test_loop_settings_reject_nonsense():
    with pytest.raises(ValueError, match="conversion"):
        LoopSettings(conversion="paper")
    with pytest.raises(ValueError, match="command_filter_hz"):
        LoopSettings(command_filter_hz=0.0)
    with pytest.raises(ValueError, match="derivative_cutoff_hz"):
        LoopSettings(derivative_cutoff_hz=-1.0)


def test_pd_loop_explains_the_cutoff_order(model):
    pd = pd_poles(model)
    # J s² + Kd s + Kp with J = N² J_rotor: independent numbers, ζ = Kd / (2 √(Kp J))
    J = 57.385**2 * 1.83e-9
    assert math.isclose(pd["damping_ratio"], 0.004 / (2 * math.sqrt(0.4 * J)), rel_tol=1e-12)
    w = 2 * math.pi * pd["pd_cutoff_hz"]
    assert math.isclose(abs(0.4 / (0.4 - J * w * w + 1j * 0.004 * w)), 1 / math.sqrt(2), rel_tol=1e-3)
    assert 18 < pd["pd_cutoff_hz"] < 19.5 and pd["pd_filtered_cutoff_hz"] < pd["pd_cutoff_hz"]


def test_the_extended_range_measures_the_cutoff_near_15_hz(model):
    assert EXTENDED_FREQUENCIES[: len(PAPER_FREQUENCIES)] == PAPER_FREQUENCIES and EXTENDED_FREQUENCIES[-1] >= 40
    proto = BandwidthProtocol(frequencies=(1.0, 10.0, 15.0, 25.0, 40.0), dofs=(0,), sweeps=1, tracker_noise=(0.0, 0.0))
    res = run_bandwidth(model, proto)
    # x: at the edge of the paper's 0.1-15 Hz (15.3 Hz with the dry friction after the gearhead, 14.9 Hz with it
    # before, issue 26 item 11); measured either way, not reported as "above the range"
    assert 14.0 < res.cutoff_hz[0] < 40.0  # finite: measured, not "above the range"


def test_reduced_sensitivity_study(model):
    study = sensitivity_study(model, frequencies=(1.0, 8.0, 12.0, 16.0, 24.0), groups=("dry friction",))
    d = study.to_dict()
    assert [r["group"] for r in d["rows"]] == ["baseline", "dry friction", "dry friction"]
    cuts = [r["cutoff_hz"] for r in d["rows"]]
    assert all(c is not None for c in cuts) and cuts[0] > cuts[1] > cuts[2]  # friction ×1, ×2, ×3 lower it
    assert "lowest" in d["reference"]
    fig = study.plot()
    assert len(fig.axes) == 2
    assert "dry friction" in study.table()
