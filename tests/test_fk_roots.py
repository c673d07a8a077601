"""The FK root isolation and the fast paths of fk_all / fk_all_batch, against slow methods independent of them.

References used here, none of which shares code with the kernels: ``numpy.roots`` (companion-matrix eigenvalues) on
the t-polynomial, a dense θ scan of the sign of the polynomial in θ, a dense θ scan of the leg residual with the
poses recovered by least squares from scratch, and the leg angles of docs/device-facts.md §6 typed in.
"""

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import origami_haptics as oh
from origami_haptics.mechanism import _fk_kernels as FK
from origami_haptics.mechanism import _fk_roots as FR
from origami_haptics.mechanism.compiled import compiled
from origami_haptics.mechanism.kinematics import FK_RESIDUAL_TOL, constraint_residuals, fk_polynomial, pose_distance

from .conftest import mm_deg, working_poses
from .test_fk_polynomial import chain

P = np.polynomial.polynomial


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _kernel_thetas(coef):
    th = np.empty(2 * FR._NROOT)
    n = FR.real_thetas(np.ascontiguousarray(coef, dtype=float), th, np.empty(FK._WS))
    return np.sort(th[:n])


def _scan_roots(coef, n=40001):
    """θ where P(tan(θ/2)) cos⁸(θ/2) changes sign on a dense grid of the whole circle (simple real roots only)."""
    th = np.linspace(-np.pi, np.pi, n)
    s, c = np.sin(th / 2), np.cos(th / 2)
    f = sum(coef[k] * s**k * c ** (8 - k) for k in range(9))  # = P(t) cos⁸(θ/2): finite at θ = ±π too
    i = np.nonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0)[0]
    return th[i], th[1] - th[0]


leg_range_q = st.lists(st.floats(-1.0, 1.5), min_size=4, max_size=4).map(np.array)


@settings(max_examples=150, deadline=None)
@given(leg_range_q)
@example(np.radians([40.0, 70.0, 55.0, 35.0]))
def test_every_sign_change_of_the_polynomial_is_a_root_found(model, q):
    coef = fk_polynomial(model, q)
    if np.max(np.abs(coef)) < 1e-12:
        return  # q = (0, 0, 0, 0), arms level: the polynomial vanishes identically (nothing to isolate)
    ours = _kernel_thetas(coef)
    scan, step = _scan_roots(coef)
    for th in scan:  # each sign change of the dense scan lies within one grid step of a root we report
        assert ours.size and np.min(np.abs(_wrap(ours - th))) <= 2 * step
    # and every root we report is a root: the polynomial (in the chart where |t| ≤ 1) is at rounding level there
    for th in ours:
        t = np.tan(th / 2)
        c = coef if abs(t) <= 1 else coef[::-1]
        x = t if abs(t) <= 1 else 1 / t
        assert abs(P.polyval(x, c)) <= 1e-9 * np.sum(np.abs(c))


@settings(max_examples=150, deadline=None)
@given(leg_range_q)
def test_real_roots_match_numpy_roots(model, q):
    coef = fk_polynomial(model, q)
    if np.max(np.abs(coef)) < 1e-12:
        return  # the identically vanishing polynomial of level arms
    r = np.roots(coef[::-1])
    rel = np.abs(r.imag) / (1 + np.abs(r))
    if np.any((rel > 1e-9) & (rel < 1e-4)):
        return  # a double root (numpy splits it into a pair off the real line by ~√eps): see the other tests
    ref = np.sort(_wrap(2 * np.arctan(r[rel <= 1e-9].real)))
    ours = _kernel_thetas(coef)
    # simple, well separated roots (the generic case): the same set
    if ref.size > 1 and np.min(np.diff(ref)) < 1e-4:
        return  # near-double roots: numpy's eigenvalues are not accurate enough to compare with
    assert ours.size == ref.size
    assert np.allclose(ours, ref, atol=1e-7)


