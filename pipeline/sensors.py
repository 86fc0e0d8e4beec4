"""MEMS sensor models (paper §2, Table II): accelerometer, gyroscope, magnetometer and GPS.

Every measurement is the true value plus a drifting bias plus white Gaussian noise; nothing is
derived from an estimator. Each sensor draws from its own ``numpy.random.Generator`` (streams
spawned from the run seed), so changing one sensor's settings never changes another's noise.

Turn-on bias: ``turn_on_bias_std`` > 0 adds a constant ``N(0, σ²)`` per axis to the bias (the
power-on offset of a consumer MEMS part), drawn from its own keyed stream ``turn_on_bias``.
Vibration (``disturbances.vibration``): each rotor's imbalance adds a vector of amplitude A/4
rotating at the rotor speed in the body x-y plane to the accelerometer (and to the gyroscope),
sampled at the IMU instants without an anti-alias filter (a raw MEMS output).

Datasheet errors (constant over a flight, drawn at power-on from the keyed stream
``sensor_errors``): each three-axis sensor measures ``M x`` instead of ``x``, with
``M = I + diag(s) + C``, ``s ~ N(0, scale_factor_std²)`` per axis (sensitivity tolerance) and
``C`` off-diagonal ``N(0, cross_axis_std²)`` (cross-axis sensitivity: axis misalignment and
non-orthogonality); the gyroscope adds ``G f`` with ``G`` (3, 3) of ``N(0, g_sensitivity_std²)``
[rad/s per m/s²] and ``f`` the specific force of the previous sample (the rate is sampled before
the step's motor forces are known; at t = 0 the hover force). For the magnetometer ``M`` is the
residual soft iron and ``turn_on_bias_std`` the residual hard iron after a compass calibration.

GPS (``sensors.gps``): the position error is a first-order Gauss-Markov process of stationary
σ ``position_std_m`` and correlation time ``correlation_time_s`` sampled at the fixes
(``e_j = a e_{j-1} + σ √(1 - a²) n_j``, ``a = exp(-Δt/τ)``; τ = 0: white, the paper), plus white
``white_position_std_m`` per fix; the velocity error is white.

The noise (bias series and white noise) does not depend on the signal, so it is drawn for the
whole flight before it flies (:func:`draw_noise`), and :class:`SensorModel` samples one step at a
time: that lets an estimator run inside the simulation loop on exactly the recorded data.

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

from pipeline.config import GpsConfig, NoiseConfig, SensorsConfig, VibrationConfig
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


@dataclass(frozen=True)
class AxisNoise:
    """The error of one three-axis sensor over a flight: measured = true + bias + white."""

    bias: FloatArray  # (N, 3)
    white: FloatArray  # (N, 3)


def axis_noise(
    noise: NoiseConfig, model: str, n: int, dt_s: float, rng: np.random.Generator,
    turn_on_draw: FloatArray,
) -> AxisNoise:  # fmt: skip
    """Bias series plus the turn-on offset (``turn_on_draw`` (3,) standard normal, scaled by
    ``turn_on_bias_std``) and white noise of one sensor; bias then noise drawn from ``rng``."""
    bias = bias_series(noise, model, n, dt_s, rng)
    white = rng.standard_normal((n, 3)) * noise.noise_std
    if noise.turn_on_bias_std > 0.0:
        bias = bias + turn_on_draw * noise.turn_on_bias_std
    return AxisNoise(bias, white)


@dataclass(frozen=True)
class SensorStreams:
    """Independent generators, one per sensor, spawned from the run seed."""

    accel: np.random.Generator
    gyro: np.random.Generator
    mag: np.random.Generator
    gps: np.random.Generator
    turn_on_bias: np.random.Generator
    vibration: np.random.Generator
    sensor_errors: np.random.Generator


@dataclass(frozen=True)
class AxisErrors:
    """The constant datasheet errors of the three sensors (see the module docstring)."""

    accel_M: FloatArray  # (3, 3) I + scale factor + cross-axis
    gyro_M: FloatArray  # (3, 3)
    gyro_G: FloatArray  # (3, 3) g-sensitivity [rad/s per m/s²]
    mag_M: FloatArray  # (3, 3) soft iron

    @property
    def ideal(self) -> bool:
        """No datasheet error: the measurements are those of the paper's ideal sensors."""
        eye = np.eye(3)
        return bool(
            np.array_equal(self.accel_M, eye) and np.array_equal(self.gyro_M, eye)
            and np.array_equal(self.mag_M, eye) and not np.any(self.gyro_G)
        )  # fmt: skip


