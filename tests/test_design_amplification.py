"""The rotation amplification r as a model field (issue 24): pose θ is the tactor's and the plate turns θ/r.

Checked against the definition, not the code's own numbers: a lossless stage θ_tactor = r θ_plate means the legs
of the r-model at tactor θ are those of the plate model (r = 1) at θ/r; the Jacobian's θ row is r times the plate's
(chain rule), finite differences agree; by virtual work a tactor torque M needs the leg torques of a plate torque
r M; FK returns r times the plate's θ; the TOML file round-trips r; the simulated plant sees I_plate / r².
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import origami_haptics as oh
from origami_haptics.mechanism import kinematics as kin
from origami_haptics.mechanism.compiled import load_model
from origami_haptics.mechanism.statics import joint_torques
from origami_haptics.model.io import save_model

PLATE = oh.default_model()


def with_r(r: float):
    return dataclasses.replace(PLATE, geometry=dataclasses.replace(PLATE.geometry, rotation_amplification=r))


@settings(max_examples=25, deadline=None)
@given(r=st.floats(1.2, 3.0), x=st.floats(-3e-3, 3e-3), y=st.floats(-3e-3, 3e-3), z=st.floats(-30e-3, -22e-3),
       th=st.floats(-0.3, 0.3))
def test_tactor_pose_is_the_plate_pose_at_theta_over_r(r, x, y, z, th):
    m = with_r(r)
    plate_pose = np.array([x, y, z, th])
    tactor_pose = np.array([x, y, z, th * r])
    np.testing.assert_allclose(kin.ik(m, tactor_pose), kin.ik(PLATE, plate_pose), rtol=0, atol=1e-12)
    J_t, J_p = kin.jacobian(m, tactor_pose), kin.jacobian(PLATE, plate_pose)
    np.testing.assert_allclose(J_t[:3], J_p[:3], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(J_t[3], r * J_p[3], rtol=1e-10, atol=1e-14)
    # virtual work: M at the tactor is r M at the plate
    M = 0.002
    np.testing.assert_allclose(joint_torques(m, tactor_pose, [0.1, -0.2, 0.5, M]),
                               joint_torques(PLATE, plate_pose, [0.1, -0.2, 0.5, r * M]), rtol=1e-9, atol=1e-15)


def test_fk_returns_the_tactor_angle_and_finite_differences_agree():
    r = 1.8
    m = with_r(r)
    pose = np.array([0.002, -0.0015, -0.021, np.radians(10) * r])
    q = kin.ik(m, pose)
    np.testing.assert_allclose(kin.fk(m, q), pose, atol=1e-10)
    plate = kin.fk(PLATE, q)
    assert plate[3] == pytest.approx(pose[3] / r, abs=1e-10)
    errs = kin.check_jacobians(m, pose)
    assert max(errs.values()) < 1e-6, errs


def test_r_round_trips_through_toml_and_defaults_to_one(tmp_path):
    assert PLATE.geometry.rotation_amplification == 1.0
    m = with_r(2.25)
    f = tmp_path / "m.toml"
    save_model(m, f)
    assert "rotation_amplification = 2.25" in f.read_text(encoding="utf-8")
    assert load_model(f).geometry.rotation_amplification == 2.25
    with pytest.raises(ValueError, match="rotation_amplification"):
        dataclasses.replace(PLATE.geometry, rotation_amplification=0.0)


def test_plant_sees_the_plate_inertia_over_r_squared():
    from origami_haptics.sim import plant

    r = 2.0
    p1, p2 = plant.pack_plant(PLATE), plant.pack_plant(with_r(r))
    k = plant._IP
    assert p2[k] == pytest.approx(p1[k] / r**2, rel=1e-15)