def _slow_fk_all(model, q, n=1441):
    """Every real pose by a dense θ scan of the leg residual: for each θ, D on the least-squares line of the three
    sphere differences (numpy.linalg.lstsq and its SVD null direction) at its two intersections with sphere 1, the
    largest leg misfit of each branch; then the local minima of the misfit in θ refined by golden section."""
    g = model.geometry
    A, sig, C = chain(model, q)

    def centres(th):  # D lies at distance l from A_i − DB_i(θ)
        db = C + (sig[:, 1, None] * g.plate_bar_length / 2) * np.array([-np.sin(th), np.cos(th), 0.0])
        return A - db

    def best_d(th):
        Q = centres(th)
        # subtract sphere 1: linear in D, least squares gives the line's point; the sphere gives the two ends
        M = 2 * (Q[1:] - Q[0])
        rhs = np.sum(Q[1:] ** 2, axis=1) - np.sum(Q[0] ** 2)
        d0, *_ = np.linalg.lstsq(M, rhs, rcond=None)
        u, s, vt = np.linalg.svd(M)
        nvec = vt[-1]
        out = []
        for sgn in (1.0, -1.0):
            w = d0 - Q[0]
            b_ = w @ nvec
            disc = b_ * b_ - (w @ w - g.rod_length**2)
            lam = -b_ + sgn * np.sqrt(max(disc, 0.0))
            D = d0 + lam * nvec
            out.append((np.max(np.abs(np.linalg.norm(D - Q, axis=1) - g.rod_length)), D))
        return out

    ths = np.linspace(-np.pi, np.pi, n, endpoint=False)
    found = []
    for branch in (0, 1):
        mis = np.array([best_d(t)[branch][0] for t in ths])
        for i in range(n):
            if mis[i] <= mis[i - 1] and mis[i] <= mis[(i + 1) % n] and mis[i] < 2e-4:
                lo, hi = ths[i] - 2 * np.pi / n, ths[i] + 2 * np.pi / n
                for _ in range(60):  # golden-section refinement of the misfit in θ
                    a = lo + 0.382 * (hi - lo)
                    b = lo + 0.618 * (hi - lo)
                    if best_d(a)[branch][0] < best_d(b)[branch][0]:
                        hi = b
                    else:
                        lo = a
                th = 0.5 * (lo + hi)
                r, D = best_d(th)[branch]
                if r < 1e-7:
                    found.append(np.array([*D, _wrap(th)]))
    return found


@pytest.mark.parametrize("q_deg", [
    [48.719949, 50.230104, 50.097394, 37.654279],
    [49.235231, 45.933010, 66.349650, 77.398790],
    [40.0, 70.0, 55.0, 35.0],
    [30.0, 80.0, 30.0, 80.0],
])
def test_fk_all_finds_what_a_dense_residual_scan_finds(model, q_deg):
    q = np.radians(q_deg)
    ours = oh.fk_all(model, q)
    slow = _slow_fk_all(model, q)
    assert len(slow) >= 1
    for s in slow:  # every pose of the slow scan is one of ours (to the scan's accuracy)
        assert np.min(pose_distance(model.geometry, ours, s)) < 1e-6
    res = np.abs(constraint_residuals(model, ours, np.broadcast_to(q, ours.shape)))
    assert np.max(res) <= FK_RESIDUAL_TOL


@pytest.mark.parametrize("pose_mm_deg, q_deg", [
    ((0, 0, -31, 0), [74.42547] * 4),
    ((0, 0, -21, 0), [45.697555] * 4),
    ((2, -1.5, -21, 10), [48.719949, 50.230104, 50.097394, 37.654279]),
    ((-4, 5, -25, -20), [49.235231, 45.933010, 66.349650, 77.398790]),
])
def test_device_facts_reference_poses(model, pose_mm_deg, q_deg):
    # docs/device-facts.md §6, the leg angles typed in (6-8 digits: 1e-6° moves the plate by ~1e-9 m)
    sols = oh.fk_all(model, np.radians(q_deg))
    assert np.min(pose_distance(model.geometry, sols, mm_deg(*pose_mm_deg))) < 1e-6
    assert np.allclose(oh.fk(model, np.radians(q_deg)), mm_deg(*pose_mm_deg), atol=1e-6)


@pytest.mark.parametrize("eps_deg", [0.0, 1e-9, 1e-7, 1e-5, 1e-3])
def test_near_symmetric_pose_keeps_both_mirror_assemblies(model, eps_deg):
    # q1 = q2 = q3 = q4 gives double roots (a perfect square); slightly off it the pair splits or turns complex
    q = np.radians([74.42547 + eps_deg, 74.42547, 74.42547, 74.42547 - eps_deg])
    sols = oh.fk_all(model, q)
    assert np.any(sols[:, 2] < -0.02) and np.any(sols[:, 2] > -0.02)  # the home assembly and its mirror image
    assert np.max(np.abs(constraint_residuals(model, sols, np.broadcast_to(q, sols.shape)))) <= FK_RESIDUAL_TOL
    if eps_deg == 0.0:
        assert np.allclose(sols[0], [0, 0, -0.031, 0], atol=1e-8)


