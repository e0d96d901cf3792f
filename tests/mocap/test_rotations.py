import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from keypose_flow.mocap import rotations as r


@pytest.fixture
def rv():
    rng = np.random.default_rng(0)
    v = rng.normal(size=(500, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True) * rng.uniform(0, np.pi - 1e-3, (500, 1))


def test_rotvec_matrix_quat_agree_with_scipy(rv):
    R = r.rotvec_to_matrix(rv)
    np.testing.assert_allclose(R, Rotation.from_rotvec(rv).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(r.matrix_to_rotvec(R), rv, atol=1e-9)
    q = r.rotvec_to_quat(rv)
    np.testing.assert_allclose(r.quat_to_matrix(q), R, atol=1e-12)
    np.testing.assert_allclose(r.quat_to_rotvec(q), rv, atol=1e-9)
    np.testing.assert_allclose(np.abs(np.sum(r.matrix_to_quat(R) * q, -1)), 1.0, atol=1e-12)


@pytest.mark.parametrize("order", ["xyz", "zyx", "yxz", "zxy"])
def test_euler_first_axis_applied_first(order, rv):
    ang = Rotation.from_rotvec(rv).as_euler(order)  # scipy lowercase = extrinsic: first applied first
    np.testing.assert_allclose(r.euler_to_matrix(ang, order), Rotation.from_rotvec(rv).as_matrix(),
                               atol=1e-12)
    back = r.matrix_to_euler(r.rotvec_to_matrix(rv), order)
    np.testing.assert_allclose(r.euler_to_matrix(back, order), r.rotvec_to_matrix(rv), atol=1e-12)


def test_slerp_endpoints_constant_speed_and_shorter_arc():
    q0 = r.rotvec_to_quat(np.array([0.0, 0.0, 0.0]))
    q1 = r.rotvec_to_quat(np.array([0.0, 0.0, 2.0]))
    t = np.linspace(0, 1, 11)
    q = r.quat_slerp(q0, -q1, t)  # sign flip must not change the path
    np.testing.assert_allclose(r.quat_to_rotvec(q)[:, 2], 2.0 * t, atol=1e-12)


def test_quat_mean_of_symmetric_spread():
    base = r.rotvec_to_quat(np.array([0.3, -0.2, 1.0]))
    d = r.rotvec_to_quat(np.array([[0.2, 0, 0], [-0.2, 0, 0], [0, 0.1, 0], [0, -0.1, 0]]))
    qs = r.quat_multiply(base, d)
    m = r.quat_mean(qs, axis=0)
    assert abs(abs(np.dot(m, base)) - 1.0) < 1e-9
