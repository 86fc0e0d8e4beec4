"""PnP: known poses recovered from synthetic projections; the planar and 180° ambiguities."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.board import board_corners_W
from pipeline.camera import T_B_C, intrinsics, project
from pipeline.config import Config
from pipeline.geometry import (
    euler321_to_quat,
    quat_angle_rad,
    quat_to_euler321,
    quat_to_rotmat,
    rotmat_to_quat,
    transform,
    transform_inv,
)
from pipeline.vision.corner_error import project_corners
from pipeline.vision.pnp import METHODS, body_pose, floor_pose, solve_board_pose, symmetric_twin


def _body_pose(rng: np.random.Generator, yaw_range: float = 1.2) -> np.ndarray:
    q = euler321_to_quat(*rng.uniform(-0.3, 0.3, 2), rng.uniform(-yaw_range, yaw_range))
    return transform(quat_to_rotmat(q), [*rng.uniform(-0.3, 0.3, 2), rng.uniform(2.0, 4.0)])


@pytest.fixture(scope="module")
def setup(cfg: Config) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return intrinsics(cfg.camera, 1920, 1080).K, board_corners_W(cfg.board), T_B_C(cfg.camera)


def test_noise_free_pose_recovered_to_1e9(setup: tuple) -> None:
    K, corners_W, T_BC = setup
    rng = np.random.default_rng(0)
    for _ in range(20):
        T_W_B = _body_pose(rng)
        uv = project(K, T_W_B @ T_BC, corners_W)
        pose = solve_board_pose(uv, corners_W, K, T_BC, method="ippe")
        assert np.abs(pose.T_W_B - T_W_B).max() < 1e-9
        assert np.abs(pose.T_W_C - T_W_B @ T_BC).max() < 1e-9
        assert pose.reproj_rms_px < 1e-6


def test_the_models_floor_is_the_truth_lift_and_focal_error_it_misses(setup: tuple) -> None:
    """The floor (the pose PnP gives on the true corners): the truth for a flat print and an
    exact K; a level camera h too low over a print lifted by h; a camera 1 % too far with a
    focal length 1 % long (the board seen through a longer lens looks further away)."""
    K, corners_W, T_BC = setup
    T_W_B = transform(np.eye(3), [0.05, -0.02, 3.0])
    T_W_C = T_W_B @ T_BC
    zero = np.zeros(5)
    uv = project_corners(K, zero, T_W_C, corners_W)
    flat = floor_pose(uv, T_W_C, corners_W, K, None, T_BC)
    assert np.abs(flat.T_W_B - T_W_B).max() < 1e-9
    lifted = corners_W + [0.0, 0.0, 0.002]
    uv_lifted = project_corners(K, zero, T_W_C, lifted)
    low = floor_pose(uv_lifted, T_W_C, corners_W, K, None, T_BC).p_WB - T_W_B[:3, 3]
    assert low == pytest.approx([0.0, 0.0, -0.002], abs=1e-7)
    K_long = K.copy()
    K_long[0, 0] *= 1.01
    K_long[1, 1] *= 1.01
    far = floor_pose(uv, T_W_C, corners_W, K_long, None, T_BC)
    dz = far.T_W_C[2, 3] - T_W_C[2, 3]
    assert dz == pytest.approx(0.01 * T_W_C[2, 3], rel=1e-6)


@pytest.mark.parametrize("method", sorted(METHODS))
def test_every_method_recovers_noise_free_pose(setup: tuple, method: str) -> None:
    K, corners_W, T_BC = setup
    rng = np.random.default_rng(1)
    T_W_B = _body_pose(rng)
    pose = solve_board_pose(project(K, T_W_B @ T_BC, corners_W), corners_W, K, T_BC, method=method)
    assert np.abs(pose.T_W_B - T_W_B).max() < 1e-6


def test_noise_0p1px_tolerance(setup: tuple) -> None:
    """0.1 px corner noise at 2-4 m, 1080p: position RMS < 10 mm, attitude RMS < 3 mrad.

    (Measured 7 mm and 2.1 mrad: a 0.6 m target at 3 m couples tilt with lateral position.)
    """
    K, corners_W, T_BC = setup
    rng = np.random.default_rng(2)
    e_p, e_q, rms = [], [], []
    for _ in range(100):
        T_W_B = _body_pose(rng)
        uv = project(K, T_W_B @ T_BC, corners_W) + rng.normal(0.0, 0.1, (len(corners_W), 2))
        pose = solve_board_pose(uv, corners_W, K, T_BC)
        e_p.append(np.linalg.norm(pose.p_WB - T_W_B[:3, 3]))
        e_q.append(quat_angle_rad(pose.q_WB, rotmat_to_quat(T_W_B[:3, :3])))
        rms.append(pose.reproj_rms_px)
    assert np.sqrt(np.mean(np.square(e_p))) < 0.010
    assert np.sqrt(np.mean(np.square(e_q))) < 3e-3
    # Residual RMS of a 2-D point with 0.1 px per axis, less the 6 fitted parameters.
    assert np.mean(rms) == pytest.approx(0.1 * np.sqrt(2 * (70 - 6) / 70), rel=0.1)


def test_body_pose_inverts_the_renderer_convention(setup: tuple) -> None:
    """T_W_C = T_W_B @ T_B_C (how frames are rendered) ⇔ T_W_B = T_W_C @ inv(T_B_C)."""
    _, _, T_BC = setup
    T_W_B = _body_pose(np.random.default_rng(3))
    T_W_C, T_W_B_back = body_pose(transform_inv(T_W_B @ T_BC), T_BC)
    assert np.allclose(T_W_C, T_W_B @ T_BC, atol=1e-12)
    assert np.allclose(T_W_B_back, T_W_B, atol=1e-12)


def test_symmetric_twin_sees_reversed_corners(setup: tuple) -> None:
    K, corners_W, T_BC = setup
    T_W_C = _body_pose(np.random.default_rng(4)) @ T_BC
    twin_T_W_C = transform_inv(symmetric_twin(transform_inv(T_W_C)))
    assert np.allclose(project(K, twin_T_W_C, corners_W), project(K, T_W_C, corners_W)[::-1])


@pytest.mark.parametrize("yaw", [0.3, 2.8, -2.0])
def test_180_degree_ambiguity(setup: tuple, yaw: float) -> None:
    """Either corner order gives the same pose; the prior picks the twin, else |yaw| <= 90°."""
    K, corners_W, T_BC = setup
    T_W_B = transform(quat_to_rotmat(euler321_to_quat(0.05, -0.04, yaw)), [0.1, -0.2, 3.0])
    T_W_C = T_W_B @ T_BC
    uv = project(K, T_W_C, corners_W)
    for order in (uv, uv[::-1]):
        with_prior = solve_board_pose(order, corners_W, K, T_BC, prior_T_W_C=T_W_C)
        assert np.abs(with_prior.T_W_B - T_W_B).max() < 1e-9
        no_prior = solve_board_pose(order, corners_W, K, T_BC)
        yaw_found = quat_to_euler321(no_prior.q_WB)[2]
        assert -np.pi / 2 < yaw_found <= np.pi / 2
        expected = yaw if abs(yaw) <= np.pi / 2 else yaw - np.sign(yaw) * np.pi
        assert yaw_found == pytest.approx(expected, abs=1e-9)


def test_planar_twin_is_the_worse_fit(setup: tuple) -> None:
    """IPPE's second solution reprojects worse; the chosen one is the true pose, with a prior
    on the wrong twin too (it is only consulted when the twins fit equally well)."""
    K, corners_W, T_BC = setup
    T_W_B = transform(quat_to_rotmat(euler321_to_quat(0.4, 0.2, 0.1)), [0.0, 0.0, 1.5])
    T_W_C = T_W_B @ T_BC
    uv = project(K, T_W_C, corners_W)
    wrong = T_W_C.copy()
    wrong[:3, :3] = quat_to_rotmat(euler321_to_quat(-0.4, -0.2, 0.1)) @ T_W_C[:3, :3]
    pose = solve_board_pose(uv, corners_W, K, T_BC, prior_T_W_C=wrong)
    assert np.abs(pose.T_W_B - T_W_B).max() < 1e-9


def test_unknown_method_rejected(setup: tuple) -> None:
    K, corners_W, T_BC = setup
    with pytest.raises(ValueError, match="unknown PnP method"):
        solve_board_pose(np.zeros((len(corners_W), 2)), corners_W, K, T_BC, method="epnp")


def test_corners_off_the_board_are_dropped_and_the_pose_solved_from_the_rest(setup) -> None:
    """Four corners moved 6 px (a leaf over them) on 0.1 px noise: without the outlier rule
    the pose is centimetres off; with it those four are dropped, the pose is what the clean
    corners give, and a clean frame keeps every corner (20 poses)."""
    K, corners_W, T_BC = setup
    rng = np.random.default_rng(5)
    for _ in range(20):
        T_W_B = _body_pose(rng)
        uv = project(K, T_W_B @ T_BC, corners_W) + rng.normal(0.0, 0.1, (len(corners_W), 2))
        clean = solve_board_pose(uv, corners_W, K, T_BC, outlier_min_px=0.5)
        assert clean.inliers is not None and clean.inliers.all()
        hit = rng.choice(len(corners_W), 4, replace=False)
        bad = uv.copy()
        bad[hit] += 6.0 * np.array([np.cos(a := rng.uniform(0, 2 * np.pi)), np.sin(a)])
        naive = solve_board_pose(bad, corners_W, K, T_BC)
        robust = solve_board_pose(bad, corners_W, K, T_BC, outlier_min_px=0.5)
        assert robust.inliers is not None and set(np.flatnonzero(~robust.inliers)) == set(hit)
        err = np.linalg.norm(robust.p_WB - T_W_B[:3, 3])
        assert err < 2.0 * np.linalg.norm(clean.p_WB - T_W_B[:3, 3]) + 1e-3
        assert np.linalg.norm(naive.p_WB - T_W_B[:3, 3]) > 3.0 * err
        assert robust.reproj_rms_px < 0.2 < naive.reproj_rms_px
