"""The detect and calibrate stages: poses.csv on a synthetic run, bad input, calibration."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from pipeline import cli
from pipeline.camera import T_B_C, camera_pose, intrinsics
from pipeline.config import Config
from pipeline.errors import InputError
from pipeline.files.calibration_file import read_calibration
from pipeline.files.renderplan import plan_render
from pipeline.files.rundir import RunPaths, read_cam_index, read_groundtruth
from pipeline.files.visionfiles import (
    POSES_HEADER,
    PoseRow,
    poses_path,
    read_intrinsics_cov,
    read_poses,
    write_poses,
)
from pipeline.geometry import quat_angle_rad
from pipeline.stages.calibrate import calibrate, calibration_key, write_calibration_run
from pipeline.stages.detect import detect_run
from pipeline.vision import synthetic as syn

W, H = 640, 360


def _draw_run(cfg: Config, run: Path, hover: Path) -> RunPaths:
    """A 1 s hover of ``cfg`` (``hover``, copied), its frames drawn synthetically at W x H."""
    shutil.copytree(hover, run)
    paths = RunPaths(run)
    gt = read_groundtruth(paths)
    cam_t, _ = read_cam_index(paths.cam)
    K = intrinsics(cfg.camera, W, H).K
    rng = np.random.default_rng(0)
    paths.cam_frames.mkdir(parents=True)
    for t in cam_t:
        k = int(np.searchsorted(gt.timestamps_ns, t))
        T_W_C = camera_pose(gt.p_W[k], gt.q_WB[k], T_B_C(cfg.camera))
        cv2.imwrite(str(paths.frame(int(t))), syn.draw_frame(K, T_W_C, cfg.board, W, H, rng))
    return paths


@pytest.fixture
def run(paper_cfg: Config, tmp_path: Path, hover_run) -> RunPaths:
    return _draw_run(paper_cfg, tmp_path / "run", hover_run(1.0, "paper"))


def test_detect_then_evaluate_equals_evaluate_frames(run: RunPaths, tmp_path: Path, capsys) -> None:
    """One rule for a run's config: detect + evaluate --vision auto ≡ evaluate --vision frames."""
    other = tmp_path / "copy"
    shutil.copytree(run.root, other)
    cache = ["--calib-cache", str(tmp_path / "no-cache")]
    overlay = tmp_path / "vision.yaml"
    overlay.write_text("vision: {prior_max_age_s: 0.0, pnp_method: iterative}\n")
    for extra in ([], ["--config", str(overlay)]):
        assert cli.main(["detect", "--run", str(run.root), "--no-progress", *cache, *extra]) == 0
        args = ["--no-plots", *cache, *extra]
        assert cli.main(["evaluate", "--run", str(run.root), "--vision", "auto", *args]) == 0
        assert "vision poses from poses.csv" in capsys.readouterr().out
        assert cli.main(["evaluate", "--run", str(other), "--vision", "frames", *args]) == 0
        for name in ("poses.csv", "corners.csv"):
            a = (run.root / "vision" / name).read_bytes()
            assert a == (other / "vision" / name).read_bytes(), name
        a_doc = json.loads((run.root / "metrics.json").read_text())["methods"]["ekf"]
        b_doc = json.loads((other / "metrics.json").read_text())["methods"]["ekf"]
        assert a_doc["position_paper"] == b_doc["position_paper"]
        if not extra:
            default_poses = (run.root / "vision" / "poses.csv").read_bytes()
    # the overlay reached detection (other PnP method: other bytes)
    assert (run.root / "vision" / "poses.csv").read_bytes() != default_poses