def _axis_matrix(noise: NoiseConfig, draw: FloatArray) -> FloatArray:
    """``I + diag(s) + C`` from 9 standard normals (3 scale factors, 6 off-diagonal terms)."""
    M = np.eye(3)
    M[np.diag_indices(3)] += draw[:3] * noise.scale_factor_std
    M[~np.eye(3, dtype=bool)] += draw[3:9] * noise.cross_axis_std
    return M


def draw_axis_errors(cfg: SensorsConfig, rng: np.random.Generator) -> AxisErrors:
    """The datasheet errors of a flight: 36 standard normals, always drawn in one order."""
    d = rng.standard_normal(36)
    return AxisErrors(
        _axis_matrix(cfg.accel, d[0:9]), _axis_matrix(cfg.gyro, d[9:18]),
        d[18:27].reshape(3, 3) * cfg.gyro.g_sensitivity_std, _axis_matrix(cfg.mag, d[27:36]),
    )  # fmt: skip


def gps_position_errors(
    gps: GpsConfig, m: int, dt_fix_s: float, rng: np.random.Generator
) -> FloatArray:
    """(M, 3) GPS position errors [m]: Gauss-Markov plus white (see the module docstring).

    The first ``3 M`` normals are those the paper's white fixes drew (τ = 0 gives them back)."""
    n = rng.standard_normal((m, 3))
    if gps.correlation_time_s > 0.0:
        a = float(np.exp(-dt_fix_s / gps.correlation_time_s))
        e = np.empty((m, 3))
        e[0] = n[0]
        for j in range(1, m):
            e[j] = a * e[j - 1] + np.sqrt(1.0 - a * a) * n[j]
        n = e
    return n * gps.position_std_m


@dataclass(frozen=True)
class SensorNoise:
    """Every sensor error of a flight, drawn before it flies."""

    accel: AxisNoise
    gyro: AxisNoise
    mag: AxisNoise
    gps_every: int  # a fix every this many steps, from step 0
    gps_p: FloatArray  # (M, 3) [m]
    gps_v: FloatArray  # (M, 3) [m/s]
    rotor_phase0: FloatArray  # (4,) imbalance phase of each rotor at t = 0 [rad]
    axes: AxisErrors
    gps_wander: FloatArray  # (M, 3) the Gauss-Markov part of gps_p (white GPS: all of it) [m]


def draw_noise(cfg: SensorsConfig, n: int, dt_s: float, streams: SensorStreams) -> SensorNoise:
    """Draw the errors of ``n`` samples (same draws, in the same order, as the paper runs)."""
    model = cfg.bias_model
    turn_on = streams.turn_on_bias.standard_normal((3, 3))  # one row per sensor, always drawn
    accel = axis_noise(cfg.accel, model, n, dt_s, streams.accel, turn_on[0])
    gyro = axis_noise(cfg.gyro, model, n, dt_s, streams.gyro, turn_on[1])
    mag = axis_noise(cfg.mag, model, n, dt_s, streams.mag, turn_on[2])
    every = max(1, int(round(1.0 / (cfg.gps.rate_hz * dt_s))))
    m = len(range(0, n, every))
    wander = gps_position_errors(cfg.gps, m, every * dt_s, streams.gps)
    gps_v = streams.gps.standard_normal((m, 3)) * cfg.gps.velocity_std_m_s
    gps_p = wander
    if cfg.gps.white_position_std_m > 0.0:  # drawn after the paper's draws: they stay
        gps_p = wander + streams.gps.standard_normal((m, 3)) * cfg.gps.white_position_std_m
    phase0 = streams.vibration.uniform(0.0, 2 * np.pi, 4)
    axes = draw_axis_errors(cfg, streams.sensor_errors)
    return SensorNoise(accel, gyro, mag, every, gps_p, gps_v, phase0, axes, wander)


@dataclass(frozen=True)
class Measurements:
    """All MEMS and GPS measurements of a flight."""

    accel: SensorErrors  # specific force in B [m s^-2], at every step
    gyro: SensorErrors  # angular rate in B [rad s^-1], at every step
    mag: SensorErrors  # magnetic field in B [mG], at every step
    gps_index: np.ndarray  # (M,) indices of the steps with a GPS fix
    gps_p_W: FloatArray  # (M, 3) [m]
    gps_v_W: FloatArray  # (M, 3) [m s^-1]


