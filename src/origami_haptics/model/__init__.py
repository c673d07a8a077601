"""Device models as pure data: every parameter with its unit, source and rule; validation of each field; TOML.

No solver and no packing live here: the derived, compiled form of a model and the rules that need the kinematics
belong to :mod:`origami_haptics.mechanism.compiled`.
"""

from origami_haptics.model.io import describe, model_to_dict, parse_model, read_model, save_model
from origami_haptics.model.params import (
    Amplifier,
    Controller,
    Daq,
    DeviceModel,
    Encoder,
    Fingerpad,
    FourBar,
    Gearhead,
    Geometry,
    Limits,
    Mechanism,
    Motor,
    default_model,
)

__all__ = [
    "Geometry", "Limits", "FourBar", "Motor", "Gearhead", "Encoder", "Amplifier", "Daq", "Controller", "Mechanism",
    "Fingerpad", "DeviceModel", "default_model", "describe", "model_to_dict", "parse_model", "read_model",
    "save_model",
]