def test_poses_match_ground_truth(run: RunPaths) -> None:
    res = detect_run(run.root, progress=False)
    poses = read_poses(run)
    gt = read_groundtruth(run)
    cam_t, _ = read_cam_index(run.cam)
    assert res.n_frames == len(cam_t) == len(poses.timestamps_ns) and res.n_found == len(cam_t)
    assert np.array_equal(poses.timestamps_ns, cam_t)
    k = np.searchsorted(gt.timestamps_ns, poses.timestamps_ns)
    # 640 x 360 at 3 m: a square is 27 px; errors of a few cm and mrad are expected.
    assert np.abs(poses.p_WB - gt.p_W[k]).max() < 0.03
    assert np.max(quat_angle_rad(poses.q_WB, gt.q_WB[k])) < 0.01
    assert all(r == "ok" for r in poses.reason) and np.all(poses.n_corners == 35)
    assert np.all(poses.reproj_rms_px < 0.3) and np.all(np.isfinite(poses.detect_ms))
    header = poses_path(run).read_text().splitlines()[0]
    assert header == ",".join(POSES_HEADER)
    assert (run.root / "vision" / "corners.csv").is_file()


def test_missing_and_corrupt_frames_are_recorded(run: RunPaths) -> None:
    cam_t, names = read_cam_index(run.cam)
    (run.cam_frames / names[1]).unlink()
    (run.cam_frames / names[2]).write_bytes(b"not a png")
    cv2.imwrite(str(run.cam_frames / names[3]), np.zeros((10, 10), np.uint8))  # wrong size
    detect_run(run.root, progress=False)
    poses = read_poses(run)
    assert poses.reason[1:4] == ("missing_frame", "corrupt_frame", "corrupt_frame")
    assert not poses.found[1:4].any() and np.isnan(poses.p_WB[1:4]).all()
    assert poses.found[0] and poses.found[4:].all()


def test_run_without_frames_is_skipped_clearly(hover_run, tmp_path: Path, capsys) -> None:
    shutil.copytree(hover_run(0.5), tmp_path / "bare")
    assert cli.main(["detect", "--run", str(tmp_path / "bare"), "--no-progress"]) == 0
    assert "no rendered frames: vision skipped" in capsys.readouterr().out
    poses = read_poses(RunPaths(tmp_path / "bare"))
    assert set(poses.reason) == {"missing_frame"} and poses.n_found == 0


