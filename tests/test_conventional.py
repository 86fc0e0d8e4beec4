"""Conventional MEMS estimator (paper §2): TRIAD and integration accuracy."""

import dataclasses

import numpy as np
import pytest

from pipeline.estimators.common import SensorLog
from pipeline.estimators.conventional import mems_model, run_conventional, triad, triad_quat
from pipeline.files.rundir import RunPaths, read_groundtruth
from pipeline.files.sensorlog import read_sensor_log
from pipeline.geometry import euler321_to_quat, quat_angle_rad, quat_normalize, quat_to_rotmat
from pipeline.stages.simulate import simulate
from tests.conftest import fly, noise_free


def test_triad_recovers_attitude_noise_free(cfg):
    rng = np.random.default_rng(0)
    m_W = np.array(cfg.sensors.mag_field_W_mG)
    model = mems_model(cfg)
    for q in quat_normalize(rng.normal(size=(50, 4))):
        R = quat_to_rotmat(q)
        R_est = triad(R.T @ [0, 0, 9.81], R.T @ m_W, np.array([0, 0, 1.0]), m_W)
        assert np.abs(R_est - R).max() < 1e-9
        assert quat_angle_rad(triad_quat(model, R.T @ [0, 0, 9.81], R.T @ m_W), q) < 1e-7


def run_noise_free(cfg, tmp_path, traj, rate_hz=100.0, gain=0.0):
    c = noise_free(cfg)
    c = dataclasses.replace(
        c,
        sim=dataclasses.replace(c.sim, rate_hz=rate_hz),
        estimators=dataclasses.replace(
            c.estimators,
            conventional=dataclasses.replace(c.estimators.conventional, triad_gain=gain),
        ),
    )
    d = tmp_path / f"{traj}-{rate_hz}"
    simulate(c, traj, d, 10.0, progress=False)
    gt = read_groundtruth(RunPaths(d))
    e = run_conventional(
        mems_model(c), read_sensor_log(RunPaths(d)), gt.p_W[0], gt.v_W[0], gt.q_WB[0]
    )
    return np.abs(e.p_W - gt.p_W).max(), quat_angle_rad(e.q_WB, gt.q_WB).max()


@pytest.mark.parametrize("gain", [0.0, 0.02])
def test_conventional_tracks_truth_noise_free(paper_cfg, tmp_path, gain):
    # Hover: exact. Survey (gentle): Euler integration error of a few mm over 10 s.
    assert run_noise_free(paper_cfg, tmp_path, "hover", gain=gain) == (0.0, 0.0)
    p_err, q_err = run_noise_free(paper_cfg, tmp_path, "survey", gain=0.0)
    assert p_err < 0.01 and q_err < 1e-3


def test_previous_accel_sample_is_the_force_over_the_step(paper_cfg):
    # Noise-free survey: the sample stamped k-1 (the force applied over k-1 → k, rotated at the
    # step's mid attitude) halves the velocity error of the paper's sample k, one step late.
    c = noise_free(paper_cfg)
    f = fly(c, "survey", progress=False)
    s = f.sensors
    log = SensorLog(f.t_ns, s.gyro.measured, s.accel.measured, s.mag.measured,
                    f.t_ns[s.gps_index], s.gps_p_W, s.gps_v_W)  # fmt: skip
    err = {}
    for previous in (False, True):
        m = dataclasses.replace(mems_model(c), triad_gain=0.0, accel_previous=previous)
        e = run_conventional(m, log, f.X[0, :3], f.X[0, 3:6], f.X[0, 6:10])
        err[previous] = np.abs(e.v_W - f.X[:, 3:6]).max()
    assert err[True] < 0.6 * err[False], err


@pytest.mark.slow
def test_conventional_integration_error_is_first_order(paper_cfg, tmp_path):
    # An aggressive random start: eqs. 8-10 are explicit Euler, so the error halves with Δt.
    errs = [run_noise_free(paper_cfg, tmp_path, "random", r) for r in (100.0, 200.0, 400.0)]
    p = np.array([e[0] for e in errs])
    q = np.array([e[1] for e in errs])
    assert np.all(np.abs(p[:-1] / p[1:] - 2.0) < 0.15), p
    assert np.all(np.abs(q[:-1] / q[1:] - 2.0) < 0.15), q
    assert q[0] < 0.01  # < 0.6 degree after 10 s of manoeuvres at 100 Hz


def test_triad_gate_rejects_accelerating_samples(cfg):
    # While accelerating, the accelerometer is not gravity; the gated blend ignores TRIAD.
    from pipeline.estimators.conventional import MemsState, mems_step

    model = mems_model(cfg)
    q = euler321_to_quat(0.3, 0.0, 0.0)
    prev = MemsState(np.zeros(3), np.zeros(3), q)
    thrust_only = np.array([0.0, 0.0, 9.81 / np.cos(0.3)])  # tilted, holding altitude
    out = mems_step(
        model, prev, np.zeros(3), thrust_only, quat_to_rotmat(q).T @ model.mag_field_W_mG
    )
    assert quat_angle_rad(out.q_WB, q) < 1e-12


def test_scalar_triad_matches_matrix_triad(cfg):
    from pipeline.estimators.conventional import _triad_quat_fast

    model = mems_model(cfg)
    rng = np.random.default_rng(3)
    for q in quat_normalize(rng.normal(size=(200, 4))):
        R = quat_to_rotmat(q)
        a, m = R.T @ [0, 0, 9.81], R.T @ model.mag_field_W_mG
        fast = np.array(_triad_quat_fast(model, tuple(a), tuple(m)))
        assert quat_angle_rad(fast, triad_quat(model, a, m)) < 1e-7
        assert abs(np.linalg.norm(fast) - 1) < 1e-12
