"""Actuators, simulated plant, PID and the bandwidth analysis."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import origami_haptics as oh
from origami_haptics.sim import actuators as act
from origami_haptics.experiments.frequency import Segment, cutoff_frequency, frequency_response, sine_fit
from origami_haptics.control.pid import PID, PIDGains
from origami_haptics.control.pipeline import PoseCommander, TaskBox
from origami_haptics.sim.closed_loop import closed_loop, step_response
from origami_haptics.experiments.bandwidth import BandwidthProtocol, pd_poles, run_bandwidth
from origami_haptics.sim.plant import SimulatedPlant



# ----------------------------------------------------------------------------------------------- actuators


def test_motor_step_response_against_the_analytic_solution(model):
    m = model.motor
    t = np.linspace(0, 0.05, 201)
    r = act.motor_voltage_step(model, 3.0, t)
    # second-order linear system: eigenvalues of [[-R/L, -k/L], [k/J, 0]] (no viscous friction)
    R, L, k, J = m.resistance, m.inductance, m.torque_constant, m.rotor_inertia
    lam = np.roots([1.0, R / L, k * k / (L * J)])
    l1, l2 = lam.real
    w_ss = 3.0 / k
    w = w_ss * (1 + (l2 * np.exp(l1 * t) - l1 * np.exp(l2 * t)) / (l1 - l2))
    assert np.allclose(r.speed, w, rtol=1e-6, atol=1e-6 * w_ss)
    # mechanical time constant R J / k²: 63.2 % of the final speed
    tau_m = R * J / k**2
    assert np.interp(tau_m, t, r.speed) == pytest.approx(w_ss * (1 - math.exp(-1)), rel=2e-3)


def test_stall_current_and_torque(model):
    r = act.motor_voltage_step(model, model.motor.nominal_voltage, np.array([1e-3]), locked=True)
    assert r.current[0] == pytest.approx(model.motor.stall_current, rel=0.01)  # 3 V / 8.92 Ω = 0.336 A
    assert r.current[0] * model.motor.torque_constant == pytest.approx(model.motor.stall_torque, rel=0.01)


def test_gear_efficiency_by_power_flow(model):
    n, eta = model.gearhead.ratio, model.gearhead.efficiency
    assert act.gear_output_torque(n, eta, 1e-3, 1.0) == pytest.approx(eta * n * 1e-3)
    assert act.gear_output_torque(n, eta, 1e-3, -1.0) == pytest.approx(n * 1e-3 / eta)


@given(st.floats(-0.5, 0.5))
def test_dac_never_exceeds_the_limit_and_quantises(model, command):
    lim = model.amplifier.current_limit
    i = act.dac_current(command, lim, model.amplifier.transconductance, model.daq.dac_range, model.daq.dac_bits)
    assert abs(i) <= lim
    lsb = 2 * model.daq.dac_range / 2**model.daq.dac_bits * model.amplifier.transconductance
    assert abs(i / lsb - round(i / lsb)) < 1e-6
    if abs(command) < lim - lsb:
        assert abs(i - command) <= lsb / 2 + 1e-12
    assert act.dac_current(float("nan"), lim, 0.1, 5.0, 16) == 0.0


def test_encoder_quantisation(model):
    cpt, n = model.encoder.counts_per_turn, model.gearhead.ratio
    lsb = 2 * math.pi / (cpt * n)
    angles = np.linspace(0, 0.01, 1000)
    seen = np.array([act.counts_to_output_angle(act.encoder_counts(a * n, cpt), cpt, n) for a in angles])
    assert np.all(np.abs(seen - angles) < lsb) and np.all(seen <= angles + 1e-15)
    steps = np.diff(np.unique(seen))
    assert np.allclose(steps, lsb)


# ----------------------------------------------------------------------------------------------- plant


def test_plant_without_control_cannot_gain_energy(model):
    neutral = np.array(model.limits.neutral_pose)
    # the pad's rest 1 mm above the tactor: pressed 1 mm (a unilateral pad below its rest would carry nothing)
    plant = SimulatedPlant(model, neutral, fingerpad_rest=neutral + np.array([0, 0, -0.001, 0.05]))
    assert plant.fingerpad_wrench()[2] > 1.5
    plant.state[4:8] = [3.0, -2.0, 1.0, 2.5]  # initial motor speeds [rad/s]
    e = [plant.energy()]
    for _ in range(2000):
        assert plant.step(np.zeros(4))
        e.append(plant.energy())
    e = np.array(e)
    assert np.all(np.diff(e) <= 1e-12 * abs(e[0]) + 1e-15)
    assert e[-1] < e[0]


def test_plant_with_series_compliance_is_passive(model):
    import dataclasses

    soft = dataclasses.replace(model, mechanism=dataclasses.replace(model.mechanism, series_stiffness=0.5, series_damping=1e-4))
    neutral = np.array(model.limits.neutral_pose)
    with pytest.raises(ValueError, match="substeps"):
        SimulatedPlant(soft, neutral, substeps=1)
    plant = SimulatedPlant(soft, neutral, substeps=64)
    plant.state[4:8] = [3.0, -2.0, 1.0, 2.5]
    e0 = plant.energy()
    for _ in range(500):
        assert plant.step(np.zeros(4))
    assert plant.energy() <= e0 + 1e-9 * abs(e0)


def test_constant_current_accelerates_as_predicted(model):
    neutral = np.array(model.limits.neutral_pose)
    plant = SimulatedPlant(model, neutral, substeps=8)
    i = 0.06  # above the 23 mA that the dry friction (no-load current) takes
    n_ticks = 10
    for _ in range(n_ticks):
        plant.step(np.full(4, i))
    t = n_ticks / model.controller.rate
    n, eta, kt = model.gearhead.ratio, model.gearhead.efficiency, model.motor.torque_constant
    mech = model.mechanism
    q = oh.ik(model, neutral)
    Jpsi = oh.jacobian_motor(model, neutral)
    rate = oh.motor_angle_rate(model, q)
    # M ω̇ = τ: rotors N² J, legs J_leg/(dψ/dq)², plate Jψᵀ diag(m, m, m, I) Jψ; gravity on the plate Jψᵀ (0, 0, −m g, 0)
    M = np.diag(n * n * model.motor.rotor_inertia + mech.leg_inertia / rate**2)
    M += Jpsi.T @ np.diag([mech.plate_mass] * 3 + [mech.plate_inertia]) @ Jpsi
    # the dry friction acts on the motor shaft, before the gear: η N (k_t i − τ_c) at the output (motoring)
    torque = eta * n * (kt * i - model.motor.coulomb_friction) + Jpsi.T @ np.array([0, 0, -mech.plate_mass * mech.gravity, 0])
    w = plant.snapshot().motor_speed
    assert np.allclose(w, np.linalg.solve(M, torque) * t, rtol=0.01)


def test_encoder_reads_the_plant(model):
    plant = SimulatedPlant(model)
    assert np.all(plant.encoder_counts() == 0)
    plant.state[0] += (2 * math.pi + 1e-9) / model.gearhead.ratio  # one motor turn (and a hair) on leg 1
    assert plant.encoder_counts()[0] == model.encoder.counts_per_turn


# ----------------------------------------------------------------------------------------------- PID


def test_pid_saturates_and_does_not_wind_up(model):
    pid = PID(model)
    lim = model.amplifier.current_limit
    for _ in range(5000):
        out = pid.update(np.full(4, 1.0), np.zeros(4))  # a huge error: saturated the whole time
        assert np.all(np.abs(out) <= lim)
    assert np.allclose(out, lim)
    assert np.allclose(pid.integral, 0.0)  # no integration into saturation
    # small errors integrate, and the integral is clamped
    pid2 = PID(model, PIDGains.from_model(model, kp=0.0, kd=0.0, ki=1e-9))
    for _ in range(200000):
        pid2.update(np.full(4, 0.01), np.zeros(4))
    assert np.allclose(pid2.integral, model.controller.integral_clamp)


def test_pid_never_outputs_nan(model):
    pid = PID(model)
    out = pid.update([0.0, np.nan, 0.0, 0.0], np.zeros(4))
    assert np.all(out == 0.0) and pid.faults == 1
    out = pid.update(np.zeros(4), [np.inf, 0.0, 0.0, 0.0])
    assert np.all(out == 0.0) and pid.faults == 2


def test_derivative_filter_cutoff(model):
    # The filter's pole: a measurement ramp's derivative reaches 1 − e^{-1} of its value after 1/(2π f_c) s.
    g = PIDGains.from_model(model, kp=0.0, ki=0.0, kd=1.0, derivative_cutoff=50.0)
    pid = PID(model, g)
    rate = g.rate
    tau = 1 / (2 * math.pi * 50.0)
    n = int(round(tau * rate))
    slope = -1e-3  # rad/s of measurement → +1e-3 N·m of derivative torque
    out = None
    for k in range(n + 1):
        out = pid.update(np.zeros(4), np.full(4, slope * k / rate))
    torque = out[0] * model.gearhead.ratio * model.gearhead.efficiency * model.motor.torque_constant
    assert torque == pytest.approx(1e-3 * (1 - math.exp(-n / rate / tau)), rel=0.05)


@pytest.mark.parametrize("bad", [dict(kp=float("nan")), dict(kd=-1.0), dict(rate=0.0), dict(derivative_cutoff=2000.0)])
def test_bad_gains(model, bad):
    with pytest.raises(ValueError):
        PIDGains.from_model(model, **bad)


def test_pid_holds_a_pose_under_a_fingerpad_load(model):
    # The finger presses 1 mm into the tactor: 1.58 N along −z on the device. With Ki ≈ 0 over 1.5 s the loop is
    # proportional: motor-angle error ≈ Jψᵀ w / Kp, within the dry-friction band N τ_c / Kp and one encoder count.
    neutral = np.array(model.limits.neutral_pose)
    rest = neutral + np.array([0, 0, -0.001, 0])
    plant = SimulatedPlant(model, neutral, fingerpad_rest=rest)
    psi = PoseCommander(model).motor_targets(neutral)
    run = closed_loop(model, plant, np.tile(psi, (int(1.5 * model.controller.rate), 1)))
    assert run.completed
    p_end = run.pose[-1]
    q = oh.ik(model, p_end)
    Jpsi = oh.jacobian_motor(model, p_end, q)
    fp = model.fingerpad
    w = -np.array([fp.stiffness, fp.stiffness, fp.stiffness, fp.torsional_stiffness]) * (p_end - rest)
    w[2] -= model.mechanism.plate_mass * model.mechanism.gravity
    # motoring/backdriving: holding against the pad, the motors are backdriven-static; take the torque as commanded
    expected_error = -(Jpsi.T @ w) / model.controller.kp
    actual_error = psi - run.motor[-1]
    band = model.gearhead.ratio * model.motor.coulomb_friction / model.controller.kp + 2 * math.pi / (512 * model.gearhead.ratio)
    assert np.all(np.abs(actual_error - expected_error) <= band / model.gearhead.efficiency + 1e-4)
    assert abs(p_end[2] - neutral[2]) < 3e-4  # the pose is held to a fraction of a millimetre


def test_step_response_settles(model):
    run, target = step_response(model, [0.0, 0.0, 0.001, 0.0], 0.3)
    assert run.completed
    assert np.all(np.abs(run.current) <= model.amplifier.current_limit)
    assert np.max(np.abs(run.pose[-1] - target)[:3]) < 1e-4
    fig = run.plot(target)
    assert len(fig.axes) == 3


# ----------------------------------------------------------------------------------------------- pipeline


def test_projection_is_in_task_space_and_consistent(model):
    cmd = PoseCommander(model)
    inside = np.array(model.limits.neutral_pose) + np.array([0.001, 0.001, 0.001, 0.1])
    assert np.array_equal(cmd.project(inside), inside)
    far = np.array(model.limits.neutral_pose) + np.array([0.05, 0.0, 0.0, 0.0])
    p = cmd.project(far)
    assert p[0] == pytest.approx(cmd.box.high[0]) and p[1:] == pytest.approx(far[1:])
    assert oh.solve_ik(model, p).reachable
    # a box larger than the workspace: the projection stops where the legs still reach, on the way from neutral
    big = PoseCommander(model, TaskBox.around(model.limits.neutral_pose, [0.05, 0.05, 0.05, 1.0]))
    p2 = big.project(far)
    assert oh.solve_ik(model, p2).reachable and p2[0] > 0.005
    assert not oh.solve_ik(model, p2 + np.array([1e-4, 0, 0, 0])).reachable


def test_wrench_to_pose_uses_the_skin_stiffness(model):
    cmd = PoseCommander(model)
    p = cmd.pose_for_wrench([0.0, 0.0, 1.58, 0.0])
    assert p - np.array(model.limits.neutral_pose) == pytest.approx([0, 0, 0.001, 0])


# ----------------------------------------------------------------------------------------------- analysis


@given(st.floats(0.1, 20.0), st.floats(0.1, 3.0), st.floats(-3.0, 3.0))
def test_sine_fit_recovers_amplitude_and_phase(f, amp, phase):
    t = np.linspace(0.0, 3.0 / f, 600)
    rng = np.random.default_rng(0)
    y = amp * np.sin(2 * np.pi * f * t + phase) + 0.3 + 0.05 * t + rng.normal(0, 0.001 * amp, t.size)
    fit = sine_fit(t, y, f)
    assert fit.amplitude == pytest.approx(amp, rel=2e-3)
    assert abs(math.remainder(fit.phase - phase, 2 * math.pi)) < 3e-3


def test_sine_fit_bad_input():
    t = np.linspace(0, 1, 50)
    with pytest.raises(ValueError, match="at least one period"):
        sine_fit(t, np.sin(t), 0.5)
    with pytest.raises(ValueError, match="finite"):
        sine_fit(t, np.full(50, np.nan), 2.0)


def test_analysis_matches_python_control_on_a_known_system():
    control = pytest.importorskip("control")
    wn, zeta = 2 * np.pi * 8.0, 0.3
    sys = control.tf([wn**2], [1, 2 * zeta * wn, wn**2])
    freqs = [0.5, 2.0, 5.0, 8.0, 12.0, 20.0]
    ts, cmds, meas, segs = [], [], [], []
    offset = 0.0
    for f in freqs:
        t = np.arange(0, 3.0 / f + 1.0, 1 / 2000)
        u = np.sin(2 * np.pi * f * t)
        y = control.forced_response(sys, t, u).outputs
        c = np.zeros((t.size, 4))
        m = np.zeros((t.size, 4))
        c[:, 2], m[:, 2] = u, y
        ts.append(t + offset)
        cmds.append(c)
        meas.append(m)
        segs.append(Segment(2, f, offset + 1.0, offset + t[-1]))
        offset += t[-1] + 1.0
    res = frequency_response(np.concatenate(ts), np.vstack(cmds), np.vstack(meas), segs)
    resp = control.frequency_response(sys, 2 * np.pi * np.array(freqs))
    mag = 20 * np.log10(np.abs(resp.complex).ravel())
    ph = np.degrees(np.unwrap(np.angle(resp.complex).ravel()))
    assert np.allclose(res.magnitude_db[2], mag, atol=0.05)
    assert np.allclose(res.phase_deg[2], ph, atol=0.5)
    # cut-off against the exact −3 dB point of the second-order system, found densely with python-control
    fd = np.linspace(0.5, 30, 20000)
    md = 20 * np.log10(np.abs(control.frequency_response(sys, 2 * np.pi * fd).complex).ravel())
    exact = fd[np.argmax(md <= md[0] - 3)]
    assert cutoff_frequency(freqs, mag) == pytest.approx(exact, rel=0.1)
    frd = res.as_frd(2)
    assert np.allclose(np.abs(frd.complex).ravel(), 10 ** (mag / 20), rtol=0.01)


def test_bandwidth_protocol_rejects_bad_input(model):
    with pytest.raises(ValueError, match="Nyquist"):
        run_bandwidth(model, BandwidthProtocol(frequencies=(1.0, 1000.0)))
    with pytest.raises(ValueError, match="Nyquist rate of the 30 Hz tracker"):
        run_bandwidth(model, BandwidthProtocol(frequencies=(1.0, 15.0), tracker_rate=30.0))
    with pytest.raises(ValueError, match="leaves the workspace"):
        run_bandwidth(model, BandwidthProtocol(amplitudes=(0.03, 0.002, 0.002, 0.2)))
    with pytest.raises(ValueError, match="finite"):
        BandwidthProtocol(frequencies=(float("nan"),))
    with pytest.raises(ValueError, match="sweeps"):
        BandwidthProtocol(sweeps=0)


def test_bandwidth_on_the_simulated_device(model):
    proto = BandwidthProtocol(frequencies=(0.5, 2.0, 8.0, 15.0, 25.0, 40.0), dofs=(2,), sweeps=2)
    res = run_bandwidth(model, proto)
    assert res.gain_sweeps.shape == (4, 2, 6)
    # near-unity gain at low frequency, falling with frequency, phase lagging more and more
    assert abs(res.magnitude_db[2, 0]) < 0.5
    assert np.all(np.diff(res.magnitude_db[2]) < 0.05)
    assert np.all(np.diff(res.phase_deg[2]) < 0)
    # the cut-off lies near the PD loop's slow pole (what the model says sets it)
    assert 0.5 * pd_poles(model)["slow_pole_hz"] < res.cutoff_hz[2] < 1.5 * pd_poles(model)["slow_pole_hz"]
    assert np.isnan(res.cutoff_hz[0])  # x not measured


def test_backlash_is_a_dead_zone_and_passive(model):
    import dataclasses

    # without gravity, so that nothing but the spring could move the light link side
    soft = dataclasses.replace(model, mechanism=dataclasses.replace(model.mechanism, series_stiffness=0.5, gravity=0.0))
    neutral = np.array(model.limits.neutral_pose)
    with pytest.raises(ValueError, match="series stiffness"):
        SimulatedPlant(model, neutral, backlash=True)
    plant = SimulatedPlant(soft, neutral, substeps=64, backlash=True)
    play = model.gearhead.backlash
    plant.state[0] += 0.4 * play  # inside the play: no spring torque, the link side does not follow
    link0 = plant.snapshot().link_angle[0]
    e0 = plant.energy()
    for _ in range(50):
        plant.step(np.zeros(4))
    assert abs(plant.snapshot().link_angle[0] - link0) < 1e-3 * play
    assert plant.energy() <= e0 + 1e-12
    plant.state[0] += 0.6 * play  # now past the play: the spring pulls the link side along
    for _ in range(50):
        plant.step(np.zeros(4))
    assert plant.snapshot().link_angle[0] - link0 > 0.05 * play


def test_feedforward_current_holds_the_wrench(model):
    cmd = PoseCommander(model)
    pose = np.array(model.limits.neutral_pose)
    i = cmd.feedforward_current(pose, [0.0, 0.0, 0.5, 0.0])
    assert np.allclose(oh.wrench_from_currents(model, pose, i), [0, 0, 0.5, 0], atol=1e-9)
    assert np.all(np.abs(cmd.feedforward_current(pose, [0.0, 0.0, 50.0, 0.0])) <= model.amplifier.current_limit)


def test_tracking_response_follows_a_slow_circle(model):
    from origami_haptics.sim.closed_loop import tracking_response

    t = np.arange(0, 1.0, 1 / model.controller.rate)
    neutral = np.array(model.limits.neutral_pose)
    traj = neutral + np.column_stack([0.002 * np.sin(2 * np.pi * t), 0.002 * (np.cos(2 * np.pi * t) - 1), 0 * t, 0 * t])
    run = tracking_response(model, traj)
    assert run.completed
    assert np.max(np.abs(run.pose[200:, :2] - traj[200:, :2])) < 2e-4  # within 0.2 mm at 1 Hz


def test_plant_misuse_raises_the_package_errors(model):
    """Bad arguments are InputError, a model that cannot carry backlash a ModelError, a fingerpad switched on in a
    plant built without one a DeviceStateError: all OrigamiHapticsError, naming the value."""
    import dataclasses

    from origami_haptics.errors import DeviceStateError, InputError, ModelError

    neutral = np.array(model.limits.neutral_pose)
    for bad in (0, -2, 2.5, True):
        with pytest.raises(InputError, match="substeps"):
            SimulatedPlant(model, neutral, substeps=bad)
    stiff0 = dataclasses.replace(model, mechanism=dataclasses.replace(model.mechanism, series_stiffness=0.0))
    with pytest.raises(ModelError, match="series stiffness"):
        SimulatedPlant(stiff0, neutral, backlash=True)
    with pytest.raises(DeviceStateError, match="without a fingerpad"):
        SimulatedPlant(model, neutral).set_fingerpad(True)


def test_position_loop_margins_agree_with_the_closed_loop_poles(model):
    """Issue 26 item 13: the stated margins of the position loop (linearised at the neutral pose, pad in contact).
    Cross-checked two ways that share only the plant matrices: the gain margin from the frequency response must be
    where the closed loop's discrete poles (state space, PID as pid_step runs it) leave the unit circle."""
    import dataclasses

    from origami_haptics.experiments import tracking as T

    r = T.position_loop_margins(model)
    assert r.spectral_radius < 1.0  # stable
    assert np.all(r.gain_margin_db > 10.0) and np.all(r.phase_margin_deg > 30.0)
    assert r.coupled_gain_margin_db > 10.0
    M, C, K = T._leg_matrices(model, True)
    g = 10 ** (r.gain_margin_db[0] / 20)
    c = model.controller

    def rho(f):
        m2 = dataclasses.replace(model, controller=dataclasses.replace(c, kp=c.kp * f, kd=c.kd * f, ki=c.ki * f))
        return T._spectral_radius(m2, M[:1, :1], C[:1, :1], K[:1, :1])

    assert rho(0.98 * g) < 1.0 < rho(1.02 * g)
