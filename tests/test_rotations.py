"""The one owner of rotations (``_util.rotations``) against scipy's Rotation, and the compiled rigid-body kernel's
in-kernel copy against it: random rotations (hypothesis), scalar-first convention, round trips, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from origami_haptics._util import rotations as rot
from origami_haptics.errors import InputError

_f = st.floats(-1.0, 1.0, allow_nan=False)
quats = st.tuples(_f, _f, _f, _f).filter(lambda q: sum(v * v for v in q) > 1e-3).map(np.array)
rotvecs = st.tuples(*(st.floats(-3.0, 3.0, allow_nan=False),) * 3).map(np.array)


def _scipy(q: np.ndarray) -> Rotation:
    return Rotation.from_quat(np.asarray(q)[..., [1, 2, 3, 0]])  # scipy is scalar-last


@given(quats)
def test_quat_to_matrix_matches_scipy_single_and_batched(q: np.ndarray) -> None:
    want = _scipy(q).as_matrix()
    np.testing.assert_allclose(rot.quat_to_matrix(q), want, atol=1e-12)  # the scalar (per-tick) branch
    np.testing.assert_allclose(rot.quat_to_matrix(np.stack([q, 2 * q]))[1], want, atol=1e-12)  # the scipy branch


@given(quats)
def test_matrix_to_quat_round_trip_and_sign(q: np.ndarray) -> None:
    u = q / np.linalg.norm(q)
    back = rot.matrix_to_quat(rot.quat_to_matrix(u))
    assert back[0] >= 0.0
    assert min(np.abs(back - u).max(), np.abs(back + u).max()) < 1e-9  # q and −q: one rotation (w = 0: either)


@given(quats, quats)
def test_quat_multiply_composes_like_scipy(a: np.ndarray, b: np.ndarray) -> None:
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    np.testing.assert_allclose(rot.quat_to_matrix(rot.quat_multiply(a, b)),
                               (_scipy(a) * _scipy(b)).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(rot.quat_multiply(a, rot.quat_conjugate(a)), [1, 0, 0, 0], atol=1e-12)


@given(rotvecs)
def test_rotvec_conversions_match_scipy(r: np.ndarray) -> None:
    q = rot.quat_from_rotvec(r)
    np.testing.assert_allclose(rot.quat_to_matrix(q), Rotation.from_rotvec(r).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(rot.rotvec_from_quat(q), r if np.linalg.norm(r) <= np.pi else
                               Rotation.from_rotvec(r).as_rotvec(), atol=1e-9)


def test_rotvec_near_zero_is_first_order_and_unit() -> None:
    q = rot.quat_from_rotvec(np.array([1e-14, 0.0, 0.0]))
    assert abs(np.linalg.norm(q) - 1.0) < 1e-15
    np.testing.assert_allclose(rot.rotvec_from_quat(q), [1e-14, 0, 0], rtol=1e-9)


@settings(max_examples=30)
@given(quats)
def test_compiled_kernel_copy_equals_the_owner(q: np.ndarray) -> None:
    from origami_haptics.haptics._body_kernels import _quat_matrix

    u = q / np.linalg.norm(q)
    R = np.empty((3, 3))
    _quat_matrix(u, R)
    np.testing.assert_allclose(R, rot.quat_to_matrix(u), atol=1e-13)


@pytest.mark.parametrize("bad", [np.zeros(4), np.array([np.nan, 0, 0, 1.0]), np.zeros((2, 4)), np.ones(3)])
def test_bad_quaternions_are_refused(bad: np.ndarray) -> None:
    with pytest.raises(InputError, match="quaternion"):
        rot.quat_to_matrix(bad)


def test_bad_matrix_is_refused() -> None:
    with pytest.raises(InputError, match="3, 3"):
        rot.matrix_to_quat(np.eye(4))
