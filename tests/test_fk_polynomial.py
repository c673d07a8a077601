"""The generated FK polynomial: up to date with its sympy derivation, and equal to the elimination it encodes."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from origami_haptics.mechanism import _fk_coefficients as _fk_coefficients
from origami_haptics.mechanism.kinematics import fk_polynomial

ROOT = Path(__file__).resolve().parents[1]


def _load_script():
    spec = importlib.util.spec_from_file_location("derive", ROOT / "tools" / "derive_fk_coefficients.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_generated_code_is_up_to_date():
    pytest.importorskip("sympy")
    fresh = _load_script().generate_source()
    committed = Path(_fk_coefficients.__file__).read_text(encoding="utf-8")
    assert fresh == committed, "run: python tools/derive_fk_coefficients.py"


def chain(model, q):
    """A_i (4×3) [m], the attachment signs σ (4×2) and the θ-free part C_i of DB_i (4×3) [m], written out here
    independently of the library (docs/device-facts.md §1.2)."""
    g = model.geometry
    P = np.array(g.joint_centres)
    phi = np.array(g.arm_directions)
    A = P + g.arm_length * np.column_stack([np.cos(phi) * np.cos(q), np.sin(phi) * np.cos(q), -np.sin(q)])
    sigma = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    C = np.column_stack([sigma[:, 0] * (g.plate_length / 2 + g.plate_offset_x), sigma[:, 1] * g.plate_offset_y, np.zeros(4)])
    return A, sigma, C


def _phi_direct(model, q, theta):
    """|adj(U) b|² − l² det(U)², straight from numpy at one θ (no polynomial), lengths / L."""
    g = model.geometry
    Ls = g.arm_length
    A, sigma, C = chain(model, q)
    G = (A - C) / Ls
    e = np.array([-np.sin(theta), np.cos(theta), 0.0])
    Q = G - (sigma[:, 1, None] * g.plate_bar_length / 2 / Ls) * e
    U = Q[1:] - Q[:1]
    b = 0.5 * np.sum(U * U, axis=1)
    det = np.linalg.det(U)
    adj = np.array([[np.linalg.det(np.delete(np.delete(U, i, 0), j, 1)) * (-1) ** (i + j) for i in range(3)] for j in range(3)])
    n = adj @ b
    return n @ n - (g.rod_length / Ls) ** 2 * det**2


@pytest.mark.parametrize("seed", range(5))
def test_polynomial_equals_the_direct_elimination(model, seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(0.4, 1.5, 4)
    coef = fk_polynomial(model, q)
    for theta in rng.uniform(-3.0, 3.0, 7):
        t = np.tan(theta / 2)
        p = np.polynomial.polynomial.polyval(t, coef)
        phi = _phi_direct(model, q, theta) * (1 + t * t) ** 4
        assert p == pytest.approx(phi, rel=1e-9, abs=1e-12 * np.max(np.abs(coef)))


def test_symmetric_pose_gives_a_perfect_square(model):
    # All A_i at one height: det U ≡ 0 and P = |w² N|², non-negative at every θ, with double roots.
    coef = fk_polynomial(model, np.radians([60.0] * 4))
    t = np.linspace(-5, 5, 2001)
    vals = np.polynomial.polynomial.polyval(t, coef)
    assert np.all(vals >= -1e-12 * np.max(np.abs(coef)))