#: spin direction of rotors 1-4 seen from above (dynamics: 1 and 3 counter-clockwise)
SPIN = np.array([1.0, -1.0, 1.0, -1.0])


class SensorModel:
    """Samples the sensors one step at a time on pre-drawn noise, and keeps what it measured.

    Call :meth:`sample_motion` (gyro, magnetometer, GPS: they depend on the state only) and then
    :meth:`sample_accel` (the specific force also depends on the motor forces of the step) once
    per step, in step order; :meth:`measurements` returns the whole record.
    """

    def __init__(
        self, cfg: SensorsConfig, vibration: VibrationConfig, noise: SensorNoise, n: int,
        dt_s: float, gravity_m_s2: float = 9.81,
    ) -> None:  # fmt: skip
        self.cfg, self.vib, self.noise, self.dt_s = cfg, vibration, noise, dt_s
        self.hover_g = gravity_m_s2  # the specific force before t = 0 (hovering) [m/s²]
        self.field_W = np.asarray(cfg.mag_field_W_mG)
        self.gyro = np.empty((n, 3))
        self.mag = np.empty((n, 3))
        self.accel = np.empty((n, 3))
        self.gps_index = np.arange(0, n, noise.gps_every)
        self.gps_p = np.empty((len(self.gps_index), 3))
        self.gps_v = np.empty((len(self.gps_index), 3))
        self.phase = noise.rotor_phase0.copy()
        self.axes = None if noise.axes.ideal else noise.axes
        self.f_prev_B = np.zeros(3)  # the specific force of the previous sample [m/s²]

    def _vibration(self, amplitude: float) -> FloatArray:
        """The rotors' summed in-plane imbalance vector at the current phases (amplitude > 0)."""
        return np.array(
            [np.sum(np.cos(self.phase)), np.sum(SPIN * np.sin(self.phase)), 0.0]
        ) * (amplitude / 4.0)  # fmt: skip

    def sample_motion(
        self, k: int, omega_B: FloatArray, R_WB: FloatArray, p_W: FloatArray, v_W: FloatArray
    ) -> tuple[FloatArray, FloatArray, tuple[FloatArray, FloatArray] | None]:
        """Gyro [rad/s], magnetometer [mG] and (GPS position, velocity) or None at step ``k``."""
        n = self.noise
        a = self.vib.gyro_amplitude_rad_s
        gyro_true = omega_B + self._vibration(a) if a > 0.0 else omega_B
        field_B = np.einsum("ji,j->i", R_WB, self.field_W)
        ax = self.axes
        if ax is not None:
            f_prev = self.f_prev_B if k > 0 else R_WB.T @ np.array([0.0, 0.0, self.hover_g])
            gyro_true = ax.gyro_M @ gyro_true + ax.gyro_G @ f_prev
            field_B = ax.mag_M @ field_B
        self.gyro[k] = gyro_true + n.gyro.bias[k] + n.gyro.white[k]
        self.mag[k] = field_B + n.mag.bias[k] + n.mag.white[k]
        fix = None
        if k % n.gps_every == 0:
            j = k // n.gps_every
            self.gps_p[j] = p_W + n.gps_p[j]
            self.gps_v[j] = v_W + n.gps_v[j]
            fix = (self.gps_p[j], self.gps_v[j])
        return self.gyro[k], self.mag[k], fix

    def sample_accel(self, k: int, specific_force_B: FloatArray, rotor_speed: FloatArray) -> None:
        """Accelerometer at step ``k`` [m/s²]; then advance the rotor phases over the step."""
        n = self.noise
        a = self.vib.accel_amplitude_m_s2
        f = specific_force_B + self._vibration(a) if a > 0.0 else specific_force_B
        self.f_prev_B = f
        if self.axes is not None:
            f = self.axes.accel_M @ f
        self.accel[k] = f + n.accel.bias[k] + n.accel.white[k]
        self.phase = self.phase + rotor_speed * self.dt_s

    def measurements(self) -> Measurements:
        n = self.noise
        return Measurements(
            SensorErrors(n.accel.bias, self.accel), SensorErrors(n.gyro.bias, self.gyro),
            SensorErrors(n.mag.bias, self.mag), self.gps_index, self.gps_p, self.gps_v,
        )  # fmt: skip
