"""origami-haptics: the software stack of the 4-DoF parallel origami fingertip haptic device.

The public names that other code relies on (README, "Using it"):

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


def _source_key(folder: _Path) -> str:
    """A hash of every Python source file below ``folder`` (names and contents), 16 hex digits."""
    h = _hashlib.sha256()
    for p in sorted(folder.rglob("*.py")):
        h.update(p.relative_to(folder).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _numba_cache_dir() -> None:
    # numba's on-disk cache is keyed on each function's own file only: a changed helper in another module would
    # leave its callers' compiled code stale. Keying the cache folder on a hash of all the package's sources, in
    # every subpackage, makes any change start from a fresh cache. Only if the user has not chosen a folder, and
    # only effective when numba is imported after this package.
    if "NUMBA_CACHE_DIR" in _os.environ:
        return
    base = _Path(_os.environ.get("XDG_CACHE_HOME", _Path.home() / ".cache")) / "origami-haptics"
    folder = base / f"numba-{_source_key(_Path(__file__).parent)}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        _os.environ["NUMBA_CACHE_DIR"] = str(folder)
    except OSError:
        pass  # unwritable home: numba falls back to its default cache next to the sources


_numba_cache_dir()

# The public API is loaded lazily (PEP 562): `import origami_haptics` costs almost nothing, so that `ohd --help` and
# the emergency `ohd stop` answer at once, and a name's module (with numpy and numba) is imported on first use.
_LAZY = {
    "ForwardKinematicsError": "origami_haptics.errors",
    "ModelError": "origami_haptics.errors",
    "OrigamiHapticsError": "origami_haptics.errors",
    "TransmissionError": "origami_haptics.errors",
    "UnreachableError": "origami_haptics.errors",
    "InputError": "origami_haptics.errors",
    "FKSolutions": "origami_haptics.mechanism.fk",
    "FKTracker": "origami_haptics.mechanism.tracking",
    "IKSolution": "origami_haptics.mechanism.ik",
    "LegStatus": "origami_haptics.mechanism.ik",
    "SingularityMeasures": "origami_haptics.mechanism.singularity",
    "TrackStatus": "origami_haptics.mechanism.tracking",
    "assembly_sign": "origami_haptics.mechanism.singularity",
    "check_jacobians": "origami_haptics.mechanism.jacobian",
    "distance_to_singularity": "origami_haptics.mechanism.singularity",
    "fk": "origami_haptics.mechanism.fk",
    "fk_all": "origami_haptics.mechanism.fk",
    "fk_all_batch": "origami_haptics.mechanism.fk",
    "fk_track": "origami_haptics.mechanism.tracking",
    "ik": "origami_haptics.mechanism.ik",
    "jacobian": "origami_haptics.mechanism.jacobian",
    "jacobian_motor": "origami_haptics.mechanism.jacobian",
    "singularity_measures": "origami_haptics.mechanism.singularity",
    "solve_ik": "origami_haptics.mechanism.ik",
    "DeviceModel": "origami_haptics.model.params",
    "default_model": "origami_haptics.model.params",
    "load_model": "origami_haptics.mechanism.compiled",
    "model_from_dict": "origami_haptics.mechanism.compiled",
    "save_model": "origami_haptics.model.io",
    "ForceCapability": "origami_haptics.mechanism.statics",
    "force_capability": "origami_haptics.mechanism.statics",
    "joint_torques": "origami_haptics.mechanism.statics",
    "motor_currents": "origami_haptics.mechanism.statics",
    "motor_torques": "origami_haptics.mechanism.statics",
    "wrench_from_currents": "origami_haptics.mechanism.statics",
    "leg_angles": "origami_haptics.mechanism.fourbar",
    "motor_angle_rate": "origami_haptics.mechanism.fourbar",
    "motor_angles": "origami_haptics.mechanism.fourbar",
    "check_model": "origami_haptics.mechanism.compiled",
    "CurrentDemand": "origami_haptics.mechanism.currents",
    "current_demand": "origami_haptics.mechanism.currents",
}


def __getattr__(name: str):  # noqa: ANN202 - returns whatever the public name is
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'origami_haptics' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])


__version__ = "0.1.0"

__all__ = [
    "OrigamiHapticsError",
    "ModelError",
    "UnreachableError",
    "TransmissionError",
    "ForwardKinematicsError",
    "InputError",
    "DeviceModel",
    "default_model",
    "load_model",
    "save_model",
    "model_from_dict",
    "check_model",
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
    "current_demand",
    "CurrentDemand",
]
