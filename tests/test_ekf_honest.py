"""The honest filter: the calibration's error and the print's shape considered, a wrong first
pose recovered from."""

import dataclasses

import cv2
import numpy as np
import pytest

from pipeline.board import board_corners_W
from pipeline.camera import T_B_C, camera_pose, intrinsics, project
from pipeline.estimators.ekf import run_ekf
from pipeline.estimators.ekf_model import ekf_model
from pipeline.estimators.ekf_state import attitude_residual
from pipeline.estimators.vision_input import board_shape_modes, pnp_pose_jacobians
from pipeline.geometry import (
    quat_conj,
    quat_from_rotvec,
    quat_mul,
    quat_normalize,
    quat_to_rotvec,
    rotmat_to_quat,
    transform_inv,
)
from pipeline.metrics import chi2_ppf, nees
from tests.test_estimators_fusion import stationary_log

P0_W = np.array([0.0, 0.0, 3.0])
LEVEL = np.array([1.0, 0.0, 0.0, 0.0])
POSE = [0, 1, 2, 6, 7, 8]
#: runs the over-confident variant of a consider test is scored on: its NEES is several times
#: the interval's top, which a few runs show; the consistent filter is scored on all of them
FEW = 8


def _jacobian(cfg, p_WB=P0_W):
    """``G`` (6, 7) of a level pose at ``p_WB`` over the board, at 640 x 360."""
    K = intrinsics(cfg.camera, 640, 360).K
    X = board_corners_W(cfg.board)
    modes = board_shape_modes(cfg.board, X)
    return pnp_pose_jacobians(K, T_B_C(cfg.camera), X, p_WB, LEVEL, 1.0, modes)[1]


def _moved(vis, d):
    """The poses moved by one run-constant error ``d = (δp, δθ)``."""
    q = np.array([quat_normalize(quat_mul(q, quat_from_rotvec(d[3:]))) for q in vis.q_WB])
    return dataclasses.replace(vis, p_WB=vis.p_WB + d[:3], q_WB=q)


def _with_calibration_error(cfg, vis, dk):
    """The poses as a PnP with intrinsics off by ``dk`` gives them, and each frame's G."""
    G = _jacobian(cfg)
    return _moved(vis, G[:, :4] @ dk), np.repeat(G[None], len(vis.timestamps_ns), axis=0)


def _flat_print(model):
    """The filter told the board is a rigid plane (only the calibration considered)."""
    return dataclasses.replace(model, board_shape_std_m=(0.0, 0.0, 0.0))


def _pnp_error(cfg, true_corners_W, p_WB=P0_W, dk=None):
    """The body pose error (δp [m], δθ [rad]) OpenCV's PnP on the printed plane returns for a
    level camera at ``p_WB`` seeing corners at ``true_corners_W``, solved with intrinsics off by
    ``dk`` (f_x, f_y, c_x, c_y) [px]."""
    K = intrinsics(cfg.camera, 640, 360).K
    T_BC = T_B_C(cfg.camera)
    uv = project(K, camera_pose(p_WB, LEVEL, T_BC), true_corners_W)
    K_used = K.copy()
    if dk is not None:
        K_used[0, 0], K_used[1, 1], K_used[0, 2], K_used[1, 2] = K[[0, 1, 0, 1], [0, 1, 2, 2]] + dk
    X = board_corners_W(cfg.board)
    ok, rvec, tvec = cv2.solvePnP(X, uv, K_used, None, flags=cv2.SOLVEPNP_ITERATIVE)
    assert ok  # refined to convergence: lateral shift and tilt are nearly one direction here
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 200, 1e-15)
    rvec, tvec = cv2.solvePnPRefineLM(X, uv, K_used, None, rvec, tvec, crit)
    T_CW = np.eye(4)
    T_CW[:3, :3], T_CW[:3, 3] = cv2.Rodrigues(rvec)[0], tvec.ravel()
    T_WB = transform_inv(T_CW) @ transform_inv(T_BC)
    q = rotmat_to_quat(T_WB[:3, :3])
    return np.concatenate([T_WB[:3, 3] - p_WB, quat_to_rotvec(quat_mul(quat_conj(LEVEL), q))])


