"""Sensor models (paper Table II): readings at rest, noise statistics, bias growth."""

import dataclasses

import numpy as np
import pytest

from pipeline.config import NoiseConfig, VibrationConfig
from pipeline.geometry import euler321_to_quat, quat_to_rotmat
from pipeline.sensors import (
    Measurements,
    SensorErrors,
    SensorModel,
    SensorStreams,
    axis_noise,
    bias_series,
    draw_axis_errors,
    draw_noise,
    gps_position_errors,
)
from tests.conftest import noise_free


def noise_config(noise_std, bias_drift, initial_bias_max_frac):
    """One sensor's white noise and bias only (no turn-on bias, scale or cross-axis error)."""
    return NoiseConfig(noise_std, bias_drift, initial_bias_max_frac, 0.0, 0.0, 0.0)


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
    return SensorStreams(*(np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(7)))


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
    noise = noise_config(0.1, 0.0, 0.0)
    rng = np.random.default_rng(1)
    e = measure(np.zeros((200_000, 3)), noise, "random_walk", 0.01, rng)
    std = e.measured.std(axis=0)
    # The sample std of 2e5 normals has a relative spread of 0.16 %; allow 1 %.
    assert np.all(np.abs(std / 0.1 - 1) < 0.01), std
    assert np.all(np.abs(e.measured.mean(axis=0)) < 5 * 0.1 / np.sqrt(200_000))


def test_random_walk_bias_grows_as_sqrt_time():
    beta, dt, n, runs = 0.001, 0.01, 3001, 600
    noise = noise_config(0.1, beta, 0.01)
    rng = np.random.default_rng(2)
    end = np.array([bias_series(noise, "random_walk", n, dt, rng)[[0, -1]] for _ in range(runs)])
    drift = end[:, 1] - end[:, 0]  # (runs, 3)
    expected_var = beta**2 * (n - 1) * dt  # beta^2 t with t = 30 s
    ratio = drift.var(axis=0) / expected_var
    # Sample variance of 600 normals: relative std sqrt(2/600) = 5.8 %; allow 4 sigma.
    assert np.all(np.abs(ratio - 1) < 0.23), ratio
    assert np.all(np.abs(end[:, 0]) <= 0.01 * 0.1 + 1e-15)  # |b0| <= frac * sigma


def test_per_step_bias_is_the_papers_linear_ramp():
    noise = noise_config(0.1, 0.001, 0.01)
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
    # white fixes (the paper's receiver): the std of 9,000 normals, within 3 %
    white = dataclasses.replace(cfg.sensors.gps, correlation_time_s=0.0, white_position_std_m=0.0)
    m = simulate_sensors(dataclasses.replace(cfg.sensors, gps=white), 0.01, p, p, R, p, p,
                         streams(8))  # fmt: skip
    assert abs(m.gps_p_W.std() / white.position_std_m - 1) < 0.03
    assert abs(m.gps_v_W.std() / white.velocity_std_m_s - 1) < 0.03


def test_gps_position_error_is_gauss_markov(cfg):
    """Stationary σ and the autocorrelation exp(-lag/τ) of the receiver's wandering error."""
    gps = dataclasses.replace(cfg.sensors.gps, position_std_m=2.0, correlation_time_s=1.0)
    e = gps_position_errors(gps, 200_000, 0.1, np.random.default_rng(4))  # 20,000 s at 10 Hz
    # 20,000 s / (2 τ) ≈ 10,000 independent stretches: the std within 1.5 %
    assert np.all(np.abs(e.std(axis=0) / 2.0 - 1) < 0.015)
    for lag, tol in ((10, 0.03), (30, 0.03)):  # 1 s and 3 s
        rho = np.mean(np.sum(e[lag:] * e[:-lag], axis=1)) / np.mean(np.sum(e * e, axis=1))
        assert abs(rho - np.exp(-lag * 0.1 / 1.0)) < tol
    white = dataclasses.replace(gps, correlation_time_s=0.0)  # the paper's: white, same draws
    w = gps_position_errors(white, 1000, 0.1, np.random.default_rng(4))
    assert np.array_equal(w, np.random.default_rng(4).standard_normal((1000, 3)) * 2.0)


def test_datasheet_errors_are_drawn_with_their_sigma(cfg):
    """Scale factor, cross-axis and g-sensitivity terms over 4,000 power-ons: σ within 5 %."""
    s = cfg.sensors
    draws = [draw_axis_errors(s, np.random.default_rng(i)) for i in range(4000)]
    off = ~np.eye(3, dtype=bool)
    for name, noise in (("accel_M", s.accel), ("gyro_M", s.gyro), ("mag_M", s.mag)):
        M = np.array([getattr(d, name) for d in draws])
        assert np.std(np.diagonal(M, axis1=1, axis2=2) - 1) / noise.scale_factor_std == (
            pytest.approx(1.0, abs=0.05)
        )
        assert np.std(M[:, off]) / noise.cross_axis_std == pytest.approx(1.0, abs=0.05)
    G = np.array([d.gyro_G for d in draws])
    assert np.std(G) / s.gyro.g_sensitivity_std == pytest.approx(1.0, abs=0.05)


def test_sensors_measure_through_their_datasheet_errors(cfg):
    """Noise-free sensors with datasheet errors read M x (+ G f for the gyro, the previous
    sample's specific force); the same config without them reads x exactly."""
    c = noise_free(cfg).sensors
    c = dataclasses.replace(
        c, accel=dataclasses.replace(c.accel, scale_factor_std=0.01, cross_axis_std=0.005),
        gyro=dataclasses.replace(c.gyro, scale_factor_std=0.01, cross_axis_std=0.005,
                                 g_sensitivity_std=1e-4),
        mag=dataclasses.replace(c.mag, scale_factor_std=0.02, cross_axis_std=0.01),
    )  # fmt: skip
    n = 50
    R = flight_at_rest(n)
    rng = np.random.default_rng(0)
    f_B = rng.normal(0, 3, (n, 3)) + [0, 0, 9.81]
    w_B = rng.normal(0, 0.5, (n, 3))
    z = np.zeros((n, 3))
    m = simulate_sensors(c, 0.01, f_B, w_B, R, z, z, streams(3))
    ax = draw_axis_errors(c, streams(3).sensor_errors)
    assert np.allclose(m.accel.measured, f_B @ ax.accel_M.T, atol=1e-12)
    f_prev = np.vstack([R[0].T @ [0, 0, 9.81], f_B[:-1]])
    assert np.allclose(m.gyro.measured, w_B @ ax.gyro_M.T + f_prev @ ax.gyro_G.T, atol=1e-12)
    field_B = np.einsum("nji,j->ni", R, cfg.sensors.mag_field_W_mG)
    assert np.allclose(m.mag.measured, field_B @ ax.mag_M.T, atol=1e-9)
    assert np.max(np.abs(m.accel.measured - f_B)) > 0.01  # the errors are there
    ideal = simulate_sensors(noise_free(cfg).sensors, 0.01, f_B, w_B, R, z, z, streams(3))
    assert np.array_equal(ideal.accel.measured, f_B) and np.array_equal(ideal.gyro.measured, w_B)
