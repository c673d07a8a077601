"""origami-haptics: the software stack of the 4-DoF parallel origami fingertip haptic device.

The public names that other code relies on (see DESIGN.md):

>>> import origami_haptics as oh
>>> model = oh.default_model()
>>> q = oh.ik(model, [0.0, 0.0, -0.021, 0.0])        # leg angles [rad]
>>> pose = oh.fk(model, q)                            # the device's assembly mode
>>> J = oh.jacobian(model, pose)                      # dp/dq
>>> tau = oh.joint_torques(model, pose, [0.0, 0.0, 1.0, 0.0])   # leg torques [N·m] holding 1 N normal force
>>> psi = oh.motor_angles(model, q)                   # four-bar; oh.leg_angles is its inverse

Units are SI everywhere (m, rad, N, N·m, s, A, V).
"""

import hashlib as _hashlib
import os as _os
from pathlib import Path as _Path


def _numba_cache_dir() -> None:
    # numba's on-disk cache is keyed on each function's own file only: a changed helper in another module would
    # leave its callers' compiled code stale. Keying the cache folder on a hash of all the package's sources
    # makes any change start from a fresh cache. Only if the user has not chosen a folder, and only effective when
    # numba is imported after this package.
    if "NUMBA_CACHE_DIR" in _os.environ:
        return
    h = _hashlib.sha256()
    for p in sorted(_Path(__file__).parent.rglob("*.py")):
        h.update(str(p.relative_to(_Path(__file__).parent)).encode())
        h.update(p.read_bytes())
    base = _Path(_os.environ.get("XDG_CACHE_HOME", _Path.home() / ".cache")) / "origami-haptics"
    folder = base / f"numba-{h.hexdigest()[:16]}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        _os.environ["NUMBA_CACHE_DIR"] = str(folder)
    except OSError:
        pass  # unwritable home: numba falls back to its default cache next to the sources


_numba_cache_dir()

from origami_haptics.errors import (
    ForwardKinematicsError,
    ModelError,
    OrigamiHapticsError,
    TransmissionError,
    UnreachableError,
)
from origami_haptics.mechanism.kinematics import (
    FKSolutions,
    FKTracker,
    IKSolution,
    LegStatus,
    SingularityMeasures,
    TrackStatus,
    assembly_sign,
    check_jacobians,
    distance_to_singularity,
    fk,
    fk_all,
    fk_all_batch,
    fk_track,
    ik,
    jacobian,
    jacobian_motor,
    singularity_measures,
    solve_ik,
)
from origami_haptics.model.params import DeviceModel, default_model, load_model, model_from_dict, save_model
from origami_haptics.mechanism.statics import (
    ForceCapability,
    force_capability,
    joint_torques,
    motor_currents,
    motor_torques,
    wrench_from_currents,
)
from origami_haptics.mechanism.fourbar import leg_angles, motor_angle_rate, motor_angles

__version__ = "0.1.0"

__all__ = [
    "OrigamiHapticsError",
    "ModelError",
    "UnreachableError",
    "TransmissionError",
    "ForwardKinematicsError",
    "DeviceModel",
    "default_model",
    "load_model",
    "save_model",
    "model_from_dict",
    "ik",
    "solve_ik",
    "IKSolution",
    "LegStatus",
    "fk",
    "fk_all",
    "fk_all_batch",
    "FKSolutions",
    "fk_track",
    "FKTracker",
    "TrackStatus",
    "jacobian",
    "jacobian_motor",
    "singularity_measures",
    "SingularityMeasures",
    "distance_to_singularity",
    "check_jacobians",
    "assembly_sign",
    "motor_angles",
    "leg_angles",
    "motor_angle_rate",
    "joint_torques",
    "motor_torques",
    "motor_currents",
    "wrench_from_currents",
    "force_capability",
    "ForceCapability",
]