def _pnp_on_curled_print(cfg, beta, p_WB=P0_W):
    """:func:`_pnp_error` over a sheet whose corners lie ``board_shape_modes · β`` above it."""
    X = board_corners_W(cfg.board)
    raised = X.copy()
    raised[:, 2] = board_shape_modes(cfg.board, X) @ beta
    return _pnp_error(cfg, raised, p_WB)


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
        for std_told, out in ((std, considered), ((0.0,) * 4, ignored))[: 1 + (r < FEW)]:
            model = _flat_print(ekf_model(cfg, True, None, np.diag(np.square(std_told))))
            res = run_ekf(model, log, poses, P0_W, np.zeros(3), LEVEL, vision_consider_jac=G)
            out.append(np.mean(_pose_nees(res, tail)))
    lo, hi = (chi2_ppf(p, runs * 6) / runs for p in (0.025, 0.975))
    assert lo < np.mean(considered) < hi, (np.mean(considered), lo, hi)
    assert np.mean(ignored) > 3 * hi, np.mean(ignored)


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
        variants = ((S_k, told), (considered_intrinsics(cfg, None, None), blind))
        for cov, out in variants[: 1 + (r < FEW)]:
            model = _flat_print(ekf_model(cfg, True, None, cov))
            res = run_ekf(model, log, poses, P0_W, np.zeros(3), LEVEL, vision_consider_jac=G)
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
    from pipeline.estimators.ekf_state import BS, CONSIDER, KC, N_ERR, NominalState, update

    std = (0.5, 0.4, 0.3, 0.2)
    model = ekf_model(cfg, True, None, np.diag(np.square(std)))
    G = _jacobian(cfg)
    R = np.diag([4e-6] * 3 + [1e-6] * 3)
    z3 = np.zeros(3)
    x = NominalState(P0_W, z3, LEVEL, z3, z3, z3, z3)
    P = np.eye(N_ERR) * 1e-2
    P[KC, KC] = np.diag(np.square(std))
    P[BS, BS] = np.diag(np.square(model.board_shape_std_m))
    pose = np.r_[0:3, 6:9]
    P[np.ix_(pose, pose)] = np.eye(6) * 1e4  # no idea of the pose
    H = np.zeros((6, N_ERR))
    H[0:3, 0:3] = H[3:6, 6:9] = np.eye(3)
    H[:, CONSIDER] = G
    _, P_upd, ok = update(x, P, np.zeros(6), H, R, float("inf"))
    vis = VisionMeasurement(P0_W, LEVEL, R, G)
    _, P_re = reinitialise(model, x, P, vis)
    assert ok
    assert np.allclose(P_re[np.ix_(pose, pose)], P_upd[np.ix_(pose, pose)], rtol=1e-3, atol=1e-12)
    assert np.allclose(P_re[pose][:, CONSIDER], P_upd[pose][:, CONSIDER], rtol=1e-3, atol=1e-12)
    assert np.allclose(P_re[CONSIDER, CONSIDER], P[CONSIDER, CONSIDER])
    assert np.any(P_re[pose][:, BS])  # the print's shape is carried, as the intrinsics are


def test_the_shape_jacobian_is_what_opencvs_pnp_does_on_a_curled_print(cfg):
    """``G_β`` (first order) predicts the pose error of OpenCV's PnP on the printed plane over a
    curled, sagging, lifted sheet to 2 %, over the board's centre and 0.3 m off it (where the
    curl's slope pulls x and the tilt together: millimetres, not the centre's tenths)."""
    beta = np.array([0.003, 0.001, 0.0005])
    for p in (P0_W, np.array([0.3, 0.2, 3.0])):
        d_cv = _pnp_on_curled_print(cfg, beta, p)
        d_G = _jacobian(cfg, p)[:, 4:] @ beta
        assert np.abs(d_cv[2]) > 5e-4  # a height error of half a millimetre or more
        np.testing.assert_allclose(d_G, d_cv, rtol=0.02, atol=2e-3 * np.abs(d_cv).max())
    assert np.abs(_pnp_on_curled_print(cfg, beta, np.array([0.3, 0.2, 3.0]))[0]) > 2e-3


