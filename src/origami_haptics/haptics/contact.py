"""The soft-finger contact disc: the one owner of its torsional stiffness, torsional damping and torsional friction
bound, for the renderer (:mod:`origami_haptics.haptics.rendering`, :mod:`bodies`) and the simulated fingerpad
(:mod:`origami_haptics.sim.plant`), so the two cannot disagree.

Pressure model: **uniform** over a disc of radius a, for the stiffness and the friction bound alike.

* Stiffness. A uniform shear stiffness per unit area κ = k / (π a²) (the translational k spread over the disc):
  a twist φ moves the skin at radius r by r φ, so the torque is ∫ κ r φ · r dA = κ φ · 2π a⁴/4 = (k a²/2) φ.
  Damping c spreads the same way: c a²/2 (docs/device-facts.md §4 ``skin.kt``).
* Friction bound. Uniform pressure p = F_n / (π a²): τ_max = ∫ μ p r dA = μ F_n/(π a²) · 2π a³/3 = (2/3) μ a F_n
  (§4 ``soft.uniform``).

Why uniform rather than Hertzian (p ∝ √(1 − r²/a²), τ_max = (3π/16) μ a F_n, 11.6 % lower): the model's contact
is a flat disc of fixed radius on a linear spring, F_n = k δ -- a bed of independent springs under a flat tactor,
whose pressure is uniform. Hertzian pressure belongs to a sphere on an elastic half-space, with F_n ∝ δ^{3/2} and a
radius growing with the load, which neither the fingerpad nor the renderer's spring has. And the stiffness k a²/2
already assumes a uniform distribution: a bound from a different distribution would let the torsional spring and its
own friction limit describe two different contacts (the stick-slip transition at a twist that neither would give).
``FingerContact(hertz_load=...)`` grows only the radius with the load (a ∝ F_n^⅓); the distribution over it stays
uniform.

The functions are compiled (numba) so that the kernels call them; they are cheap and exact for floats too.
"""

from __future__ import annotations

import math

from origami_haptics._util.jit import jit as _jit

__all__ = ["UNIFORM_DISC_TORSION", "disc_torsion", "disc_torsion_arm", "limit_surface_return"]

#: 2/3: the largest friction torque of a uniformly loaded contact disc per μ a F_n.
UNIFORM_DISC_TORSION = 2.0 / 3.0


@_jit
def disc_torsion(translational: float, radius: float) -> float:
    """Torsional stiffness (or damping) of a contact disc of ``radius`` a [m] from its translational one: k a²/2.

    Parameters
    ----------
    translational : float
        Translational stiffness k [N/m] (or damping c [N·s/m]) of the contact.
    radius : float
        Contact radius a [m].

    Returns
    -------
    float
        k a²/2 [N·m/rad] (or c a²/2 [N·m·s/rad]).
    """
    return 0.5 * translational * radius * radius


@_jit
def disc_torsion_arm(radius: float) -> float:
    """Lever arm of the torsional friction bound of a uniformly loaded disc: τ_max = μ F_n · (2/3) a.

    Parameters
    ----------
    radius : float
        Contact radius a [m].

    Returns
    -------
    float
        (2/3) a [m]: τ_max / (μ F_n).
    """
    return UNIFORM_DISC_TORSION * radius


@_jit
def limit_surface_return(ft: float, mz: float, ft_max: float, m_max: float, k: float, k_theta: float):
    """Where a trial wrench outside the elliptical limit surface slides to: the maximum-dissipation return.

    The surface is f(F_t, M) = (F_t/F_max)² + (M/M_max)² = 1 (Howe & Cutkosky). An elastic trial (F_t, M) =
    (k u, k_θ φ) outside it slips by (Δu, Δφ) along the surface's normal at the returned wrench (maximum dissipation:
    the slip is normal to the limit surface), so w = w_trial − λ K ∇f(w), i.e. F = F_t / (1 + 2λk/F_max²),
    M = M_t / (1 + 2λk_θ/M_max²), with λ ≥ 0 the root of f(w) = 1 (f decreases and is convex in λ: Newton from
    the left converges monotonically). Pulling the trial back radially is the same only when k/F_max² = k_θ/M_max².

    Parameters
    ----------
    ft, mz : float
        Trial tangential force magnitude [N] and torque [N·m].
    ft_max, m_max : float
        The surface's semi-axes [N, N·m] (μ F_n and the torsional bound), > 0.
    k, k_theta : float
        Tangential [N/m] and torsional [N·m/rad] stiffness of the contact, > 0.

    Returns
    -------
    tuple of float
        Factors (s_t, s_θ) ∈ (0, 1] on the trial force and torque (1, 1 inside the surface).
    """
    if ft_max <= 0.0 or m_max <= 0.0:  # no friction (μ = 0 or no load): nothing is transmitted
        return 0.0, 0.0
    x2 = (ft / ft_max) ** 2
    y2 = (mz / m_max) ** 2
    if x2 + y2 <= 1.0:
        return 1.0, 1.0
    a = 2.0 * k / (ft_max * ft_max)
    b = 2.0 * k_theta / (m_max * m_max)
    # start at the radial return's λ for the stiffer axis: there 1 + aλ, 1 + bλ ≤ √(x² + y²), so f ≥ 1 (left of the
    # root, where Newton on the convex, decreasing f converges monotonically), within a factor max(a,b)/min(a,b)
    lam = (math.sqrt(x2 + y2) - 1.0) / max(a, b)
    for _ in range(100):
        pa, pb = 1.0 + a * lam, 1.0 + b * lam
        g = x2 / (pa * pa) + y2 / (pb * pb) - 1.0
        dg = -2.0 * a * x2 / (pa * pa * pa) - 2.0 * b * y2 / (pb * pb * pb)
        if dg == 0.0:  # both stiffnesses zero: nothing to slide
            break
        step = -g / dg
        lam += step
        if abs(step) <= 1e-15 * max(lam, 1e-300):
            break
    return 1.0 / (1.0 + a * lam), 1.0 / (1.0 + b * lam)
