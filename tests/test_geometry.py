import numpy as np
import pytest

from pipeline import geometry as g


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def test_quat_rotmat_round_trip(rng):
    q = g.quat_normalize(rng.normal(size=(50, 4)))
    R = g.quat_to_rotmat(q)
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)
    q2 = g.rotmat_to_quat(R)
    assert np.allclose(g.quat_sign_align(q2, q), q, atol=1e-12)


def test_quat_mul_composes_like_matrices(rng):
    a, b = g.quat_normalize(rng.normal(size=(2, 4)))
    assert np.allclose(
        g.quat_to_rotmat(g.quat_mul(a, b)), g.quat_to_rotmat(a) @ g.quat_to_rotmat(b)
    )
    assert np.allclose(g.quat_mul(a, g.quat_conj(a)), [1, 0, 0, 0])


def test_euler321_round_trip_and_definition(rng):
    e = rng.uniform([-3, -1.5, -3], [3, 1.5, 3], size=(40, 3))
    q = g.euler321_to_quat(e[:, 0], e[:, 1], e[:, 2])
    assert np.allclose(g.quat_to_euler321(q), e, atol=1e-12)
    r, p, y = 0.3, -0.2, 1.1
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    assert np.allclose(g.quat_to_rotmat(g.euler321_to_quat(r, p, y)), Rz @ Ry @ Rx)


def test_rotvec_round_trip(rng):
    r = rng.normal(size=(30, 3))
    r *= (rng.uniform(0, np.pi, 30) / np.linalg.norm(r, axis=1))[:, None]
    assert np.allclose(g.quat_to_rotvec(g.quat_from_rotvec(r)), r, atol=1e-10)
    assert np.allclose(g.quat_from_rotvec(np.zeros(3)), [1, 0, 0, 0])


def test_angle_invariant_to_sign(rng):
    a, b = g.quat_normalize(rng.normal(size=(2, 4)))
    assert np.isclose(g.quat_angle_rad(a, b), g.quat_angle_rad(a, -b))
    assert np.isclose(g.quat_angle_rad(a, a), 0.0, atol=1e-7)


def test_tum_reorder_round_trip(rng):
    q = rng.normal(size=(5, 4))
    xyzw = g.quat_wxyz_to_xyzw(q)
    assert np.allclose(xyzw[:, 3], q[:, 0]) and np.allclose(xyzw[:, :3], q[:, 1:])
    assert np.allclose(g.quat_xyzw_to_wxyz(xyzw), q)


def test_blender_camera_conversion():
    # A Blender camera with identity world matrix looks down -z_W with image up along +y_W.
    T_W_C = g.T_W_C_from_T_W_Cblender(np.eye(4))
    assert np.allclose(T_W_C[:3, 2], [0, 0, -1])  # optical axis
    assert np.allclose(T_W_C[:3, 1], [0, -1, 0])  # image down
    assert np.allclose(T_W_C[:3, 0], [1, 0, 0])  # image right
    T = g.transform(g.quat_to_rotmat(g.euler321_to_quat(0.1, 0.2, 0.3)), [1, 2, 3])
    assert np.allclose(g.T_W_C_from_T_W_Cblender(g.T_W_Cblender_from_T_W_C(T)), T)


def test_transform_inverse(rng):
    T = g.transform(g.quat_to_rotmat(g.quat_normalize(rng.normal(size=4))), rng.normal(size=3))
    assert np.allclose(T @ g.transform_inv(T), np.eye(4))