def test_the_intrinsics_jacobian_is_what_opencvs_pnp_does_with_a_wrong_k(cfg):
    """``G_k`` predicts the pose error of OpenCV's PnP solved with one intrinsic 1 px off to
    5 % over the board's centre and 0.3 m off it (a flipped sign would be 200 % off; errors of
    f and c together add a second-order term along PnP's weak lateral/tilt direction)."""
    X = board_corners_W(cfg.board)
    for dk in np.eye(4)[[0, 2, 3]]:
        for p in (P0_W, np.array([0.3, 0.2, 3.0])):
            d_cv = _pnp_error(cfg, X, p, dk)
            np.testing.assert_allclose(_jacobian(cfg, p)[:, :4] @ dk, d_cv, rtol=0.05,
                                       atol=0.05 * np.abs(d_cv).max())  # fmt: skip


def test_the_filters_shape_family_is_the_worlds_sheet_without_its_waves(cfg):
    """``board_shape_modes · (curl, sag, 0)`` is the world's surface of a sheet without waves,
    and synthetic poses over the default sheet (waves too) are OpenCV's PnP on its true corners
    (noise off): the synthetic detector is a PnP on the printed plane."""
    from pipeline.board import board_corners_true_W, board_surface_z_m
    from pipeline.estimators.common import GroundTruth
    from pipeline.estimators.vision_input import synthesize_vision_poses

    b = dataclasses.replace(cfg.board, waviness_m=0.0)
    X = board_corners_W(b)
    np.testing.assert_allclose(board_shape_modes(b, X) @ [b.curl_m, b.sag_m, 0.0],
                               board_surface_z_m(b, X[:, 0], X[:, 1]), atol=1e-15)  # fmt: skip
    sv = dataclasses.replace(cfg.estimators.synthetic_vision, position_std_m=0.0,
                             attitude_std_rad=0.0)  # fmt: skip
    est = dataclasses.replace(cfg.estimators, synthetic_vision=sv)
    quiet = dataclasses.replace(cfg, estimators=est)
    p = np.array([0.3, 0.2, 3.0])
    gt = GroundTruth(np.array([0], np.int64), p[None], LEVEL[None], np.zeros((1, 3)),
                     np.zeros((1, 3)), np.zeros((1, 3)))  # fmt: skip
    vis = synthesize_vision_poses(quiet, gt, np.array([0], np.int64), np.random.default_rng(0))
    assert vis.found[0]
    d_syn = np.concatenate(
        [vis.p_WB[0] - p, quat_to_rotvec(quat_mul(quat_conj(LEVEL), vis.q_WB[0]))]
    )
    d_cv = _pnp_error(cfg, board_corners_true_W(cfg.board), p)
    assert abs(d_cv[0]) > 2e-3  # millimetres off the centre
    np.testing.assert_allclose(d_syn, d_cv, rtol=0.02, atol=0.02 * np.abs(d_cv).max())


