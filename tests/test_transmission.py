"""Four-bar transmission: reference angles, loop closure, inverse, dψ/dq."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import origami_haptics as oh

legs = st.lists(st.floats(np.radians(27), np.radians(87)), min_size=4, max_size=4).map(np.array)


@pytest.mark.parametrize("q_deg, psi_deg", [(74.43, 83.2), (27.0, -27.9), (87.0, 105.6)])
def test_reference_angles(model, q_deg, psi_deg):
    # docs/device-facts.md §2 derived checks (one decimal)
    psi = oh.motor_angles(model, np.radians([q_deg] * 4))
    assert np.allclose(np.degrees(psi), psi_deg, atol=0.05)


@given(legs)
def test_loop_closes(model, q):
    fb = model.fourbar
    psi = oh.motor_angles(model, q)
    t = q - fb.motor_offset + fb.leg_offset
    pp = psi - fb.motor_offset
    # the four-bar's own geometry: leg link tip and crank tip are one coupler length apart
    leg_tip = fb.leg_link * np.stack([np.cos(t), np.sin(t)], -1)
    crank_tip = np.array([fb.ground, 0.0]) + fb.motor_link * np.stack([np.cos(pp), np.sin(pp)], -1)
    assert np.allclose(np.linalg.norm(leg_tip - crank_tip, axis=-1), fb.coupler, atol=1e-15)


@given(legs)
def test_inverse_round_trip(model, q):
    assert np.allclose(oh.leg_angles(model, oh.motor_angles(model, q)), q, atol=1e-12)


@given(legs)
def test_rate_matches_central_differences(model, q):
    h = 1e-7
    fd = (oh.motor_angles(model, q + h) - oh.motor_angles(model, q - h)) / (2 * h)
    assert np.allclose(oh.motor_angle_rate(model, q), fd, rtol=1e-6)


def test_rate_range_in_the_working_range(model):
    # docs/device-facts.md §2: dψ/dq ≈ 1.8 to 2.4 in the working range. From the same loop closure we get 2.56 at 40°,
    # 2.23 at 45°, a minimum of 1.72 near 70° and 1.84 at 85° (the rate is checked against differences above).
    q = np.radians(np.linspace(40, 85, 46))
    r = oh.motor_angle_rate(model, np.repeat(q[:, None], 4, 1))[:, 0]
    assert 1.7 < r.min() < 1.75 and 2.5 < r.max() < 2.6
    assert np.degrees(q[np.argmin(r)]) == pytest.approx(70, abs=3)


def test_out_of_range_names_the_leg(model):
    with pytest.raises(oh.TransmissionError, match="leg 3"):
        oh.motor_angles(model, np.radians([50, 50, 175, 50]))
    with pytest.raises(ValueError, match="psi must be finite"):
        oh.leg_angles(model, [0, 0, np.nan, 0])
