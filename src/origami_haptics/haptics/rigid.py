"""A dynamic rigid body of a haptic world (:mod:`bodies`): a box or sphere with mass, principal inertia, ground
contact and damping parameters, and its state (pose and twist) packed for the compiled kernels (:mod:`_body_kernels`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from origami_haptics.haptics._body_kernels import (_CD, _CG, _DANG, _I, _KG, _KIND, _MASS, _MUG, _SIZE,  # noqa: F401
                                                  NB_PAR, NB_STATE)
from origami_haptics.haptics.kinds import ShapeKind
from origami_haptics.haptics.shapes import Box, Sphere
from origami_haptics.errors import InputError
from origami_haptics._util.rotations import matrix_to_quat, quat_to_matrix

__all__ = ["RigidBody"]


@dataclass
class RigidBody:
    """A dynamic box or sphere of uniform density.

    Parameters
    ----------
    shape : Box or Sphere
        Its geometry, material and starting pose (centre, rotation).
    mass : float
        Mass [kg], > 0.
    velocity, angular_velocity : array_like, shape (3,)
        Initial velocity [m/s] and angular velocity [rad/s], world frame.
    ground_stiffness, ground_damping, ground_friction : float
        Per contact point with a grounded plane: stiffness [N/m], damping [N·s/m], friction (dimensionless).
    angular_damping : float
        Damping c of the spin [1/s]: L̇ = −c L. Default 0.05 1/s, the order of air drag on a 4 cm block spinning at
        a few rad/s (quadratic drag ~ ½ ρ C_d ω² r⁵ against I ω, linearised: 1.2 kg/m³, r ≈ 2 cm, I ≈ 1e-5 kg·m²),
        5 % of a free spin in 1 s. It is not what settles a held or resting body (``contact_damping`` and the
        ground's damping and friction do: the pick demo's block ends at rest with 0 too), so it stays small; the
        former 2.0 1/s removed 86 % of a free spin in 1 s. 0 conserves a free body's spin.
    contact_damping : float
        Damping c of a fingertip's stuck contact with this body, on their relative velocity (c a²/2 on the relative
        spin about the normal, :func:`contact.disc_torsion`). Default 3 N·s/m: a damping ratio of about 0.4 for a 50 g block held between two
        fingertips on 500 N/m contacts (c / (2 √(k_total m)) = 6 / (2 √(1000 × 0.05))); fingertip pulp is
        strongly damped, of the order of 1–5 N·s/m. 0 restores the lossless stuck contact, which rings at
        √(2k/m) / 2π (22.5 Hz for the pick demo's block).
    """

    shape: Box | Sphere
    mass: float
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    angular_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ground_stiffness: float = 5000.0
    ground_damping: float = 4.0
    ground_friction: float = 0.8
    angular_damping: float = 0.05
    contact_damping: float = 3.0

    def __post_init__(self) -> None:
        if not isinstance(self.shape, (Box, Sphere)):
            raise InputError(f"a rigid body is a Box or a Sphere, got {type(self.shape).__name__}")
        for name in ("mass", "ground_stiffness", "ground_damping", "ground_friction", "angular_damping",
                     "contact_damping"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise InputError(f"body {name} must be a finite number >= 0, got {v!r}")
        if self.mass <= 0 or self.ground_stiffness <= 0:
            raise InputError("body mass and ground stiffness must be > 0")
        m = float(self.mass)
        par = np.zeros(NB_PAR)
        par[_MASS] = m
        if isinstance(self.shape, Box):
            a, b, c = self.shape.half_extents
            par[_I: _I + 3] = (m * (b * b + c * c) / 3.0, m * (a * a + c * c) / 3.0, m * (a * a + b * b) / 3.0)
            par[_KIND] = float(ShapeKind.BOX)
            par[_SIZE: _SIZE + 3] = (a, b, c)
            R0 = self.shape.R
        else:
            r = self.shape.radius
            par[_I: _I + 3] = 0.4 * m * r * r
            par[_KIND] = float(ShapeKind.SPHERE)
            par[_SIZE] = r
            R0 = np.eye(3)
        par[_KG], par[_CG], par[_MUG], par[_DANG], par[_CD] = (self.ground_stiffness, self.ground_damping,
                                                               self.ground_friction, self.angular_damping,
                                                               self.contact_damping)
        self.par = par
        self.state = np.zeros(NB_STATE)
        self.state[0:3] = self.shape.centre
        self.state[3:7] = matrix_to_quat(R0)
        self.state[7:10] = np.asarray(self.velocity, dtype=float)
        self.state[10:13] = np.asarray(self.angular_velocity, dtype=float)
        if not np.all(np.isfinite(self.state)):
            raise InputError("body velocity and angular velocity must be finite")

    @property
    def centre(self) -> np.ndarray:
        """Centre of mass [m], world frame."""
        return self.state[0:3].copy()

    @property
    def rotation(self) -> np.ndarray:
        """Rotation matrix, world from body axes (dimensionless)."""
        return quat_to_matrix(self.state[3:7])

    @property
    def linear_velocity(self) -> np.ndarray:
        """Velocity of the centre [m/s], world frame."""
        return self.state[7:10].copy()

    @property
    def spin(self) -> np.ndarray:
        """Angular velocity [rad/s], world frame."""
        return self.state[10:13].copy()

    def shape_now(self) -> Box | Sphere:
        """The body's shape at its present pose.

        Returns
        -------
        Box or Sphere
            The shape at the body's centre [m] and rotation.
        """
        return self.shape.moved(self.state[0:3], self.rotation)

    def energy(self, gravity: float = 9.81) -> float:
        """Kinetic + potential energy [J] (height along world z).

        Parameters
        ----------
        gravity : float
            Gravitational acceleration [m/s²].

        Returns
        -------
        float
            The energy [J], potential from z = 0.
        """
        R = self.rotation
        wb = R.T @ self.state[10:13]
        return float(0.5 * self.mass * self.state[7:10] @ self.state[7:10] + 0.5 * wb @ (self.par[_I:_I + 3] * wb)
                     + self.mass * gravity * self.state[2])
