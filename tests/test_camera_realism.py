"""Camera realism: mounting error (frames from the mounted camera, estimators on the nominal one)
and the camera-IMU time offset."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.camera import T_B_C, T_B_C_mounted, camera_pose
from pipeline.estimators.common import GroundTruth
from pipeline.estimators.vision_input import synthesize_vision_poses
from pipeline.files.calibration_file import calibration_key
from pipeline.files.renderplan import camera_sensor_yaml, plan_render
from pipeline.files.rundir import read_groundtruth
from pipeline.geometry import (
    interpolate_pose,
    quat_conj,
    quat_from_rotvec,
    quat_mul,
    quat_to_rotvec,
)
from pipeline.imaging import develop, digitise, jpeg_roundtrip, srgb_encode
from pipeline.stages.simulate import simulate
from tests.conftest import fly


def mounted(cfg, deg=(0.2, 0.0, 0.0), m=(0.0, 0.0, 0.0)):
    cam = dataclasses.replace(cfg.camera, mount_error_euler321_deg=deg, mount_error_m=m)
    return dataclasses.replace(cfg, camera=cam)


def test_no_mount_error_is_the_nominal_transform(paper_cfg):
    assert np.array_equal(T_B_C_mounted(paper_cfg.camera), T_B_C(paper_cfg.camera))
    c = mounted(paper_cfg, (0.0, 0.2, 0.0), (0.001, 0.0, 0.0))
    T = np.linalg.inv(T_B_C(c.camera)) @ T_B_C_mounted(c.camera)  # the error, in C
    assert np.degrees(np.linalg.norm(quat_to_rotvec_of(T[:3, :3]))) == pytest.approx(0.2)
    assert np.allclose(T[:3, 3], [0.001, 0.0, 0.0])
    # the calibration does not depend on how the camera is mounted
    assert calibration_key(c, "fast", False) == calibration_key(paper_cfg, "fast", False)


def quat_to_rotvec_of(R):
    from pipeline.geometry import rotmat_to_quat

    return quat_to_rotvec(rotmat_to_quat(R))


def test_frames_are_planned_from_the_mounted_camera(paper_cfg, tmp_path):
    c = mounted(paper_cfg)
    simulate(c, "hover", tmp_path / "m", 0.2, progress=False)
    plan = plan_render(tmp_path / "m", "test")
    X = fly(dataclasses.replace(c, trajectories={
        "hover": dataclasses.replace(c.trajectories["hover"], duration_s=0.2)}),
        "hover", progress=False).X  # fmt: skip
    T = camera_pose(X[0, 0:3], X[0, 6:10], T_B_C_mounted(c.camera))
    assert np.allclose(plan.frames[0].T_W_C, T)
    assert not np.allclose(
        plan.frames[0].T_W_C, camera_pose(X[0, 0:3], X[0, 6:10], T_B_C(c.camera))
    )


@pytest.mark.slow
def test_synthetic_vision_sees_the_mount_error_as_a_pose_bias(paper_cfg):
    c = mounted(paper_cfg, (0.2, 0.0, 0.0))
    sv = dataclasses.replace(
        c.estimators.synthetic_vision, position_std_m=0.0, attitude_std_rad=0.0
    )
    c = dataclasses.replace(c, estimators=dataclasses.replace(c.estimators, synthetic_vision=sv))
    f = fly(c, "hover", progress=False)
    z = np.zeros((f.n_steps, 3))
    gt = GroundTruth(f.t_ns, f.X[:, 0:3], f.X[:, 6:10], f.X[:, 3:6], z, z)
    v = synthesize_vision_poses(c, gt, f.camera_t_ns, np.random.default_rng(0))
    k = np.searchsorted(gt.timestamps_ns, v.timestamps_ns[v.found])
    dth = quat_to_rotvec(quat_mul(quat_conj(gt.q_WB[k]), v.q_WB[v.found]))
    # the body attitude is off by the mount rotation (0.2° = 3.49 mrad); the lever arm of the
    # 5 cm camera offset moves the position by 5 cm x 3.49 mrad = 0.17 mm
    assert np.allclose(np.linalg.norm(dth, axis=1), np.radians(0.2), rtol=1e-6)
    dp = np.linalg.norm(v.p_WB[v.found] - gt.p_W[k], axis=1)
    assert np.allclose(dp, 0.05 * np.radians(0.2), rtol=1e-3)


def test_interpolated_pose_is_exact_for_constant_acceleration_and_rate():
    t = np.arange(5, dtype=np.int64) * 10_000_000
    ts = t * 1e-9
    a, v0, w = np.array([0.3, -0.2, 0.1]), np.array([1.0, 0.5, -0.2]), np.array([0.4, -0.1, 0.7])
    p = v0 * ts[:, None] + 0.5 * a * ts[:, None] ** 2
    v = v0 + a * ts[:, None]
    q = quat_from_rotvec(w * ts[:, None])
    for tq in (12_345_678, 25_000_000, 39_999_999):
        pi, qi = interpolate_pose(t, p, v, q, tq)
        s = tq * 1e-9
        assert np.allclose(pi, v0 * s + 0.5 * a * s**2, atol=1e-12)
        assert np.allclose(qi, quat_from_rotvec(w * s), atol=1e-12)
    pi, qi = interpolate_pose(t, p, v, q, 20_000_000)
    assert np.array_equal(pi, p[2]) and np.array_equal(qi, q[2])


def test_time_offset_renders_each_frame_at_t_plus_delta(cfg, tmp_path):
    def planned(offset_ms):
        c = dataclasses.replace(
            cfg, camera=dataclasses.replace(cfg.camera, time_offset_ms=offset_ms)
        )
        run = tmp_path / f"o{offset_ms}"
        simulate(c, "random", run, 0.5, progress=False)
        return plan_render(run, "test"), camera_sensor_yaml(c, plan_render(run, "test").intrinsics)

    (base, _), (whole, _), (half, yaml5) = planned(0.0), planned(10.0), planned(5.0)
    # 10 ms = one step: exactly the next step's camera pose (the truth at t + δ)
    gt = read_groundtruth(base.paths)
    for f1 in whole.frames[:-1]:
        k = int(np.searchsorted(gt.timestamps_ns, f1.timestamp_ns)) + 1
        T = camera_pose(gt.p_W[k], gt.q_WB[k], T_B_C_mounted(cfg.camera))
        assert np.allclose(f1.T_W_C, T, atol=1e-12)
    moved = [
        np.linalg.norm(h.T_W_C[:3, 3] - b.T_W_C[:3, 3]) for b, h in zip(base.frames, half.frames)
    ]
    assert min(moved[:-1]) > 1e-4  # the random start moves metres per second
    assert moved[-1] == 0.0  # past the last ground-truth sample: the last pose
    assert yaml5["timeshift_cam_imu"] == pytest.approx(0.005)


#: the sensor without its look (vignetting, colour filter, fixed pattern): the EMVA model alone
PLAIN_SENSOR = dict(
    color_filter="rgb",
    white_balance="none",
    vignetting_cos4=False,
    vignetting_mechanical_depth=0.0,
    prnu_pct=0.0,
    dsnu_e=0.0,
    dark_current_e_s=0.0,
    hot_pixel_fraction=0.0,
    olpf_px=0.0,
)
K_TEST = np.array([[250.0, 0.0, 99.5], [0.0, 250.0, 99.5], [0.0, 0.0, 1.0]])  # 200 x 200


def imaging_cfg(cfg, **kw):
    return dataclasses.replace(cfg.imaging, enabled=True, **{**PLAIN_SENSOR, **kw})


def raw(im, L, rng, exposure_s=0.002):
    return digitise(im, L, rng, exposure_s=exposure_s, K=K_TEST)[0]


def image(im, L, rng, exposure_s=0.002):
    return develop(im, L, rng, exposure_s=exposure_s, K=K_TEST)[0]


def test_photon_transfer_curve_recovers_gain_and_read_noise(cfg):
    # EMVA 1288 photon transfer: flat patches from dark to 90 % of full scale; the temporal
    # variance of the DN against their mean is a line of slope K and intercept K² σ_r² (+1/12).
    im = imaging_cfg(cfg, exposure="fixed", reference_radiance=1.0, target_fraction=1.0,
                     iso=400.0, read_noise_e=6.0)  # fmt: skip
    rng = np.random.default_rng(3)
    levels = np.linspace(0.02, 0.9, 12)
    mean, var = [], []
    for L in levels:
        a = raw(im, np.full((200, 200, 3), L), rng)
        b = raw(im, np.full((200, 200, 3), L), rng)
        mean.append(np.mean(a) - im.dark_offset_dn)
        var.append(np.var(a - b) / 2)  # two frames remove any fixed pattern
    slope, intercept = np.polyfit(mean, var, 1)
    K = 400 / 100 * (2**im.adc_bits - 1) / im.full_well_e
    assert slope == pytest.approx(K, rel=0.02)
    read = np.sqrt(max(intercept - 1 / 12, 0.0)) / slope
    assert read == pytest.approx(6.0, rel=0.1)


def test_noiseless_sensor_reproduces_the_srgb_encoding(cfg):
    im = imaging_cfg(cfg, shot_noise=False, read_noise_e=0.0, exposure="fixed",
                     reference_radiance=1.0, target_fraction=1.0, adc_bits=16)  # fmt: skip
    L = np.random.default_rng(0).uniform(0.0, 1.0, (50, 50, 3))
    out = image(im, L, np.random.default_rng(1))
    ref = np.round(srgb_encode(L) * 255)
    assert out.dtype == np.uint8 and np.abs(out.astype(int) - ref).max() <= 1
    # auto exposure meters the frame: a frame twice as bright gives the same image
    auto = imaging_cfg(cfg, shot_noise=False, read_noise_e=0.0)
    a = image(auto, L * 0.5, np.random.default_rng(1))
    b = image(auto, L, np.random.default_rng(1))
    assert np.abs(a.astype(int) - b.astype(int)).max() <= 1
    smooth = np.repeat(np.linspace(0.0, 255.0, 64)[None, :, None], 64, axis=0).repeat(3, axis=2)
    smooth = smooth.astype(np.uint8)
    j = jpeg_roundtrip(smooth, 75)
    assert j.shape == smooth.shape and 0 < np.abs(j.astype(int) - smooth).mean() < 2


def distorted(cfg, dist=(-0.08, 0.02, 0.0006, -0.0004, 0.0)):
    cam = dataclasses.replace(cfg.camera, distortion_k1_k2_p1_p2_k3=dist)
    return dataclasses.replace(
        cfg, camera=cam, imaging=dataclasses.replace(cfg.imaging, enabled=True)
    )


def test_distorted_image_puts_the_corners_where_opencv_projects_them(cfg):
    import cv2

    from pipeline.board import board_corners_W
    from pipeline.camera import intrinsics
    from pipeline.imaging import distort_image
    from pipeline.vision import synthetic as syn
    from tests.renderutil import looking_at_board

    c = distorted(cfg)
    W, H = 640, 360
    K = intrinsics(c.camera, W, H).K
    p, q = looking_at_board(c, (5.0, -4.0, 10.0), 2.0)
    T_W_C = camera_pose(p, q, T_B_C(c.camera))
    img = distort_image(syn.draw_frame(K, T_W_C, c.board, W, H, np.random.default_rng(0)), K,
                        np.array(c.camera.distortion_k1_k2_p1_p2_k3))  # fmt: skip
    ok, found = cv2.findChessboardCorners(img, c.board.inner_corners)
    assert ok
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-4)
    found = cv2.cornerSubPix(img, found, (5, 5), (-1, -1), crit)
    T_C_W = np.linalg.inv(T_W_C)
    rvec, _ = cv2.Rodrigues(T_C_W[:3, :3])
    uv, _ = cv2.projectPoints(board_corners_W(c.board), rvec, T_C_W[:3, 3], K,
                              np.array(c.camera.distortion_k1_k2_p1_p2_k3))  # fmt: skip
    gap = np.linalg.norm(found.reshape(-1, 1, 2) - uv.reshape(1, -1, 2), axis=2)
    d = gap.min(axis=1)  # each detected corner against its projection (any corner order)
    assert np.sqrt(np.mean(d**2)) < 0.1, d.max()


TRUE_LENS = (-0.08, 0.02, 0.0006, -0.0004, 0.0)


def assert_calibrates_back(data, width_px, height_px, rms_px):
    """The free-distortion fit finds TRUE_LENS; the zero-distortion fit cannot fit the views."""
    import cv2

    free = np.array(data["free_distortion"]["dist"])
    K = np.array(data["free_distortion"]["K"])
    assert abs(free[0] - TRUE_LENS[0]) < 0.004, free
    assert np.all(np.abs(free[2:4] - TRUE_LENS[2:4]) < 2e-4), free
    # k2 is weakly determined by views 1-1.8 m away; the distortion itself agrees where the
    # views put corners (the central 60 % of the frame) to a fraction of a pixel
    u, v = np.meshgrid(np.linspace(-0.3, 0.3, 9) * width_px, np.linspace(-0.3, 0.3, 9) * height_px)
    xy = np.stack([u.ravel() / K[0, 0], v.ravel() / K[1, 1], np.ones(u.size)], axis=1)

    def image(d):
        uv, _ = cv2.projectPoints(xy, np.zeros(3), np.zeros(3), K, np.array(d))
        return uv.reshape(-1, 2)

    assert np.abs(image(free) - image(TRUE_LENS)).max() < 0.2
    free_rms, zero_rms = data["free_distortion"]["rms_px"], data["fit"]["rms_px"]
    assert free_rms < rms_px and zero_rms > 1.5 * free_rms, (free_rms, zero_rms)


@pytest.mark.slow
def test_a_distorted_camera_calibrates_back_to_its_coefficients(cfg, tmp_path):
    from pipeline.stages.calibrate import calibrate

    _, data = calibrate(distorted(cfg, TRUE_LENS), "fast", cache_dir=tmp_path, synthetic=True)
    assert_calibrates_back(data, 640, 360, 0.1)
