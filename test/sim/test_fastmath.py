"""The inner-loop quaternion formulas agree with scipy's Rotation (the reference)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from uav_corridor.sim import fastmath as fm

angle = st.floats(-3.1, 3.1)
small = st.floats(-1.5, 1.5)


def quat(yaw: float, pitch: float, roll: float) -> tuple[float, float, float, float]:
    return tuple(Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat())


@settings(max_examples=60, deadline=None)
@given(angle, small, angle)
def test_euler_round_trip_matches_scipy(yaw: float, pitch: float, roll: float) -> None:
    q = fm.quat_from_euler_zyx(yaw, pitch, roll)
    ref = Rotation.from_euler("ZYX", [yaw, pitch, roll])
    assert np.allclose(np.abs(np.dot(q, ref.as_quat())), 1.0, atol=1e-9)
    assert np.allclose(fm.euler_zyx(q), ref.as_euler("ZYX"), atol=1e-7)


@settings(max_examples=60, deadline=None)
@given(angle, small, angle, angle, small, angle)
def test_product_matrix_and_vectors_match_scipy(y1: float, p1: float, r1: float, y2: float,
                                                p2: float, r2: float) -> None:
    a, b = quat(y1, p1, r1), quat(y2, p2, r2)
    ref = Rotation.from_quat(a) * Rotation.from_quat(b)
    assert np.allclose(np.abs(np.dot(fm.quat_mul(a, b), ref.as_quat())), 1.0, atol=1e-9)
    m = fm.quat_to_matrix(a)
    assert np.allclose(np.reshape(m, (3, 3)), Rotation.from_quat(a).as_matrix(), atol=1e-12)
    v = (0.3, -1.2, 2.0)
    assert np.allclose(fm.mat_vec(m, v), Rotation.from_quat(a).apply(v), atol=1e-12)
    assert np.allclose(fm.mat_t_vec(m, v), Rotation.from_quat(a).inv().apply(v), atol=1e-12)
    assert np.allclose(fm.quat_mul(fm.quat_conj(a), a), (0, 0, 0, 1), atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3))
def test_rotvec_matches_scipy(v: list[float]) -> None:
    q = fm.quat_from_rotvec(tuple(v))
    ref = Rotation.from_rotvec(v).as_quat()
    assert np.allclose(np.abs(np.dot(q, ref)), 1.0, atol=1e-9)
    assert math.isclose(np.linalg.norm(q), 1.0, abs_tol=1e-6) or np.linalg.norm(v) < 1e-6


def test_cross_product() -> None:
    assert np.allclose(fm.cross((1, 0, 0), (0, 1, 0)), (0, 0, 1))
    assert np.allclose(fm.cross((0.2, -1, 3), (4, 0.5, -2)), np.cross((0.2, -1, 3), (4, 0.5, -2)))
