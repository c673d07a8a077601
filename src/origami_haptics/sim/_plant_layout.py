"""The simulated plant's packed parameters and state: the index of each entry (one layout, read by the plant's
kernels in :mod:`origami_haptics.sim.plant` and the closed loop in :mod:`origami_haptics.sim.closed_loop`), and
:func:`pack_plant`, which fills the parameters from a model.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from origami_haptics.errors import ModelError

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["pack_plant", "NSTATE"]

# packed plant parameters
(_N, _ETA, _KT, _JROT, _TC, _BV, _MP, _IP, _JLEG, _KS, _CS, _G, _FON, _KF, _KFR, _CF, _CFR) = range(17)
_REST = 17  # 4 entries: fingerpad rest pose (x, y, z, θ)
_BL = 21  # backlash (total play at the gearhead output) [rad]
_MU = 22  # tactor-skin friction coefficient
_RAD = 23  # contact radius a [m]
_BOND = 24  # 1 = bonded pad (never slips), 0 = frictional
_NPP = 25

# state layout: ψ_motor (4), ω_motor (4), ψ_link (4), ω_link (4), pose (4), q (4), pad anchor (x, y, θ) (3)
_PM, _WM, _PL, _WL, _POSE, _Q, _ANC = 0, 4, 8, 12, 16, 20, 24
NSTATE = 27


def pack_plant(model: "DeviceModel", fingerpad_rest: np.ndarray | None = None, backlash: bool = False) -> np.ndarray:
    """Plant parameters for the kernels.

    Parameters
    ----------
    model : DeviceModel
    fingerpad_rest : numpy.ndarray, shape (4,), optional
        Pose where the pad is unloaded (x, y, z [m], θ [rad]); given, it switches the pad on.
    backlash : bool
        Put the gearhead's play (``gearhead.backlash`` [rad]) into the series spring as a dead zone.

    Returns
    -------
    numpy.ndarray, shape (25,)
        Packed parameters, each in its SI unit (layout: the ``_N`` ... ``_BOND`` indices of this module)."""
    pp = np.zeros(_NPP)
    if backlash:
        if model.mechanism.series_stiffness == 0:
            raise ModelError("backlash needs a series stiffness (mechanism.series_stiffness > 0) to act through")
        pp[_BL] = model.gearhead.backlash
    pp[_N] = model.gearhead.ratio
    pp[_ETA] = model.gearhead.efficiency
    pp[_KT] = model.motor.torque_constant
    pp[_JROT] = model.motor.rotor_inertia
    pp[_TC] = model.motor.coulomb_friction
    pp[_BV] = model.motor.viscous_friction
    mech = model.mechanism
    pp[_MP], pp[_IP], pp[_JLEG] = mech.plate_mass, mech.plate_inertia / model.geometry.rotation_amplification ** 2, mech.leg_inertia  # θ is the tactor's: I/r² (issue 24)
    pp[_KS], pp[_CS], pp[_G] = mech.series_stiffness, mech.series_damping, mech.gravity
    if fingerpad_rest is not None:
        fp = model.fingerpad
        pp[_FON] = 1.0
        pp[_KF], pp[_KFR], pp[_CF], pp[_CFR] = fp.stiffness, fp.torsional_stiffness, fp.damping, fp.torsional_damping
        pp[_REST : _REST + 4] = np.asarray(fingerpad_rest, dtype=float)
        pp[_MU], pp[_RAD], pp[_BOND] = fp.friction, fp.contact_radius, 1.0 if fp.contact == "bonded" else 0.0
    return pp