def test_run_without_cam_index_is_a_one_line_error(tmp_path: Path, capsys, hover_run) -> None:
    (tmp_path / "empty").mkdir()
    assert cli.main(["detect", "--run", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "no config.yaml" in err and "\n" not in err
    assert not (tmp_path / "empty" / "vision").exists()
    shutil.copytree(hover_run(0.5), tmp_path / "run")
    (tmp_path / "run" / "mav0" / "cam0" / "data.csv").unlink()
    assert cli.main(["detect", "--run", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "cam0/data.csv" in err and "\n" not in err
    assert not (tmp_path / "run" / "vision").exists()


def test_poses_round_trip_and_strict_reading(tmp_path: Path) -> None:
    rows = [
        PoseRow(0, True, "ok", 3.5, 0.2, 35, 0.05, (0.1, -0.2, 3.0), (1.0, 0.0, 0.0, 0.0)),
        PoseRow(100_000_000, False, "no_board", 2.0),
    ]
    path = tmp_path / "vision" / "poses.csv"
    write_poses(path, rows)
    p = read_poses(path)
    assert p.found.tolist() == [True, False] and p.reason == ("ok", "no_board")
    assert p.p_WB[0].tolist() == [0.1, -0.2, 3.0] and np.isnan(p.p_WB[1]).all()
    assert p.n_found == 1 and p.t_s[1] == pytest.approx(0.1)
    text = path.read_text()
    path.write_text(text.replace(",ok,", ",found_it,"))
    with pytest.raises(InputError, match="unknown reason"):
        read_poses(path)
    path.write_text(text.replace("0.1,-0.2,3.0", "nan,-0.2,3.0"))
    with pytest.raises(InputError, match="non-finite pose"):
        read_poses(path)
    with pytest.raises(InputError, match="timestamps not sorted"):
        write_poses(path, rows[::-1])


def test_calibration_recovers_known_K_from_synthetic_views(cfg: Config, tmp_path: Path) -> None:
    """Zero-distortion fit on 20 exact synthetic views at 640 x 360 (fast preset)."""
    c = dataclasses.replace(cfg.vision.calibration, n_images=20)
    small = dataclasses.replace(cfg, vision=dataclasses.replace(cfg.vision, calibration=c))
    out, data = calibrate(small, "fast", cache_dir=tmp_path, synthetic=True)
    e = data["fit"]["errors"]
    assert abs(e["fx_pct"]) < 0.1 and abs(e["fy_pct"]) < 0.1
    assert abs(e["cx_px"]) < 1.0 and abs(e["cy_px"]) < 1.0
    assert data["fit"]["rms_px"] < 0.15 and data["n_used"] == 20
    assert data["fit"]["dist"] == [0.0] * 5
    assert abs(data["free_distortion"]["errors"]["fx_pct"]) < 0.2
    cal = read_calibration(out)
    assert cal.K.shape == (3, 3) and (cal.width_px, cal.height_px) == (640, 360)
    # the fit's σ of fx, fy, cx, cy: positive, and the fit's errors are within a few of them
    std = np.sqrt(np.diag(cal.K_cov_px2))  # the corners' noise and the target's error
    assert np.all(std[2:] > np.array(data["fit"]["K_std_px"])[2:])  # OpenCV's σ: the noise's
    assert std.shape == (4,) and np.all(std > 0) and np.all(std < 1.0)
    K_true = np.array(data["truth"]["K"])
    err = np.array([cal.K[0, 0] - K_true[0, 0], cal.K[1, 1] - K_true[1, 1],
                    cal.K[0, 2] - K_true[0, 2], cal.K[1, 2] - K_true[1, 2]])  # fmt: skip
    assert np.all(np.abs(err) < 5 * std), (err, std)
    # Cached: a second call reads the file instead of recomputing.
    assert calibrate(small, "fast", cache_dir=tmp_path, synthetic=True)[1] == data


def test_a_cached_fit_is_made_again_for_other_detection(cfg: Config, tmp_path: Path,
                                                        monkeypatch) -> None:  # fmt: skip
    """The views are cached by what their images depend on; the fit also by how their corners
    are found: other vision settings, or another version of the detector's code, fit again
    from the same views (the same key and folder), and the first settings' fit comes back."""
    import shutil

    from pipeline.files import calibration_file

    c = dataclasses.replace(cfg.vision.calibration, n_images=12)
    small = dataclasses.replace(cfg, vision=dataclasses.replace(cfg.vision, calibration=c))
    subpix = dataclasses.replace(small.vision, corner_refiner="subpix")
    other = dataclasses.replace(small, vision=subpix)
    out, first = calibrate(small, "fast", cache_dir=tmp_path, synthetic=True)
    out2, second = calibrate(other, "fast", cache_dir=tmp_path, synthetic=True)
    assert out2 == out and second["key"] == first["key"]
    assert second["fit_inputs"] != first["fit_inputs"] and second["fit"] != first["fit"]
    assert calibrate(small, "fast", cache_dir=tmp_path, synthetic=True)[1] == first
    code = tmp_path / "vision-code"
    shutil.copytree(calibration_file.DETECTOR_DIR, code, ignore=shutil.ignore_patterns("__py*"))
    (code / "edges.py").write_text((code / "edges.py").read_text() + "\n# another version\n")
    monkeypatch.setattr(calibration_file, "DETECTOR_DIR", code)
    third = calibrate(small, "fast", cache_dir=tmp_path, synthetic=True)[1]
    assert third["fit_inputs"] != first["fit_inputs"] and third["fit"] == first["fit"]


def test_detection_takes_a_cached_fit_only_if_made_with_its_inputs(
    cfg: Config, tmp_path: Path
) -> None:
    """The lookup detect and evaluate use: a rendered fit made with the run's detection
    settings and code is taken; one made with another refiner, or with no record of its
    inputs (an older cache), is passed over; settings the fit does not use (the latency,
    PnP's gates) do not matter."""
    from pipeline.files.calibration_file import cached_calibration, fit_inputs_key

    size = (cfg.preset("fast").width_px, cfg.preset("fast").height_px)
    f = tmp_path / calibration_key(cfg, "fast", False) / "calibration.yaml"
    f.parent.mkdir()
    f.write_text(yaml.safe_dump({"fit_inputs": fit_inputs_key(cfg)}))
    assert cached_calibration(cfg, size, tmp_path) == f
    later = dataclasses.replace(cfg.vision, latency_ms=30.0, outlier_min_px=0.5)
    assert cached_calibration(dataclasses.replace(cfg, vision=later), size, tmp_path) == f
    subpix = dataclasses.replace(cfg.vision, corner_refiner="subpix")
    assert cached_calibration(dataclasses.replace(cfg, vision=subpix), size, tmp_path) is None
    f.write_text(yaml.safe_dump({"fit": {}}))
    assert cached_calibration(cfg, size, tmp_path) is None


def test_the_fits_covariance_is_its_errors_over_draws(cfg: Config) -> None:
    """The fit's covariance of f_x, f_y, c_x, c_y (``intrinsics_covariance``): its diagonal is
    OpenCV's σ², and over 40 draws of the corners' noise (12 views, 0.1 px) the fits scatter as
    it says, f_x and f_y together included: the spread of f_x − f_y, which the diagonal alone
    puts 50 × too wide (a correlation of 0.99), is within its χ² bounds."""
    from pipeline.board import board_corners_W
    from pipeline.camera import intrinsics, project
    from pipeline.vision.calibration import ZERO_DISTORTION_FLAGS, calibration_views, fit_intrinsics

    W, H = 640, 360
    K = intrinsics(cfg.camera, W, H).K
    views, corners = calibration_views(cfg, W, H)[:12], board_corners_W(cfg.board)
    clean = [project(K, T, corners) for T in views]
    rng = np.random.default_rng(7)
    fits = [fit_intrinsics([c + rng.normal(0.0, 0.1, c.shape) for c in clean], corners, (W, H),
                           ZERO_DISTORTION_FLAGS) for _ in range(40)]  # fmt: skip
    k = np.array([[f.K[0, 0], f.K[1, 1], f.K[0, 2], f.K[1, 2]] for f in fits])
    cov = np.mean([f.K_cov_px2 for f in fits], axis=0)
    np.testing.assert_allclose(np.sqrt(np.diag(fits[0].K_cov_px2)), fits[0].K_std_px, rtol=1e-4)
    rho = cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1])
    assert rho > 0.95 and abs(np.corrcoef(k[:, 0], k[:, 1])[0, 1] - rho) < 0.03
    a = np.array([1.0, -1.0, 0.0, 0.0])  # f_x - f_y
    ratio = np.var(k @ a, ddof=1) / (a @ cov @ a)
    assert 0.45 < ratio < 1.75, ratio  # χ²₃₉ / 39 within 0.2 % of each tail
    for i in range(4):
        assert 0.45 < np.var(k[:, i], ddof=1) / cov[i, i] < 1.75, i


def test_a_printed_targets_own_error_is_in_the_fits_covariance(cfg: Config) -> None:
    """A target whose corners are off their nominal places by one error for every view (σ 0.1
    mm in its plane, as a laser print's; the corners' noise 0.01 px): over 40 such targets the
    fits scatter as ``intrinsics_covariance`` with ``target_std_m`` says (c_x and c_y by some
    tenths of a pixel), where the residuals' σ² alone says a few hundredths."""
    from pipeline.board import board_corners_W
    from pipeline.camera import intrinsics, project
    from pipeline.vision.calibration import ZERO_DISTORTION_FLAGS, calibration_views, fit_intrinsics

    W, H = 640, 360
    K = intrinsics(cfg.camera, W, H).K
    views, corners = calibration_views(cfg, W, H)[:12], board_corners_W(cfg.board)
    rng = np.random.default_rng(8)
    ks, covs, noise_only = [], [], []
    for _ in range(40):
        printed = corners + np.c_[rng.normal(0.0, 1e-4, (len(corners), 2)), np.zeros(len(corners))]
        seen = [project(K, T, printed) + rng.normal(0.0, 0.01, (len(corners), 2)) for T in views]
        f = fit_intrinsics(seen, corners, (W, H), ZERO_DISTORTION_FLAGS, target_std_m=1e-4)
        ks.append([f.K[0, 0], f.K[1, 1], f.K[0, 2], f.K[1, 2]])
        covs.append(f.K_cov_px2)
        noise_only.append(fit_intrinsics(seen, corners, (W, H), ZERO_DISTORTION_FLAGS).K_cov_px2)
    k, cov = np.array(ks), np.mean(covs, axis=0)
    for i in range(4):
        assert 0.45 < np.var(k[:, i], ddof=1) / cov[i, i] < 1.75, (i, np.var(k[:, i]), cov[i, i])
    # the residuals' σ² alone (mostly the target's) says c to a few hundredths of a pixel
    assert np.all(np.diag(np.mean(noise_only, axis=0))[2:] < 0.25 * np.var(k[:, 2:], axis=0))
    assert np.sqrt(cov[2, 2]) > 0.1  # c_x: tenths of a pixel


def test_calibration_run_is_renderable(cfg: Config, tmp_path: Path) -> None:
    """The renderer's planner accepts the calibration run; its camera poses are the views."""
    views = write_calibration_run(cfg, "test", tmp_path / "calib")
    plan = plan_render(tmp_path / "calib", "test")
    assert len(plan.frames) == cfg.vision.calibration.n_images
    blurred = plan_render(tmp_path / "calib", "high")  # 2 ms of motion blur: keys, all still
    for f, fb, T in zip(plan.frames, blurred.frames, views):
        assert np.allclose(f.T_W_C, T, atol=1e-9) and f.exposure_keys == ()
        assert len(fb.exposure_keys) >= 3
        assert all(np.allclose(K, T, atol=1e-9) for _, K in fb.exposure_keys)
    assert calibration_key(cfg, "test", False) != calibration_key(cfg, "fast", False)
    assert calibration_key(cfg, "test", False) != calibration_key(cfg, "test", True)


def test_detect_with_calibration_file(run: RunPaths, cfg: Config, tmp_path: Path) -> None:
    c = dataclasses.replace(cfg.vision.calibration, n_images=12)
    small = dataclasses.replace(cfg, vision=dataclasses.replace(cfg.vision, calibration=c))
    out, _ = calibrate(small, "fast", cache_dir=tmp_path / "cal", synthetic=True)
    res = detect_run(run.root, calibration=out, progress=False)
    assert res.intrinsics_source == str(out) and res.n_found == res.n_frames
    # the K it used, and the calibration's covariance, beside the poses: the ekf considers them
    used = yaml.safe_load((run.root / "vision" / "intrinsics.yaml").read_text())
    cov = read_intrinsics_cov(run.root / "vision" / "intrinsics.yaml")
    assert np.array_equal(cov, read_calibration(out).K_cov_px2) and used["source"] == str(out)
    assert used["K_std_px"] == np.sqrt(np.diag(cov)).tolist()
    for bad, why in (("K_cov_px2: [1, 2]", "malformed"), ("K_std_px: [1, 2]", "malformed"),
                     ("K_std_px: [1, -2, 3, 4]", "not a covariance"),
                     ("K_cov_px2: " + str(np.diag([1.0, -1.0, 1.0, 1.0]).tolist()),
                      "not a covariance")):  # fmt: skip
        (tmp_path / "bad.yaml").write_text(bad + "\n")
        with pytest.raises(InputError, match=why):
            read_intrinsics_cov(tmp_path / "bad.yaml")
    (tmp_path / "old.yaml").write_text("K_std_px: [1, 2, 3, 4]\n")  # before the covariance
    assert np.array_equal(read_intrinsics_cov(tmp_path / "old.yaml"), np.diag([1.0, 4, 9, 16]))
    wrong, _ = calibrate(small, "test", cache_dir=tmp_path / "cal", synthetic=True)
    with pytest.raises(InputError, match="calibrated at 320x180"):
        detect_run(run.root, calibration=wrong, progress=False)
