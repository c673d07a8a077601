"""Sanitising what the page sends for the virtual finger: the transform handle, keys and the grip slider.

Everything that arrives from the browser is untrusted. The guard turns one handle event into a finger target the
pipeline may use, or refuses it, and counts what it did:

- non-finite positions or orientations (NaN, inf) and a zero quaternion are refused (``nonfinite``);
- positions outside the allowed box are clipped onto it, twists beyond ``max_twist`` clipped, and one event may
  move the finger at most ``max_step`` (a jump across the scene becomes a bounded step) (``clipped``);
- events faster than ``max_rate`` are dropped (``flooded``): a page or a script that floods the server cannot
  make the finger teleport or starve the view.

Only the twist about the finger axis is kept of the handle's rotation (swing is discarded), as the device renders
torsion about its z axis only (docs/device-facts.md §1, 4 DoF: x, y, z, θ).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from origami_haptics.errors import InputError

__all__ = ["HandleGuard", "twist_quaternion"]


def twist_quaternion(wxyz: np.ndarray, axis: np.ndarray) -> float:
    """Twist angle of the rotation ``wxyz`` about the unit ``axis`` (swing–twist decomposition).

    Parameters
    ----------
    wxyz : numpy.ndarray, shape (4,)
        Unit quaternion (w, x, y, z), dimensionless.
    axis : numpy.ndarray, shape (3,)
        Unit axis (dimensionless).

    Returns
    -------
    float
        Twist angle [rad] in (−π, π]; 0 for a half-turn swing (no defined twist).
    """
    w = float(wxyz[0])
    v = np.asarray(wxyz[1:4], dtype=float)
    p = float(v @ axis)
    if w == 0.0 and p == 0.0:
        return 0.0  # a half-turn swing: no defined twist, take none
    a = 2.0 * math.atan2(p, w)
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass
class HandleGuard:
    """Check, clip and rate-limit finger targets from the page (see the module docstring).

    Parameters
    ----------
    lower, upper : (3,) [m] the box the finger target stays in (world frame)
    axis : (3,) the finger axis (twist is measured about it)
    max_twist : float [rad] largest twist allowed either way
    max_step : float [m] largest move per accepted event
    max_rate : float [Hz] most events accepted per second (more are dropped)
    grip_range : (2,) [m] allowed grip aperture (pick demo)
    start : (3,) [m] or None — initial finger target (clipped into the box); None: the box centre
    """

    lower: np.ndarray
    upper: np.ndarray
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    max_twist: float = math.radians(90.0)
    max_step: float = 0.01
    max_rate: float = 240.0
    grip_range: tuple[float, float] = (0.0, 0.08)
    start: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.lower = np.asarray(self.lower, dtype=float)
        self.upper = np.asarray(self.upper, dtype=float)
        if self.lower.shape != (3,) or self.upper.shape != (3,) or not np.all(np.isfinite([self.lower, self.upper])):
            raise InputError("guard box corners must be finite (3,) vectors [m]")
        if np.any(self.upper <= self.lower):
            raise InputError(f"guard box upper {self.upper} must exceed lower {self.lower} on every axis")
        a = np.asarray(self.axis, dtype=float)
        n = float(np.linalg.norm(a))
        if not (np.all(np.isfinite(a)) and n > 0):
            raise InputError(f"finger axis must be a finite non-zero vector, got {self.axis!r}")
        self.axis = a / n
        for k in ("max_twist", "max_step", "max_rate"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{k} must be a finite number > 0, got {v!r}")
        start = (self.lower + self.upper) / 2 if self.start is None else np.asarray(self.start, dtype=float)
        self.position = np.clip(start, self.lower, self.upper)
        self.twist = 0.0
        self.grip = float(np.mean(self.grip_range))
        self._last_t = -math.inf
        self.counters = {"events": 0, "accepted": 0, "nonfinite": 0, "clipped": 0, "flooded": 0}

    def pose(self) -> np.ndarray:
        """Current target: the position and the twist about the finger axis.

        Returns
        -------
        numpy.ndarray, shape (7,)
            x, y, z [m], qw, qx, qy, qz (dimensionless).
        """
        h = self.twist / 2
        return np.concatenate([self.position, [math.cos(h)], math.sin(h) * self.axis])

    def _flooded(self, now: float) -> bool:
        if now - self._last_t < 1.0 / self.max_rate:
            self.counters["flooded"] += 1
            return True
        self._last_t = now
        return False

    def handle(self, position: object, wxyz: object, now: float) -> np.ndarray | None:
        """One handle event: checked, rate-limited, clipped.

        Parameters
        ----------
        position : array_like, shape (3,)
            Handle position [m] (world frame).
        wxyz : array_like, shape (4,)
            Handle orientation quaternion (w, x, y, z), dimensionless; normalised here.
        now : float
            Event time [s].

        Returns
        -------
        numpy.ndarray, shape (7,) or None
            The new target (x, y, z [m], qw, qx, qy, qz), or None if refused or dropped.
        """
        self.counters["events"] += 1
        try:
            p = np.asarray(position, dtype=float).reshape(3)
            q = np.asarray(wxyz, dtype=float).reshape(4)
        except (TypeError, ValueError):
            self.counters["nonfinite"] += 1
            return None
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))) or float(q @ q) < 1e-12:
            self.counters["nonfinite"] += 1
            return None
        if self._flooded(now):
            return None
        q = q / math.sqrt(float(q @ q))
        return self._apply(p, twist_quaternion(q, self.axis))

    def nudge(self, delta: object, dtwist: float, now: float) -> np.ndarray | None:
        """A keyboard step from the current target.

        Parameters
        ----------
        delta : array_like, shape (3,)
            Move [m].
        dtwist : float
            Twist increment [rad].
        now : float
            Event time [s].

        Returns
        -------
        numpy.ndarray, shape (7,) or None
            The new target (x, y, z [m], qw, qx, qy, qz), or None if refused or dropped.
        """
        self.counters["events"] += 1
        d = np.asarray(delta, dtype=float).reshape(3)
        if not (np.all(np.isfinite(d)) and math.isfinite(dtwist)):
            self.counters["nonfinite"] += 1
            return None
        if self._flooded(now):
            return None
        return self._apply(self.position + d, self.twist + dtwist)

    def set_grip(self, value: object) -> float:
        """Grip aperture from the slider, clipped to ``grip_range`` (non-finite values are refused).

        Parameters
        ----------
        value : object
            The slider's value [m] (anything ``float()`` accepts).

        Returns
        -------
        float
            The grip aperture now in force [m].
        """
        self.counters["events"] += 1
        try:
            g = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            g = math.nan
        if not math.isfinite(g):
            self.counters["nonfinite"] += 1
            return self.grip
        lo, hi = self.grip_range
        if not lo <= g <= hi:
            self.counters["clipped"] += 1
        self.grip = min(max(g, lo), hi)
        self.counters["accepted"] += 1
        return self.grip

    def _apply(self, p: np.ndarray, twist: float) -> np.ndarray:
        clipped = False
        pc = np.clip(p, self.lower, self.upper)
        clipped |= bool(np.any(pc != p))
        step = pc - self.position
        n = float(np.linalg.norm(step))
        if n > self.max_step:
            pc = self.position + step * (self.max_step / n)
            clipped = True
        tw = min(max(twist, -self.max_twist), self.max_twist)
        clipped |= tw != twist
        self.counters["clipped"] += int(clipped)
        self.counters["accepted"] += 1
        self.position, self.twist = pc, tw
        return self.pose()
