"""Anyone's trajectory as a run: the spline, the sensors along it, the stage, the chain.

A simulated run's own ground truth, imported back with noise-free sensors, gives the simulated
specific force and rate to within the spline's error: on a smooth flight (no thrust ripple, no
turbulence) 0.001 m/s² and 2e-5 rad/s RMS; on the default hover, whose forces jump every 10 ms
step (1 % thrust ripple, Dryden gusts), 0.02 m/s² and 0.0013 rad/s RMS, the part of the motion
above what 100 Hz poses hold (docs/flight.md "Importing a trajectory").
"""

from __future__ import annotations

import dataclasses
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from pipeline.config import load_config
from pipeline.files import rundir
from pipeline.files.tum import format_tum
from pipeline.geometry import quat_from_rotvec, quat_mul, quat_to_rotmat
from pipeline.pose_spline import fit_pose_spline
from pipeline.replay import replay
from pipeline.stages.import_run import import_run
from tests.conftest import fly, noise_free
from tests.test_faults import PY, digest, run_ok


def _imu_error(run: Path, imported: Path) -> tuple[float, float]:
    """RMS [m/s², rad/s] of the imported run's IMU minus the run's true specific force and
    rate (its ground truth)."""
    truth = rundir.RunPaths(run)
    gt = rundir.read_groundtruth(truth)
    _, extra = rundir.read_csv(truth.truth_extra, len(rundir.TRUTH_HEADER) - 1)
    g = np.array([0.0, 0.0, load_config().vehicle.gravity_m_s2])
    f_B = np.einsum("nji,nj->ni", quat_to_rotmat(gt.q_WB), extra[:, 3:6] + g)
    t, imu = rundir.read_csv(rundir.RunPaths(imported).imu, 6)
    np.testing.assert_array_equal(t, gt.timestamps_ns)
    return (float(np.sqrt(np.mean((imu[:, 3:6] - f_B) ** 2))),
            float(np.sqrt(np.mean((imu[:, 0:3] - extra[:, 0:3]) ** 2))))  # fmt: skip


def test_the_spline_gives_an_analytic_motions_acceleration_and_body_rate() -> None:
    """Poses at 100 Hz of a known motion (a circle in x-y, a bob in z; a yaw at 0.8 rad/s on a
    20° roll): the spline's acceleration and body rate are the analytic ones (wxyz, ω in B)."""
    t = np.arange(0, 401) * 0.01
    w = 1.3

    def position(s):
        return np.column_stack([np.cos(w * s), np.sin(w * s), 2.0 + 0.2 * np.sin(2 * w * s)])

    def acceleration(s):
        return np.column_stack([-(w**2) * np.cos(w * s), -(w**2) * np.sin(w * s),
                                -0.8 * w**2 * np.sin(2 * w * s)])  # fmt: skip

    p = position(t)
    roll = quat_from_rotvec([np.radians(20.0), 0.0, 0.0])
    q = np.array([quat_mul(quat_from_rotvec([0.0, 0.0, 0.8 * s]), roll) for s in t])
    omega_B = quat_to_rotmat(roll).T @ np.array([0.0, 0.0, 0.8])  # R_BW of a world-z yaw rate
    spline = fit_pose_spline((t * 1e9).round().astype(np.int64), p, q)
    mid = t[5:-5] + 0.005  # between the poses, away from the ends
    m = spline(mid)
    np.testing.assert_allclose(m.a_W, acceleration(mid), atol=1e-6)
    np.testing.assert_allclose(m.p_W, position(mid), atol=1e-9)
    np.testing.assert_allclose(m.omega_B, np.tile(omega_B, (len(mid), 1)), atol=1e-6)
    at_poses = spline(t)
    np.testing.assert_allclose(at_poses.p_W, p, atol=1e-12)  # through every pose
    np.testing.assert_allclose(np.abs(np.sum(at_poses.q_WB * q, axis=1)), 1.0, atol=1e-12)
    # C²: the acceleration and the body rate are continuous across a pose
    eps = 1e-7
    for k in (10, 200):
        lo, hi = spline(np.array([t[k] - eps])), spline(np.array([t[k] + eps]))
        assert np.abs(hi.a_W - lo.a_W).max() < 1e-4 and np.abs(hi.omega_B - lo.omega_B).max() < 1e-6


