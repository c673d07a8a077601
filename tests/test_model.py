"""Device model: values, TOML round trip, validation rules."""

import dataclasses
import math

import numpy as np
import pytest

import origami_haptics as oh
from origami_haptics.model import describe, model_to_dict


def test_default_values_are_the_paper_device_in_si(model):
    g = model.geometry
    assert (g.arm_length, g.rod_length, g.plate_length, g.plate_bar_length) == (0.0175, 0.015, 0.0075, 0.0175)
    assert (g.plate_offset_x, g.plate_offset_y) == (0.01215, 0.00497)
    P = np.array(g.joint_centres)
    assert P.shape == (4, 3) and np.allclose(np.abs(P[:, :2]), 0.01485)
    assert np.allclose(np.degrees(g.arm_directions), [45, 135, 225, 315])
    assert math.isclose(math.degrees(model.limits.leg_angle_min), 27)
    assert math.isclose(math.degrees(model.limits.leg_angle_max), 87)
    assert model.gearhead.ratio == 57.385 and model.gearhead.efficiency == 0.68
    assert model.encoder.counts_per_turn == 512
    assert model.amplifier.transconductance == 0.1 and model.amplifier.current_limit == 0.1
    assert model.controller.rate == 1900.0
    assert math.isclose(model.motor.rotor_inertia, 0.0183e-3 * 1e-4)  # g·cm² → kg·m²


def test_every_field_documents_unit_and_source(model):
    for sec in ("geometry", "limits", "fourbar", "motor", "gearhead", "encoder", "amplifier", "daq", "controller", "mechanism", "fingerpad"):
        for f in dataclasses.fields(getattr(model, sec)):
            assert f.metadata.get("unit") and f.metadata.get("source") and f.metadata.get("doc"), (sec, f.name)
    assert len(describe(model)) > 40


def test_toml_round_trip_is_identical(model, tmp_path):
    path = tmp_path / "m.toml"
    oh.save_model(model, path)
    again = oh.load_model(path)
    assert again == model
    assert model_to_dict(again) == model_to_dict(model)


def test_round_trip_of_a_modified_model(tmp_path):
    path = tmp_path / "long.toml"
    path.write_text('name = "long-rods"\n[geometry]\nrod_length = 0.018\n', encoding="utf-8")
    m = oh.load_model(path)
    assert m.geometry.rod_length == 0.018 and m.name == "long-rods"
    assert m.geometry.arm_length == 0.0175  # untouched keys keep the paper's values
    out = tmp_path / "full.toml"
    oh.save_model(m, out)
    assert oh.load_model(out) == m


@pytest.mark.parametrize(
    "toml, fragment",
    [
        ("[geometry]\narm_lenght = 0.02\n", "unknown key(s) ['arm_lenght']"),
        ("[geometri]\narm_length = 0.02\n", "unknown section(s) ['geometri']"),
        ("[geometry]\narm_length = -0.02\n", "Geometry.arm_length must be > 0"),
        ("[geometry]\narm_length = 0.0\n", "Geometry.arm_length must be > 0"),
        ("[geometry]\narm_length = nan\n", "Geometry.arm_length must be finite"),
        ("[geometry]\narm_length = inf\n", "Geometry.arm_length must be finite"),
        ('[geometry]\narm_length = "17.5"\n', "must be a number"),
        ("[geometry]\narm_length = true\n", "must be a number"),
        ("[geometry]\njoint_centres = [[0.0, 0.0]]\n", "Geometry.joint_centres must have shape (4, 3)"),
        ("[limits]\nleg_angle_min = 1.6\nleg_angle_max = 1.5\n", "must be below"),
        ("[limits]\nleg_angle_max = 4.0\n", "must lie in (-π, π)"),
        ("[gearhead]\nefficiency = 1.5\n", "Gearhead.efficiency must lie in (0, 1]"),
        ("[gearhead]\nmax_intermittent_torque = 0.001\n", "max_intermittent_torque"),
        ("[encoder]\nlines_per_turn = 12.5\n", "Encoder.lines_per_turn must be a positive integer"),
        ("[daq]\ndac_channels = [0, 0, 1, 2]\n", "4 distinct channels"),
        ("[fourbar]\nassembly = 0\n", "FourBar.assembly must be +1 or -1"),
        ("[geometry]\nrod_length = 0.001\narm_length = 0.001\n", "geometry cannot assemble at any pose"),
        ("[limits]\nhome_pose = [0.0, 0.0, -0.034, 0.0]\n", "home_pose (0.0, 0.0, -0.034, 0.0) is not reachable: leg 1"),
        ("[fourbar]\ncoupler = 0.03\n", "four-bar"),
        ("name = \"\"\n", "name must be a non-empty string"),
        ("[geometry\n", "not valid TOML"),
    ],
)
def test_validation_rejects(tmp_path, toml, fragment):
    path = tmp_path / "bad.toml"
    path.write_text(toml, encoding="utf-8")
    with pytest.raises(oh.ModelError) as info:
        oh.load_model(path)
    assert fragment in str(info.value)
    assert str(path) in str(info.value)  # the message names the file


def test_missing_file_is_a_model_error(tmp_path):
    with pytest.raises(oh.ModelError, match="cannot read model file"):
        oh.load_model(tmp_path / "nope.toml")


def test_replace_revalidates(model):
    with pytest.raises(oh.ModelError, match="rod_length must be > 0"):
        dataclasses.replace(model.geometry, rod_length=-1.0)


def test_home_pose_rule_explains_the_limit():
    # z = -45 mm is beyond the legs' reach.
    with pytest.raises(oh.ModelError, match="leg 1"):
        oh.model_from_dict({"limits": {"home_pose": [0.0, 0.0, -0.045, 0.0]}})


def test_errors_share_one_base():
    assert issubclass(oh.ModelError, oh.OrigamiHapticsError)
    assert issubclass(oh.UnreachableError, oh.OrigamiHapticsError)
    assert issubclass(oh.TransmissionError, oh.OrigamiHapticsError)
    assert issubclass(oh.ForwardKinematicsError, oh.OrigamiHapticsError)
