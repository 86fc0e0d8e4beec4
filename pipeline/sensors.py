"""MEMS sensor models (paper §2, Table II): accelerometer, gyroscope, magnetometer and GPS.

Every measurement is the true value plus a drifting bias plus white Gaussian noise; nothing is
derived from an estimator. Each sensor draws from its own ``numpy.random.Generator`` (streams
spawned from the run seed), so changing one sensor's settings never changes another's noise.

Bias models (``sensors.bias_model``):

``random_walk`` (default)
    ``b_0 ~ U(-f σ, f σ)`` per axis (f = ``initial_bias_max_frac``, σ = ``noise_std``), then
    ``b_{k+1} = b_k + β √Δt ξ_k``, ξ ~ N(0, I), β = ``bias_drift`` read as a random-walk density
    [unit/√s] (Kalibr's ``*_random_walk``). After t seconds the bias spread is ``β √t``: with
    Table II that is 5.5 mm/s² and 1.6 mrad/s after 30 s, the size of a consumer MEMS IMU.
``per_step``
    The paper's literal text: ``bias_drift`` [unit] is added at every step along a fixed random
    sign per axis, ``b_k = b_0 + k β s``. With Table II the accelerometer bias reaches 3 m/s²
    after 30 s, which no real IMU does; it is kept to reproduce that reading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.config import NoiseConfig, SensorsConfig
from pipeline.geometry import FloatArray


@dataclass(frozen=True)
class SensorErrors:
    """Bias series and measured values of one three-axis sensor."""

    bias: FloatArray  # (N, 3) bias at each sample, sensor units
    measured: FloatArray  # (N, 3) true + bias + noise


def bias_series(
    noise: NoiseConfig, model: str, n: int, dt_s: float, rng: np.random.Generator
) -> FloatArray:
    """Bias (N, 3) of one sensor sampled every ``dt_s`` under ``model`` (see module docstring)."""
    b0 = rng.uniform(-1.0, 1.0, 3) * noise.initial_bias_max_frac * noise.noise_std
    k = np.arange(n, dtype=np.float64)[:, None]
    if model == "random_walk":
        steps = rng.standard_normal((n, 3)) * noise.bias_drift * np.sqrt(dt_s)
        steps[0] = 0.0
        return b0 + np.cumsum(steps, axis=0)
    if model == "per_step":
        sign = rng.choice(np.array([-1.0, 1.0]), 3)
        return b0 + k * noise.bias_drift * sign
    raise ValueError(f"unknown bias model {model!r}")


def measure(
    true: FloatArray, noise: NoiseConfig, model: str, dt_s: float, rng: np.random.Generator
) -> SensorErrors:
    """Corrupt a true (N, 3) signal sampled every ``dt_s`` with bias and white noise."""
    true = np.asarray(true, dtype=np.float64)
    bias = bias_series(noise, model, len(true), dt_s, rng)
    white = rng.standard_normal(true.shape) * noise.noise_std
    return SensorErrors(bias, true + bias + white)


@dataclass(frozen=True)
class SensorStreams:
    """Independent generators, one per sensor, spawned from the run seed."""

    accel: np.random.Generator
    gyro: np.random.Generator
    mag: np.random.Generator
    gps: np.random.Generator


@dataclass(frozen=True)
class Measurements:
    """All MEMS and GPS measurements of a flight."""

    accel: SensorErrors  # specific force in B [m s^-2], at every step
    gyro: SensorErrors  # angular rate in B [rad s^-1], at every step
    mag: SensorErrors  # magnetic field in B [mG], at every step
    gps_index: np.ndarray  # (M,) indices of the steps with a GPS fix
    gps_p_W: FloatArray  # (M, 3) [m]
    gps_v_W: FloatArray  # (M, 3) [m s^-1]


def simulate_sensors(
    cfg: SensorsConfig,
    dt_s: float,
    specific_force_B: FloatArray,
    omega_B: FloatArray,
    R_WB: FloatArray,
    p_W: FloatArray,
    v_W: FloatArray,
    streams: SensorStreams,
) -> Measurements:
    """Measure a flight sampled every ``dt_s``.

    Parameters
    ----------
    specific_force_B, omega_B : (N, 3)
        True specific force [m s^-2] and angular rate [rad s^-1] in the body frame.
    R_WB : (N, 3, 3)
        True attitude; the magnetometer reads ``R_WB^T m_W``.
    p_W, v_W : (N, 3)
        True position [m] and velocity [m s^-1]; GPS samples them at ``cfg.gps.rate_hz``.
    """
    model = cfg.bias_model
    accel = measure(specific_force_B, cfg.accel, model, dt_s, streams.accel)
    gyro = measure(omega_B, cfg.gyro, model, dt_s, streams.gyro)
    field_B = np.einsum("nji,j->ni", R_WB, np.asarray(cfg.mag_field_W_mG))
    mag = measure(field_B, cfg.mag, model, dt_s, streams.mag)
    every = max(1, int(round(1.0 / (cfg.gps.rate_hz * dt_s))))
    idx = np.arange(0, len(p_W), every)
    rng = streams.gps
    gps_p = p_W[idx] + rng.standard_normal((len(idx), 3)) * cfg.gps.position_std_m
    gps_v = v_W[idx] + rng.standard_normal((len(idx), 3)) * cfg.gps.velocity_std_m_s
    return Measurements(accel, gyro, mag, idx, gps_p, gps_v)