@pytest.mark.parametrize("theta_deg", [90.0, -90.0, 89.9999999, 90.0000001, -89.9999999, 0.0, 45.0])
def test_roots_on_the_seam_of_the_two_charts(model, theta_deg):
    # θ = ±90° is where the t- and the 1/t-chart meet; such rotations need leg angles beyond the four-bar's range
    # (which the public functions refuse), so the kernel is called directly.
    pose = mm_deg(0.5, -0.3, -18.0, theta_deg)
    q, ok = oh.ik(model, pose, limits=False, mode=False, return_mask=True)
    assert ok
    out = np.empty((8, 4))
    n = FK.fk_all_one(compiled(model).geometry, q, out, np.empty(8), np.empty(8))
    assert np.min(pose_distance(model.geometry, out[:n], pose)) < 1e-10
    th = _kernel_thetas(fk_polynomial(model, q) if abs(theta_deg) < 80 else _poly_unchecked(model, q))
    assert np.sum(np.abs(_wrap(th - np.radians(theta_deg))) < 1e-7) == 1  # found once, not twice


def _poly_unchecked(model, q):
    coef = np.empty(9)
    FK.fk_polynomial(compiled(model).geometry, q, np.empty((4, 3)), coef)
    return coef


@given(working_poses)
def test_fast_and_checked_paths_agree(model, pose):
    q, ok = oh.ik(model, pose, return_mask=True)
    if not ok:
        return
    fast = oh.fk_all(model, q)  # float64 (4,) array: the fast path
    slow = oh.fk_all(model, q.tolist())  # a list: the full argument check first
    strided = oh.fk_all(model, np.stack([q, q], axis=1)[:, 0])  # a non-contiguous view
    assert np.array_equal(fast, slow) and np.array_equal(fast, strided)
    batch = oh.fk_all_batch(model, np.stack([q, q]))
    assert batch.count[0] == fast.shape[0]
    assert np.array_equal(batch.solutions((1,)), fast)
    assert np.all(batch.residual[0, : fast.shape[0]] <= FK_RESIDUAL_TOL)


def test_fast_path_refuses_what_the_checks_refuse(model):
    for bad, match in [([0.5, 0.5, np.nan, 0.5], "finite"), ([45.7, 45.7, 45.7, 45.7], "range|radians"),
                       ([0.5, 0.5, np.inf, 0.5], "finite"), ([0.5, 0.5, 0.5, 3.0], "geometric range")]:
        with pytest.raises(oh.InputError, match=match):
            oh.fk_all(model, np.array(bad))
    with pytest.raises(oh.InputError, match="shape"):
        oh.fk_all(model, np.zeros(5))
    with pytest.raises(oh.InputError, match="fk_all_batch"):
        oh.fk_all(model, np.full((2, 4), 0.8))


@settings(max_examples=150, deadline=None)
@given(working_poses)
def test_fk_all_has_one_pose_per_real_root_of_numpy_roots(model, pose):
    # Over the working region the real roots of the polynomial are simple and U is regular: each is one pose.
    q, ok = oh.ik(model, pose, return_mask=True)
    if not ok:
        return
    r = np.roots(fk_polynomial(model, q)[::-1])
    ref = _wrap(2 * np.arctan(r[np.abs(r.imag) <= 1e-9 * (1 + np.abs(r))].real))
    gaps = np.abs(_wrap(ref[:, None] - ref[None, :])) + np.eye(ref.size)
    if np.any(gaps < 1e-4) or np.any(np.abs(r.imag[np.abs(r.imag) > 1e-9 * (1 + np.abs(r))]) < 1e-4):
        return  # a double root (the symmetric pose, q1 = q2 = q3 = q4): test_near_symmetric_pose_... covers it
    sols = oh.fk_all(model, q)
    assert sols.shape[0] == ref.size
    for th in ref:
        assert np.min(np.abs(_wrap(sols[:, 3] - th))) < 1e-7
    assert np.min(pose_distance(model.geometry, sols, pose)) < 1e-12