@pytest.mark.slow
def test_a_smooth_flight_imported_back_gives_its_imu_to_the_splines_error() -> None:
    """No thrust ripple, no turbulence: the aggressive trajectory's true IMU comes back within
    2e-3 m/s² and 5e-5 rad/s RMS (measured 2026-12-22: 1.0e-3, 1.7e-5)."""
    cfg = noise_free(load_config(overrides={"disturbances": {
        "motors": {"thrust_noise_frac": 0.0}, "wind": {"turbulence": "none"}}}))  # fmt: skip
    fl = fly(cfg, "aggressive")
    rep = replay(cfg, fit_pose_spline(fl.t_ns, fl.X[:, 0:3], fl.X[:, 6:10]))
    g = np.array([0.0, 0.0, cfg.vehicle.gravity_m_s2])
    f_B = np.einsum("nji,nj->ni", quat_to_rotmat(fl.X[:, 6:10]), fl.A_W + g)
    s = rep.flight.sensors
    assert np.sqrt(np.mean((s.accel.measured - f_B) ** 2)) < 2e-3
    assert np.sqrt(np.mean((s.gyro.measured - fl.X[:, 10:13]) ** 2)) < 5e-5
    np.testing.assert_allclose(rep.flight.U[5:-5], fl.U[5:-5], atol=0.01)  # the inverse dynamics
    assert rep.infeasible == 0.0


def test_a_run_imported_back_as_euroc_gives_its_imu_and_its_noise(hover_run, tmp_path) -> None:
    """The default hover's ground truth (the run is a EuRoC sequence), imported with noise-free
    sensors: its IMU within 0.03 m/s² and 0.002 rad/s RMS (the 10 ms force steps the spline
    cannot hold); with the run's own sensors and seed: the same noise draws, so the imported
    IMU minus the simulated one is that small again (the accelerometer's noise is 20 x it)."""
    run = hover_run(3.0)
    cfg = load_config()
    res = import_run(noise_free(cfg), tmp_path / "clean", euroc=run)
    assert res.n_steps == 301 and res.n_frames == 31 and res.infeasible == 0.0
    accel_rms, gyro_rms = _imu_error(run, tmp_path / "clean")
    assert accel_rms < 0.03 and gyro_rms < 0.002, (accel_rms, gyro_rms)
    import_run(cfg, tmp_path / "noisy", euroc=run / "mav0")  # a sequence's mav0 works too
    _, sim = rundir.read_csv(rundir.RunPaths(run).imu, 6)
    _, imp = rundir.read_csv(rundir.RunPaths(tmp_path / "noisy").imu, 6)
    d = imp - sim
    assert np.sqrt(np.mean(d[:, 3:6] ** 2)) < 0.03 < 20 * 0.03 < cfg.sensors.accel.noise_std * 20
    assert np.sqrt(np.mean(d[:, 0:3] ** 2)) < 0.002
    record = yaml.safe_load((tmp_path / "noisy" / "mav0" / "import.yaml").read_text())
    assert record["format"] == "euroc" and record["n_poses"] == 301 and record["source_t0_ns"] == 0
    cfg_run = yaml.safe_load((tmp_path / "noisy" / "config.yaml").read_text())
    assert cfg_run["run"]["trajectory"] == "imported" and cfg_run["run"]["n_steps"] == 301


