"""The honest filter: the calibration's error considered, a wrong first pose recovered from."""

import dataclasses

import numpy as np
import pytest

from pipeline.board import board_corners_W
from pipeline.camera import T_B_C, intrinsics
from pipeline.estimators.ekf import run_ekf
from pipeline.estimators.ekf_model import ekf_model
from pipeline.estimators.ekf_state import attitude_residual
from pipeline.estimators.vision_input import pnp_pose_jacobians
from pipeline.geometry import quat_from_rotvec, quat_mul, quat_normalize
from pipeline.metrics import chi2_ppf, nees
from tests.test_estimators_fusion import stationary_log

P0_W = np.array([0.0, 0.0, 3.0])
LEVEL = np.array([1.0, 0.0, 0.0, 0.0])
POSE = [0, 1, 2, 6, 7, 8]


def _with_calibration_error(cfg, vis, dk):
    """The poses as a PnP with intrinsics off by ``dk`` gives them, and each frame's G."""
    K = intrinsics(cfg.camera, 640, 360).K
    G = pnp_pose_jacobians(K, T_B_C(cfg.camera), board_corners_W(cfg.board), P0_W, LEVEL, 1.0)[1]
    d = G @ dk
    q = np.array([quat_normalize(quat_mul(q, quat_from_rotvec(d[3:]))) for q in vis.q_WB])
    poses = dataclasses.replace(vis, p_WB=vis.p_WB + d[:3], q_WB=q)
    return poses, np.repeat(G[None], len(vis.timestamps_ns), axis=0)


def _pose_nees(res, tail):
    e_p = P0_W - res.estimate.p_W[-tail:]
    e_th = np.array([attitude_residual(q, LEVEL) for q in res.estimate.q_WB[-tail:]])
    P = res.P[-tail:][:, POSE][:, :, POSE]
    return nees(np.hstack([e_p, e_th]), P)


@pytest.mark.slow
def test_the_calibrations_error_is_considered_not_averaged_away(cfg):
    """20 stationary runs, each with its own constant error of the intrinsics (σ 3, 3, 2, 2 px
    at 640 px): the ekf that considers it scores a pose NEES inside the χ² 95 % interval of 6;
    the same filter told the K is exact averages the error away and is over-confident."""
    std = (3.0, 3.0, 2.0, 2.0)
    runs, n, tail = 20, 300, 100
    considered, ignored = [], []
    for r in range(runs):
        rng = np.random.default_rng(500 + r)
        log, vis = stationary_log(cfg, n, rng)
        poses, G = _with_calibration_error(cfg, vis, rng.standard_normal(4) * std)
        for std_told, out in ((std, considered), ((0.0,) * 4, ignored)):
            model = ekf_model(cfg, True, None, np.diag(np.square(std_told)))
            res = run_ekf(model, log, poses, P0_W, np.zeros(3), LEVEL, vision_K_jac=G)
            out.append(np.mean(_pose_nees(res, tail)))
    lo, hi = (chi2_ppf(p, runs * 6) / runs for p in (0.025, 0.975))
    assert lo < np.mean(considered) < hi, (np.mean(considered), lo, hi)
    assert np.mean(ignored) > 3 * hi


@pytest.mark.slow
def test_the_detectors_scale_bias_is_considered_on_frames(cfg):
    """20 stationary runs whose every pose carries one image-scale error ``s`` of the detector
    (a common focal scale, σ_s = 3 × 10⁻³ here, drawn per run): the ekf given
    ``considered_intrinsics`` for frames (its ``σ_s² f fᵀ`` term) scores a pose NEES inside the
    χ² 95 % interval; without the term (σ_s = 0, or poses not from frames) it is over-confident."""
    from pipeline.estimators.runner import considered_intrinsics

    ekf = dataclasses.replace(cfg.estimators.ekf, vision_scale_std=3e-3)
    scaled = dataclasses.replace(cfg, estimators=dataclasses.replace(cfg.estimators, ekf=ekf))
    S_k = considered_intrinsics(scaled, None, (640, 360))
    assert np.array_equal(considered_intrinsics(scaled, None, None), np.zeros((4, 4)))
    K = intrinsics(cfg.camera, 640, 360).K
    np.testing.assert_allclose(
        S_k, 9e-6 * np.outer([K[0, 0], K[1, 1], 0, 0], [K[0, 0], K[1, 1], 0, 0])
    )
    runs, n, tail = 20, 300, 100
    told, blind = [], []
    for r in range(runs):
        rng = np.random.default_rng(700 + r)
        log, vis = stationary_log(cfg, n, rng)
        s = 3e-3 * rng.standard_normal()
        poses, G = _with_calibration_error(cfg, vis, np.array([K[0, 0], K[1, 1], 0.0, 0.0]) * s)
        for cov, out in ((S_k, told), (considered_intrinsics(cfg, None, None), blind)):
            res = run_ekf(ekf_model(cfg, True, None, cov), log, poses, P0_W, np.zeros(3), LEVEL,
                          vision_K_jac=G)  # fmt: skip
            out.append(np.mean(_pose_nees(res, tail)))
    lo, hi = (chi2_ppf(p, runs * 6) / runs for p in (0.025, 0.975))
    assert lo < np.mean(told) < hi, (np.mean(told), lo, hi)
    assert np.mean(blind) > 2 * hi, np.mean(blind)


