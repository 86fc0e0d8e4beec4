"""Sensor models (paper Table II): readings at rest, noise statistics, bias growth."""

import dataclasses

import numpy as np

from pipeline.config import NoiseConfig, VibrationConfig
from pipeline.geometry import euler321_to_quat, quat_to_rotmat
from pipeline.sensors import (
    Measurements,
    SensorErrors,
    SensorModel,
    SensorStreams,
    axis_noise,
    bias_series,
    draw_noise,
)
from tests.conftest import noise_free


def measure(true, noise, model, dt_s, rng):
    """A true (N, 3) signal with one sensor's bias and white noise (no turn-on bias)."""
    e = axis_noise(noise, model, len(true), dt_s, rng, np.zeros(3))
    return SensorErrors(e.bias, true + e.bias + e.white)


def simulate_sensors(cfg, dt_s, f_B, omega_B, R_WB, p_W, v_W, streams) -> Measurements:
    """Every sensor over a recorded flight, one step at a time (rotors off: no vibration)."""
    n = len(p_W)
    model = SensorModel(cfg, VibrationConfig(0.0, 0.0), draw_noise(cfg, n, dt_s, streams), n, dt_s)
    for k in range(n):
        model.sample_motion(k, omega_B[k], R_WB[k], p_W[k], v_W[k])
        model.sample_accel(k, f_B[k], np.zeros(4))
    return model.measurements()


def streams(seed):
    return SensorStreams(*(np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(6)))


def flight_at_rest(n, attitude=(0.2, -0.4, 1.0)):
    R = np.repeat(quat_to_rotmat(euler321_to_quat(*attitude))[None], n, axis=0)
    return R


def test_sensor_at_rest_reads_rotated_gravity_and_field(cfg):
    c = noise_free(cfg)
    n = 20
    R = flight_at_rest(n)
    g = cfg.vehicle.gravity_m_s2
    f_B = np.einsum("nji,j->ni", R, [0, 0, g])  # what the dynamics give at rest
    m = simulate_sensors(c.sensors, 0.01, f_B, np.zeros((n, 3)), R, np.zeros((n, 3)),
                         np.zeros((n, 3)), streams(0))  # fmt: skip
    assert np.allclose(m.accel.measured, R[0].T @ [0, 0, g])
    assert np.allclose(m.mag.measured, R[0].T @ np.array(cfg.sensors.mag_field_W_mG))
    assert np.allclose(m.gyro.measured, 0.0)
    assert np.allclose(
        np.linalg.norm(m.mag.measured, axis=1), np.linalg.norm(cfg.sensors.mag_field_W_mG)
    )


def test_white_noise_std_matches_config():
    noise = NoiseConfig(
        noise_std=0.1, bias_drift=0.0, initial_bias_max_frac=0.0, turn_on_bias_std=0.0
    )
    rng = np.random.default_rng(1)
    e = measure(np.zeros((200_000, 3)), noise, "random_walk", 0.01, rng)
    std = e.measured.std(axis=0)
    # The sample std of 2e5 normals has a relative spread of 0.16 %; allow 1 %.
    assert np.all(np.abs(std / 0.1 - 1) < 0.01), std
    assert np.all(np.abs(e.measured.mean(axis=0)) < 5 * 0.1 / np.sqrt(200_000))


def test_random_walk_bias_grows_as_sqrt_time():
    beta, dt, n, runs = 0.001, 0.01, 3001, 600
    noise = NoiseConfig(
        noise_std=0.1, bias_drift=beta, initial_bias_max_frac=0.01, turn_on_bias_std=0.0
    )
    rng = np.random.default_rng(2)
    end = np.array([bias_series(noise, "random_walk", n, dt, rng)[[0, -1]] for _ in range(runs)])
    drift = end[:, 1] - end[:, 0]  # (runs, 3)
    expected_var = beta**2 * (n - 1) * dt  # beta^2 t with t = 30 s
    ratio = drift.var(axis=0) / expected_var
    # Sample variance of 600 normals: relative std sqrt(2/600) = 5.8 %; allow 4 sigma.
    assert np.all(np.abs(ratio - 1) < 0.23), ratio
    assert np.all(np.abs(end[:, 0]) <= 0.01 * 0.1 + 1e-15)  # |b0| <= frac * sigma


def test_per_step_bias_is_the_papers_linear_ramp():
    noise = NoiseConfig(
        noise_std=0.1, bias_drift=0.001, initial_bias_max_frac=0.01, turn_on_bias_std=0.0
    )
    b = bias_series(noise, "per_step", 3001, 0.01, np.random.default_rng(3))
    steps = np.diff(b, axis=0)
    assert np.allclose(np.abs(steps), 0.001)
    assert np.allclose(steps, steps[0])  # constant sign per axis
    assert np.allclose(np.abs(b[-1] - b[0]), 3.0)  # the absurd 3 m/s^2 after 30 s


def test_streams_are_independent(cfg):
    n = 100
    R = flight_at_rest(n)
    args = (0.01, np.zeros((n, 3)), np.zeros((n, 3)), R, np.zeros((n, 3)), np.zeros((n, 3)))
    a = simulate_sensors(cfg.sensors, *args, streams(5))
    louder = dataclasses.replace(
        cfg.sensors, gyro=dataclasses.replace(cfg.sensors.gyro, noise_std=1.0)
    )
    b = simulate_sensors(louder, *args, streams(5))
    assert np.array_equal(a.accel.measured, b.accel.measured)
    assert np.array_equal(a.mag.measured, b.mag.measured)
    assert not np.array_equal(a.gyro.measured, b.gyro.measured)
    c = simulate_sensors(cfg.sensors, *args, streams(6))
    assert not np.array_equal(a.accel.measured, c.accel.measured)


def test_gps_rate_and_noise(cfg):
    n = 30001
    R = flight_at_rest(n)
    p = np.zeros((n, 3))
    m = simulate_sensors(cfg.sensors, 0.01, p, p, R, p, p, streams(8))
    assert np.array_equal(m.gps_index, np.arange(0, n, 10))
    assert abs(m.gps_p_W.std() / cfg.sensors.gps.position_std_m - 1) < 0.03
    assert abs(m.gps_v_W.std() / cfg.sensors.gps.velocity_std_m_s - 1) < 0.03