def test_a_tum_file_on_another_clock_is_resampled_from_its_first_pose(tmp_path) -> None:
    """Poses at 30 Hz on a clock starting at 1.7e9 s, shifted up by --offset: t = 0 is the first
    pose, the grid is 10 ms, the last step the last whole one within the poses; same input,
    same bytes."""
    t = 1_700_000_000.0 + np.arange(0, 61) / 30.0
    p = np.column_stack([0.1 * np.sin(t - t[0]), 0.05 * (t - t[0]), np.zeros_like(t)])
    q = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))
    f = tmp_path / "flight.tum"
    f.write_text(format_tum((t * 1e9).round().astype(np.int64), p, q))
    runs = []
    for name in ("a", "b"):
        res = import_run(load_config(), tmp_path / name, tum=f, offset_m=(0.0, 0.0, 1.5))
        assert res.n_steps == 201 and res.n_poses == 61
        runs.append(digest(tmp_path / name))
    assert runs[0] == runs[1]
    gt = rundir.read_groundtruth(rundir.RunPaths(tmp_path / "a"))
    np.testing.assert_allclose(gt.p_W[::3, 2], 1.5, atol=1e-12)
    np.testing.assert_allclose(gt.p_W[-1, :2], p[-1, :2], atol=1e-9)  # 2 s: the last pose
    record = yaml.safe_load((tmp_path / "a" / "mav0" / "import.yaml").read_text())
    assert record["source_t0_ns"] == int(round(t[0] * 1e9)) and record["offset_m"] == [0, 0, 1.5]


def test_an_infeasible_motion_is_flagged_not_refused() -> None:
    """A 6 g sideways swing at a level attitude (rotors push along z_B only), and a fast pitch
    swing (a torque past the motors): imported all the same (the IMU records the motion), the
    fraction of steps the vehicle could not fly said; a gentle one is feasible."""
    t = np.arange(0, 201) * 0.01
    t_ns = (t * 1e9).round().astype(np.int64)
    level = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))
    cfg = load_config()

    def infeasible(x_amplitude_m: float, pitch_rad: float) -> tuple[float, np.ndarray]:
        p = np.column_stack([x_amplitude_m * np.sin(20 * t), 0 * t, 2.0 + 0 * t])
        q = level if pitch_rad == 0.0 else np.array(
            [quat_from_rotvec([0.0, pitch_rad * np.sin(20 * s), 0.0]) for s in t])  # fmt: skip
        rep = replay(cfg, fit_pose_spline(t_ns, p, q))
        return rep.infeasible, rep.flight.sensors.accel.measured

    gentle, _ = infeasible(0.0005, 0.0)  # 0.2 m/s²: within what the drag model allows
    assert gentle == 0.0
    sideways, accel = infeasible(0.15, 0.0)
    assert sideways > 0.5 and np.abs(accel[20:-20, 0]).max() > 50.0  # 60 m/s² measured
    pitch, _ = infeasible(0.0, 0.6)
    assert pitch > 0.5


@pytest.mark.bpy
def test_import_render_evaluate_on_a_tum_file(tmp_path: Path) -> None:
    """The chain as a user types it: a TUM file (a hover at 1.6 m's ground truth) imported,
    rendered at the test preset, calibrated and evaluated on its frames: every stage exits 0,
    the board is found and the report is written."""
    base = load_config()
    hover = dataclasses.replace(base.trajectories["hover"], duration_s=0.7)  # (0.6 s used)
    cfg = dataclasses.replace(base, sim=dataclasses.replace(base.sim, altitude_m=1.6),
                              trajectories={**base.trajectories, "hover": hover})  # fmt: skip
    fl = fly(cfg, "hover", progress=False)
    keep = fl.t_ns <= 600_000_000
    (tmp_path / "hover.tum").write_text(format_tum(fl.t_ns[keep], fl.X[keep, 0:3],
                                                   fl.X[keep, 6:10]))  # fmt: skip
    run_ok([*PY, "import", "--tum", "hover.tum", "--run", "run"], tmp_path)
    run_ok([*PY, "render", "--run", "run", "--preset", "test", "--no-progress"], tmp_path)
    run_ok([*PY, "calibrate", "--preset", "test", "--synthetic", "--cache", "calib", "--out",
            "calibration.yaml"], tmp_path)  # fmt: skip
    proc = subprocess.run([*PY, "evaluate", "--run", "run", "--vision", "frames",
                           "--calibration", "calibration.yaml"], cwd=tmp_path,
                          capture_output=True, text=True)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "run" / "report.md").is_file()
    poses = (tmp_path / "run" / "vision" / "poses.csv").read_text().splitlines()[1:]
    assert len(poses) == 7 and sum(",ok," in ln or ln.endswith(",ok") for ln in poses) >= 5