@pytest.mark.slow
def test_the_prints_shape_is_considered_not_averaged_away(cfg):
    """12 stationary runs over a sheet of its own curl, sag and lift (drawn with the filter's
    σ, the poses OpenCV's PnP on the printed plane): the ekf that considers the shape scores a
    pose NEES inside the χ² 95 % interval of 6; told the print is a plane it is over-confident."""
    std = np.asarray(ekf_model(cfg, True).board_shape_std_m)
    assert np.all(std > 0)
    K = intrinsics(cfg.camera, 640, 360).K
    R = pnp_pose_jacobians(K, T_B_C(cfg.camera), board_corners_W(cfg.board), P0_W, LEVEL, 0.05)[0]
    runs, n, tail = 12, 500, 200
    considered, ignored = [], []
    for r in range(runs):
        rng = np.random.default_rng(900 + r)
        log, vis = stationary_log(cfg, n, rng)
        m = len(vis.timestamps_ns)
        # each frame's noise as PnP has it at 0.05 px (its height σ a tenth of its lateral)
        noise = rng.multivariate_normal(np.zeros(6), R, size=m)
        p = P0_W + noise[:, :3]
        q = np.array([quat_from_rotvec(e) for e in noise[:, 3:]])
        vis = dataclasses.replace(vis, p_WB=p, q_WB=q)
        poses = _moved(vis, _pnp_on_curled_print(cfg, rng.standard_normal(3) * std))
        G = np.repeat(_jacobian(cfg)[None], m, axis=0)
        cov = np.repeat(R[None], m, axis=0)
        variants = (
            (ekf_model(cfg, True), considered),
            (_flat_print(ekf_model(cfg, True)), ignored),
        )
        for model, out in variants[: 1 + (r < FEW)]:
            res = run_ekf(model, log, poses, P0_W, np.zeros(3), LEVEL, cov, vision_consider_jac=G)
            out.append(np.mean(_pose_nees(res, tail)))
    lo, hi = (chi2_ppf(p, runs * 6) / runs for p in (0.025, 0.975))
    assert lo < np.mean(considered) < hi, (np.mean(considered), lo, hi)
    assert np.mean(ignored) > 1.5 * hi, np.mean(ignored)  # twice the 6 of a true σ


def _onboard_nees_after_first_pose(run, settle_s=1.0):
    """The onboard filter's position NEES (per axis on its σ, as the loop's table gives it)
    from ``settle_s`` after the first pose it was given to the end of the flight."""
    from pipeline.files.rundir import RunPaths, read_csv, read_groundtruth
    from pipeline.files.visionfiles import read_poses

    paths = RunPaths(run)
    gt = read_groundtruth(paths)
    _, ob = read_csv(paths.onboard, 28)
    poses = read_poses(paths.mav0 / "onboard0" / "poses.csv")
    first = int(poses.timestamps_ns[np.argmax(poses.found)])
    after = gt.timestamps_ns >= first + int(settle_s * 1e9)
    err = ob[:, 0:3] - gt.p_W
    return float(np.mean(np.sum((err / ob[:, 19:22]) ** 2, axis=1)[after]))


@pytest.mark.slow
def test_the_accelerometers_scale_is_estimated_through_an_approach_on_gps(cfg, tmp_path):
    """Random start 4 flown on the synthetic camera (15 s, PPO, the default profile): it flies
    in on its GPS estimate, sees the board at 1.1 s, loses it, sees it again. The climb and
    brake on GPS leave a vertical velocity error that the accelerometer's 1 % scale factor
    makes; with the scale factors as states the onboard filter's NEES after the first pose is
    that of a true σ; told the datasheet has no scale error it is an order of magnitude over
    (its position metres-sure and 0.4 m off, its poses gated out)."""
    from pipeline.config import config_from_layers, config_to_dict
    from pipeline.stages.fly import fly_synthetic

    def flown(name, layer):
        c = config_from_layers([(config_to_dict(cfg), "config"), (layer, "test")])
        fly_synthetic(c, "random", tmp_path / name, duration_s=8.0, force=True)
        return _onboard_nees_after_first_pose(tmp_path / name)

    base = {"seed": 4, "controller": {"feedback": "vision"}}
    with_states = flown("states", base)
    blind = {**base, "estimators": {"ekf": {"datasheet": {"accel": {"scale_factor_std": 0.0}}}}}
    without = flown("blind", blind)
    assert with_states < 6.0, with_states  # 3.8 (3 for a true σ over many flights)
    assert without > 20.0, without  # 37.7