def test_a_wrong_first_pose_is_left_after_repeated_rejections(cfg):
    """A cold start from a wrong pose at t = 0 (a tilt of 0.4 rad and 0.5 m off: what PnP's
    planar twin can give) rejects the right poses that follow, then starts again from them
    after ``reinit_after_rejections``; without the rule it is still wrong seconds later. The
    start takes that frame's own covariance."""
    log, vis = stationary_log(cfg, 400, np.random.default_rng(9))
    p, q = vis.p_WB.copy(), vis.q_WB.copy()
    p[0] = P0_W + [0.5, 0.0, 0.1]
    q[0] = quat_from_rotvec([0.4, 0.0, 0.0])
    wrong = dataclasses.replace(vis, p_WB=p, q_WB=q)
    model = dataclasses.replace(ekf_model(cfg, True), initialisation="sensors")
    cov = np.repeat(np.diag([9e-6] * 3 + [4e-6] * 3)[None], len(vis.timestamps_ns), axis=0)
    cov[0] = np.diag([1e-4] * 3 + [2e-5] * 3)
    res = run_ekf(model, log, wrong, P0_W, np.zeros(3), LEVEL, cov)
    assert np.allclose(res.P[0][np.ix_(POSE, POSE)], cov[0])  # the start: that frame's Σ
    assert res.n_vision_reinits == 1 and res.n_vision_rejected == model.reinit_after_rejections
    end = res.estimate
    assert np.linalg.norm(end.p_W[-1] - P0_W) < 0.01
    assert np.linalg.norm(attitude_residual(end.q_WB[-1], LEVEL)) < 0.005
    stuck = run_ekf(
        dataclasses.replace(model, reinit_after_rejections=10**6), log, wrong, P0_W, np.zeros(3),
        LEVEL, cov,
    )  # fmt: skip
    assert stuck.n_vision_reinits == 0 and stuck.n_vision_used <= 1
    assert np.linalg.norm(attitude_residual(stuck.estimate.q_WB[-1], LEVEL)) > 0.1
    # a gate at the cold prior: a first pose metres away is not taken either
    assert (
        np.linalg.norm(stuck.estimate.p_W[-1] - P0_W) > 0.1
        or np.linalg.norm(attitude_residual(stuck.estimate.q_WB[-1], LEVEL)) > 0.1
    )
    assert chi2_ppf(model.gate_probability, 6) > 0  # the gate is on


def test_the_cold_start_gates_the_first_pose_against_the_imu_and_gps(cfg):
    """A pose at t = 0 fifteen metres from the GPS fix is not taken (the 2 m σ of a fix admits
    one a few metres off): the filter starts from TRIAD and the fix, and takes the right poses
    that follow; a pose within the prior's σ is taken (with its own covariance, as above)."""
    log, vis = stationary_log(cfg, 200, np.random.default_rng(11))
    p = vis.p_WB.copy()
    p[0] = P0_W + [15.0, 0.0, 0.0]
    far = dataclasses.replace(vis, p_WB=p)
    model = dataclasses.replace(ekf_model(cfg, True), initialisation="sensors")
    res = run_ekf(model, log, far, P0_W, np.zeros(3), LEVEL)
    assert np.array_equal(res.estimate.p_W[0], log.gps_p_W[0])
    assert res.n_vision_reinits == 0 and res.n_vision_used == int(vis.found.sum()) - 1
    assert np.linalg.norm(res.estimate.p_W[-1] - P0_W) < 0.01
    near = run_ekf(model, log, vis, P0_W, np.zeros(3), LEVEL)
    assert np.array_equal(near.estimate.p_W[0], vis.p_WB[0])


def test_a_restart_from_a_pose_carries_the_calibrations_error_as_an_update_would(cfg):
    """Restarting the pose from a vision pose gives the covariance a Schmidt update of that pose
    gives from a vague prior: the pose block G Σ_k Gᵀ + R and the cross term -G Σ_k (the pose's
    error is -G δk - n); the GPS wander and the intrinsics keep theirs."""
    from pipeline.estimators.ekf import VisionMeasurement, reinitialise
    from pipeline.estimators.ekf_state import KC, N_ERR, NominalState, update

    std = (0.5, 0.4, 0.3, 0.2)
    model = ekf_model(cfg, True, None, np.diag(np.square(std)))
    K = intrinsics(cfg.camera, 640, 360).K
    G = pnp_pose_jacobians(K, T_B_C(cfg.camera), board_corners_W(cfg.board), P0_W, LEVEL, 1.0)[1]
    R = np.diag([4e-6] * 3 + [1e-6] * 3)
    z3 = np.zeros(3)
    x = NominalState(P0_W, z3, LEVEL, z3, z3, z3, z3)
    P = np.eye(N_ERR) * 1e-2
    P[KC, KC] = np.diag(np.square(std))
    pose = np.r_[0:3, 6:9]
    P[np.ix_(pose, pose)] = np.eye(6) * 1e4  # no idea of the pose
    H = np.zeros((6, N_ERR))
    H[0:3, 0:3] = H[3:6, 6:9] = np.eye(3)
    H[:, KC] = G
    _, P_upd, ok = update(x, P, np.zeros(6), H, R, float("inf"))
    vis = VisionMeasurement(P0_W, LEVEL, R, G)
    _, P_re = reinitialise(model, x, P, vis)
    assert ok
    assert np.allclose(P_re[np.ix_(pose, pose)], P_upd[np.ix_(pose, pose)], rtol=1e-3, atol=1e-12)
    assert np.allclose(P_re[pose][:, KC], P_upd[pose][:, KC], rtol=1e-3, atol=1e-12)
    assert np.allclose(P_re[KC, KC], P[KC, KC])
