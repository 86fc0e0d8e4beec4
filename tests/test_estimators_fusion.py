"""Hybrid (paper eqs. 17-18) and error-state EKF: exact replacement, convergence, NEES."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.config import Config
from pipeline.errors import InputError
from pipeline.estimators.common import SensorLog
from pipeline.estimators.conventional import MemsState, mems_model, mems_step, run_conventional
from pipeline.estimators.ekf import run_ekf
from pipeline.estimators.ekf_model import ekf_model
from pipeline.estimators.ekf_state import attitude_residual
from pipeline.estimators.hybrid import frame_steps, run_hybrid
from pipeline.estimators.vision_input import VisionPoses, synthesize_vision_poses
from pipeline.files.rundir import RunPaths, read_cam_index, read_groundtruth
from pipeline.files.sensorlog import read_sensor_log
from pipeline.geometry import quat_from_rotvec, quat_mul, quat_to_rotmat
from pipeline.metrics import chi2_interval, nees
from pipeline.stages.simulate import simulate
from tests.conftest import noise_free


@pytest.fixture(scope="module")
def hover_run(tmp_path_factory, cfg):
    d = tmp_path_factory.mktemp("fusion") / "hover"
    simulate(cfg, "hover", d, 4.0, progress=False)
    paths = RunPaths(d)
    return paths, read_groundtruth(paths), read_sensor_log(paths), read_cam_index(paths.cam)[0]


def with_vision_noise(cfg: Config, pos_m: float, att_rad: float) -> Config:
    e = cfg.estimators
    sv = dataclasses.replace(e.synthetic_vision, position_std_m=pos_m, attitude_std_rad=att_rad)
    return dataclasses.replace(cfg, estimators=dataclasses.replace(e, synthetic_vision=sv))


def test_hybrid_replaces_exactly_on_found_frames(paper_cfg, hover_run):
    _, gt, log, frame_t = hover_run
    vis = synthesize_vision_poses(paper_cfg, gt, frame_t, np.random.default_rng(3))
    found = vis.found.copy()
    found[1::3] = False  # some frames without the board
    vis = dataclasses.replace(vis, found=found)
    x0 = (gt.p_W[0], gt.v_W[0], gt.q_WB[0])
    model = mems_model(paper_cfg)
    est = run_hybrid(model, log, vis, *x0)
    steps = frame_steps(log.timestamps_ns, vis.timestamps_ns)
    for j, k in enumerate(steps):
        if found[j]:
            assert np.array_equal(est.p_W[k], vis.p_WB[j]) and np.array_equal(
                est.q_WB[k], vis.q_WB[j]
            )
            # paper eq. 17-18: the next step integrates from the image's pose, MEMS velocity kept
            if k + 1 < len(est.timestamps_ns):
                prev = MemsState(vis.p_WB[j], est.v_W[k], vis.q_WB[j])
                nxt = mems_step(
                    model, prev, log.gyro_B[k + 1], log.accel_B[k + 1], log.mag_B[k + 1]
                )
                assert np.array_equal(est.p_W[k + 1], nxt.p_W)
                assert np.array_equal(est.q_WB[k + 1], nxt.q_WB)
        elif k > 0:
            assert not np.array_equal(est.p_W[k], vis.p_WB[j])


def test_hybrid_without_vision_is_conventional(cfg, hover_run):
    _, gt, log, frame_t = hover_run
    vis = synthesize_vision_poses(cfg, gt, frame_t, np.random.default_rng(3))
    vis = dataclasses.replace(vis, found=np.zeros_like(vis.found))
    x0 = (gt.p_W[0], gt.v_W[0], gt.q_WB[0])
    h = run_hybrid(mems_model(cfg), log, vis, *x0)
    c = run_conventional(mems_model(cfg), log, *x0)
    assert np.array_equal(h.p_W, c.p_W) and np.array_equal(h.q_WB, c.q_WB)


def test_frame_off_the_imu_clock_is_refused():
    with pytest.raises(InputError, match="not on the IMU clock"):
        frame_steps(np.arange(10) * 10, np.array([0, 15]))


def test_ekf_converges_to_truth_on_noise_free_data(paper_cfg, tmp_path):
    quiet = with_vision_noise(noise_free(paper_cfg), 0.0, 0.0)
    d = tmp_path / "quiet"
    simulate(quiet, "hover", d, 6.0, progress=False)
    paths = RunPaths(d)
    gt, log = read_groundtruth(paths), read_sensor_log(paths)
    vis = synthesize_vision_poses(quiet, gt, read_cam_index(paths.cam)[0], np.random.default_rng(0))
    # The filter keeps the noisy default model; it starts 0.3 m, 0.2 m/s and 0.05 rad off.
    model = dataclasses.replace(ekf_model(paper_cfg, True), truth_init_std=(0.5, 0.5, 0.1))
    q0 = quat_mul(gt.q_WB[0], quat_from_rotvec([0.03, -0.02, 0.05]))
    res = run_ekf(model, log, vis, gt.p_W[0] + [0.3, -0.2, 0.1], gt.v_W[0] + 0.2, q0)
    e = res.estimate
    assert res.n_vision_rejected == 0
    assert np.linalg.norm(e.p_W[-1] - gt.p_W[-1]) < 1e-4
    assert np.linalg.norm(e.v_W[-1] - gt.v_W[-1]) < 1e-3
    assert np.linalg.norm(attitude_residual(e.q_WB[-1], gt.q_WB[-1])) < 1e-4
    assert np.linalg.norm(res.b_g[-1]) < 1e-4  # true biases are zero


from pipeline.sensors import gps_position_errors  # noqa: E402


def stationary_log(cfg: Config, n: int, rng: np.random.Generator) -> tuple[SensorLog, VisionPoses]:
    """A vehicle at rest at (0, 0, 3) m, level: IMU/mag/GPS per the sensor model, vision poses."""
    s, dt = cfg.sensors, cfg.sim.dt_s
    t = np.arange(n, dtype=np.int64) * cfg.sim.dt_ns

    def sense(true, noise):
        b0 = rng.uniform(-1, 1, 3) * noise.initial_bias_max_frac * noise.noise_std
        walk = np.cumsum(rng.standard_normal((n, 3)) * noise.bias_drift * np.sqrt(dt), axis=0)
        return true + b0 + walk - walk[0] + rng.standard_normal((n, 3)) * noise.noise_std

    g = cfg.vehicle.gravity_m_s2
    accel = sense(np.tile([0.0, 0.0, g], (n, 1)), s.accel)
    gyro = sense(np.zeros((n, 3)), s.gyro)
    mag = sense(np.tile(s.mag_field_W_mG, (n, 1)), s.mag)
    every = int(round(1 / (s.gps.rate_hz * dt)))
    tg = t[::every]
    gp = np.array([0, 0, 3.0]) + gps_position_errors(s.gps, len(tg), every * dt, rng)
    gp = gp + rng.standard_normal((len(tg), 3)) * s.gps.white_position_std_m
    gv = rng.standard_normal((len(tg), 3)) * s.gps.velocity_std_m_s
    log = SensorLog(t, gyro, accel, mag, tg, gp, gv)
    e = cfg.estimators.ekf
    tf = t[:: cfg.sim.camera_every_n_steps]
    m = len(tf)
    p = np.array([0, 0, 3.0]) + rng.standard_normal((m, 3)) * e.vision_position_std_m
    q = quat_from_rotvec(rng.standard_normal((m, 3)) * e.vision_attitude_std_rad)
    nan = np.full(m, np.nan)
    vis = VisionPoses(tf, np.ones(m, bool), ("ok",) * m, nan, nan, np.full(m, 35), nan, p, q)
    return log, vis


def test_ekf_nees_is_consistent_monte_carlo(cfg):
    """Average NEES over M independent runs lies in the χ²(M·d)/M 95 % interval (Bar-Shalom)."""
    runs, n, dof = 10, 250, 6
    model = ekf_model(cfg, True)
    values = np.empty((runs, n))
    for r in range(runs):
        log, vis = stationary_log(cfg, n, np.random.default_rng(100 + r))
        res = run_ekf(model, log, vis, np.array([0, 0, 3.0]), np.zeros(3), np.array([1.0, 0, 0, 0]))
        e_p = np.array([0, 0, 3.0]) - res.estimate.p_W
        e_th = np.array([attitude_residual(q, [1.0, 0, 0, 0]) for q in res.estimate.q_WB])
        idx = [0, 1, 2, 6, 7, 8]
        values[r] = nees(np.hstack([e_p, e_th]), res.P[:, idx][:, :, idx])
    avg = values[:, 50:].mean(axis=0)  # after the first 0.5 s
    lo, hi = chi2_interval(dof, runs, 0.95)
    inside = np.mean((avg >= lo) & (avg <= hi))
    assert inside > 0.85, (inside, avg.mean())
    assert 0.8 * dof < avg.mean() < 1.2 * dof


def test_ekf_gates_a_vision_outlier(paper_cfg):
    log, vis = stationary_log(paper_cfg, 200, np.random.default_rng(7))
    p = vis.p_WB.copy()
    p[10] += [0.5, 0.0, 0.0]  # a 0.5 m outlier at 1 s
    vis = dataclasses.replace(vis, p_WB=p)
    res = run_ekf(
        ekf_model(paper_cfg, True),
        log,
        vis,
        np.array([0, 0, 3.0]),
        np.zeros(3),
        np.array([1.0, 0, 0, 0]),
    )
    assert res.n_vision_rejected == 1
    assert np.abs(res.estimate.p_W[:, 0]).max() < 0.02


def test_gps_ekf_ignores_vision(cfg):
    log, vis = stationary_log(cfg, 100, np.random.default_rng(8))
    res = run_ekf(
        ekf_model(cfg, False),
        log,
        vis,
        np.array([0, 0, 3.0]),
        np.zeros(3),
        np.array([1.0, 0, 0, 0]),
    )
    assert res.n_vision_used == 0 and res.n_gps_used == 9


def test_synthetic_vision_noise_and_visibility(cfg, hover_run):
    _, gt, _, frame_t = hover_run
    c = with_vision_noise(cfg, 0.002, 0.001)
    vis = synthesize_vision_poses(c, gt, frame_t, np.random.default_rng(0))
    assert vis.found.all()  # hover at 3 m: the board is in view
    idx = frame_steps(gt.timestamps_ns, frame_t)
    err = vis.p_WB - gt.p_W[idx]
    assert 0.001 < np.std(err) < 0.003
    # Far above the board, it is out of view.
    far = dataclasses.replace(gt, p_W=gt.p_W + [20.0, 0, 0])
    assert not synthesize_vision_poses(c, far, frame_t, np.random.default_rng(0)).found.any()
    R = quat_to_rotmat(vis.q_WB[0])
    assert np.allclose(R @ R.T, np.eye(3))


def test_ekf_sensor_initialisation(cfg):
    """``initialisation: sensors``: p0, q0 from the vision pose at t = 0, else GPS and TRIAD."""
    log, vis = stationary_log(cfg, 50, np.random.default_rng(9))
    model = dataclasses.replace(ekf_model(cfg, True), initialisation="sensors")
    far = np.array([100.0, 100.0, 100.0])  # "truth" that must not be used
    res = run_ekf(model, log, vis, far, far, np.array([0.0, 1.0, 0, 0]))
    assert np.array_equal(res.estimate.p_W[0], vis.p_WB[0])
    assert np.allclose(res.estimate.q_WB[0], vis.q_WB[0], atol=1e-15)
    no_vis = dataclasses.replace(vis, found=np.zeros_like(vis.found))
    res = run_ekf(model, log, no_vis, far, far, np.array([0.0, 1.0, 0, 0]))
    assert np.array_equal(res.estimate.p_W[0], log.gps_p_W[0])
    assert np.linalg.norm(attitude_residual(res.estimate.q_WB[0], [1.0, 0, 0, 0])) < 0.1
    assert res.P[0, 0, 0] == pytest.approx(model.gps_fix_std_m**2)  # the receiver's bias + white


def test_pnp_covariance_matches_monte_carlo_pnp(cfg):
    """σ_px² (JᵀJ)⁻¹ predicts the scatter of cv2.solvePnP body poses under pixel noise."""
    import cv2

    from pipeline.board import board_corners_W
    from pipeline.camera import T_B_C, intrinsics, project
    from pipeline.estimators.vision_input import pnp_pose_covariance
    from pipeline.geometry import rotmat_to_quat, transform, transform_inv

    K = intrinsics(cfg.camera, 640, 360).K
    T_BC = T_B_C(cfg.camera)
    corners = board_corners_W(cfg.board)
    p, q = np.array([0.05, -0.03, 3.0]), quat_from_rotvec([0.02, -0.01, 0.3])
    T_WC = transform(quat_to_rotmat(q), p) @ T_BC
    uv = project(K, T_WC, corners)
    sigma = 0.1
    cov = pnp_pose_covariance(K, T_BC, corners, p, q, sigma)
    rng = np.random.default_rng(0)
    T_CW = transform_inv(T_WC)
    rvec0, _ = cv2.Rodrigues(T_CW[:3, :3])
    errs = []
    for _ in range(400):
        noisy = uv + rng.normal(0, sigma, uv.shape)
        ok, rvec, tvec = cv2.solvePnP(
            corners, noisy, K, None, rvec0.copy(), T_CW[:3, 3:].copy(), True,
            cv2.SOLVEPNP_ITERATIVE,
        )  # fmt: skip
        assert ok
        T = np.eye(4)
        T[:3, :3] = cv2.Rodrigues(rvec)[0]
        T[:3, 3] = tvec.ravel()
        T_WB = transform_inv(T) @ transform_inv(T_BC)
        q_est = rotmat_to_quat(T_WB[:3, :3])
        errs.append(np.concatenate([T_WB[:3, 3] - p, attitude_residual(q, q_est)]))
    sample = np.cov(np.array(errs).T)
    assert np.allclose(np.sqrt(np.diag(sample)), np.sqrt(np.diag(cov)), rtol=0.15)
    corr = cov[0, 4] / np.sqrt(cov[0, 0] * cov[4, 4])  # PnP's x / pitch coupling
    assert abs(corr) > 0.9
    assert sample[0, 4] / np.sqrt(sample[0, 0] * sample[4, 4]) == pytest.approx(corr, abs=0.03)


def test_vision_pose_nees_checks_the_covariance_the_ekf_is_given(cfg, hover_run):
    """Poses drawn from the PnP covariance the ekf takes score a NEES of 6 for 6 dof (the
    error in the ekf's body-frame convention: yawed 1 rad, a world-frame attitude error would
    misread the x / pitch coupling); the same poses under twice the pixel σ score 6 / 4."""
    from pipeline.estimators.runner import vision_accuracy, vision_covariances

    _, gt, _, frame_t = hover_run
    gt = dataclasses.replace(
        gt, q_WB=np.tile(quat_from_rotvec([0.05, -0.03, 1.0]), (len(gt.p_W), 1))
    )
    k = np.searchsorted(gt.timestamps_ns, frame_t)
    F = len(frame_t)
    truth = VisionPoses(frame_t, np.ones(F, bool), ("ok",) * F, np.full(F, np.nan),
                        np.full(F, np.nan), np.full(F, 35), np.full(F, 0.05), gt.p_W[k],
                        gt.q_WB[k])  # fmt: skip
    size = (640, 360)
    P = vision_covariances(cfg, truth, size)
    rng = np.random.default_rng(3)
    d = np.array([rng.multivariate_normal(np.zeros(6), P[j]) for j in range(F)])
    q = np.array([quat_mul(qt, quat_from_rotvec(dth)) for qt, dth in zip(gt.q_WB[k], d[:, 3:])])
    poses = dataclasses.replace(truth, p_WB=gt.p_W[k] + d[:, :3], q_WB=q)
    cov = vision_covariances(cfg, poses, size)
    nees_pose = vision_accuracy(poses, gt, cov)["nees_pose"]  # type: ignore[index]
    assert nees_pose["dof"] == 6 and abs(nees_pose["mean"] - 6.0) < 4 * np.sqrt(12 / F)
    wide = vision_covariances(cfg, dataclasses.replace(poses, reproj_rms_px=np.full(F, 0.1)), size)
    assert vision_accuracy(poses, gt, wide)["nees_pose"]["mean"] == pytest.approx(  # type: ignore[index]
        nees_pose["mean"] / 4, rel=1e-3
    )
    assert "nees_pose" not in vision_accuracy(poses, gt)  # type: ignore[operator]


@pytest.mark.parametrize("lag", [3, 13])  # 30 ms, and longer than the 100 ms frame interval
def test_delayed_vision_gives_the_undelayed_estimate_once_the_buffer_catches_up(
    cfg, hover_run, lag
):
    _, gt, log, frame_t = hover_run
    vis = synthesize_vision_poses(cfg, gt, frame_t, np.random.default_rng(5))
    found = vis.found.copy()
    found[25:] = False  # the board leaves the view at 2.5 s: every pose has arrived after that
    vis = dataclasses.replace(vis, found=found)
    model = dataclasses.replace(ekf_model(cfg, True), vision_latency_steps=0)
    x0 = (gt.p_W[0], gt.v_W[0], gt.q_WB[0])
    now = run_ekf(model, log, vis, *x0)
    late = run_ekf(dataclasses.replace(model, vision_latency_steps=lag), log, vis, *x0)
    stamps = frame_steps(log.timestamps_ns, vis.timestamps_ns)[vis.found]
    stamps = stamps[stamps > 0]
    n = len(log.timestamps_ns)
    same = np.zeros(n, dtype=bool)  # steps where every pose stamped so far has arrived
    for k in range(n):
        same[k] = not np.any((stamps <= k) & (stamps + lag > k))
    assert same.sum() > 50 and (~same).sum() > 50
    assert np.array_equal(late.estimate.p_W[same], now.estimate.p_W[same])
    assert np.array_equal(late.estimate.q_WB[same], now.estimate.q_WB[same])
    assert np.array_equal(late.P[same], now.P[same])
    # while a pose is on its way the filter does not know it yet
    assert np.all(np.any(late.estimate.p_W[~same] != now.estimate.p_W[~same], axis=1))
    assert late.n_vision_used == now.n_vision_used > 20 and late.n_gps_used == now.n_gps_used


@pytest.mark.slow
def test_ekf_covariance_grows_through_a_vision_gap_and_nees_holds_when_it_returns(cfg):
    """Vision lost from 2 s to 5 s (GPS and the MEMS go on): the position covariance grows
    through the gap, falls back when vision returns, and the pose NEES averaged over runs
    stays consistent after the return (the χ² 95 % interval of the Monte Carlo mean)."""
    runs, n, dof = 10, 700, 6
    model = ekf_model(cfg, True)
    after, sd = np.empty((runs, 150)), np.empty((runs, n))
    idx = [0, 1, 2, 6, 7, 8]
    for r in range(runs):
        log, vis = stationary_log(cfg, n, np.random.default_rng(300 + r))
        gap = (vis.timestamps_ns >= 2_000_000_000) & (vis.timestamps_ns < 5_000_000_000)
        found = vis.found & ~gap
        vis = dataclasses.replace(vis, found=found, p_WB=np.where(found[:, None], vis.p_WB, np.nan),
                                  q_WB=np.where(found[:, None], vis.q_WB, np.nan))  # fmt: skip
        res = run_ekf(model, log, vis, np.array([0, 0, 3.0]), np.zeros(3), np.array([1.0, 0, 0, 0]))
        sd[r] = np.sqrt(res.P[:, 0, 0] + res.P[:, 1, 1] + res.P[:, 2, 2])
        e_p = np.array([0, 0, 3.0]) - res.estimate.p_W
        e_th = np.array([attitude_residual(q, [1.0, 0, 0, 0]) for q in res.estimate.q_WB])
        after[r] = nees(np.hstack([e_p, e_th]), res.P[:, idx][:, :, idx])[550:700]
    s = sd.mean(axis=0)
    early, late = s[205:255].mean(), s[445:495].mean()  # (GPS updates make a 10 Hz sawtooth)
    assert s[195] < early < late  # it grows while vision is missing
    assert late > 3.0 * s[195]  # and by a lot (GPS alone: metres, vision: millimetres)
    assert s[560] < 1.5 * s[195]  # vision back: down to where it was
    lo, hi = chi2_interval(dof, runs, 0.95)
    avg = after.mean(axis=0)
    assert np.mean((avg >= lo) & (avg <= hi)) > 0.85, avg.mean()


def test_pixel_std_from_the_reprojection_rms_is_unbiased(cfg):
    """Monte Carlo: corners with per-coordinate noise σ = 0.2 px through the detector's PnP; the
    σ recovered from each fit's RMS averages to 0.2 px (the former √(2N / (2N-6)) gave 0.283)."""
    from pipeline.board import board_corners_W
    from pipeline.camera import T_B_C, intrinsics, project
    from pipeline.estimators.vision_input import pixel_std_from_rms
    from pipeline.geometry import transform
    from pipeline.vision.pnp import solve_board_pose

    K = intrinsics(cfg.camera, 640, 360).K
    T_BC = T_B_C(cfg.camera)
    corners = board_corners_W(cfg.board)
    p, q = np.array([0.05, -0.03, 3.0]), quat_from_rotvec([0.02, -0.01, 0.3])
    uv = project(K, transform(quat_to_rotmat(q), p) @ T_BC, corners)
    rng = np.random.default_rng(1)
    sigma = 0.2
    est = []
    for _ in range(300):
        pose = solve_board_pose(uv + rng.normal(0, sigma, uv.shape), corners, K, T_BC)
        est.append(pixel_std_from_rms(pose.reproj_rms_px, len(corners)) ** 2)
    # the mean of σ̂² is unbiased; its standard error with 2N - 6 = 64 dof is σ² √(2/64) / √300
    assert np.sqrt(np.mean(est)) == pytest.approx(sigma, rel=0.02)
    assert np.sqrt(np.mean(est) * 2) > sigma * 1.3  # the old factor is far outside
