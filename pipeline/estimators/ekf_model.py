"""The constants of our error-state EKF (:mod:`pipeline.estimators.ekf`), and covariances from them.

:class:`EkfModel` holds them and :func:`ekf_model` reads them from a run's config: the IMU,
magnetometer and GPS noise from the ``sensors`` section (per-sample white-noise stds, bias
random-walk densities), the rest from ``estimators.ekf``, with the vision stds scaled from
``vision_reference_width_px`` to the frames' width. From them: the per-step process noise
``Q_d`` (:func:`process_noise`), the initial bias stds of P0 (:func:`bias_std`) and the vision
pose covariance of ``vision_covariance: fixed`` (:func:`fixed_vision_covariance`; the per-frame
``pnp`` one is :func:`pipeline.estimators.vision_input.pnp_pose_covariance`). The equations are
in the docstring of :mod:`pipeline.estimators.ekf`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.config import Config, NoiseConfig
from pipeline.geometry import FloatArray


@dataclass(frozen=True)
class EkfModel:
    """Constants of the filter (noise stds per sample unless the name says density)."""

    dt_s: float
    gravity_m_s2: float
    mag_field_W_mG: FloatArray  # (3,)
    gyro_std: float  # [rad/s] per sample
    accel_std: float  # [m/s²] per sample
    mag_std: float  # [mG] per sample
    gyro_bias_rw: float  # [rad/s/√s]
    accel_bias_rw: float  # [m/s²/√s]
    mag_bias_rw: float  # [mG/√s]
    gyro_bias0_std: float  # [rad/s]
    accel_bias0_std: float  # [m/s²]
    mag_bias0_std: float  # [mG]
    gps_position_std_m: float
    gps_velocity_std_m_s: float
    vision_position_std_m: float
    vision_attitude_std_rad: float
    vision_reference_rms_px: float
    gate_probability: float  # 1.0 disables the gate
    initialisation: str  # "truth" or "sensors"
    triad_attitude_std_rad: float  # P0 attitude std of a TRIAD start [rad]
    use_vision: bool
    use_gps: bool
    use_magnetometer: bool
    truth_init_std: tuple[float, float, float] = (1e-3, 1e-3, 1e-3)  # p [m], v [m/s], θ [rad]
    vision_latency_steps: int = 0  # a pose stamped k reaches the filter at step k + this


def ekf_model(cfg: Config, use_vision: bool, frame_width_px: int | None = None) -> EkfModel:
    """The filter's constants from a run's config (``use_vision=False`` gives ``gps_ekf``).

    ``frame_width_px``: width of the frames the vision poses came from (None: poses not from
    frames, e.g. synthetic ones, whose σ are given in metres and radians).
    """
    s = cfg.sensors
    e = cfg.estimators.ekf
    dt = cfg.sim.dt_s
    k = e.process_noise_scale
    w = 1.0 if frame_width_px is None else e.vision_reference_width_px / frame_width_px

    def rw(beta: float) -> float:  # random-walk density [unit/√s]
        return beta if s.bias_model == "random_walk" else beta / np.sqrt(dt)

    def b0(n: NoiseConfig) -> float:  # uniform ±frac σ (std frac σ / √3) plus the turn-on σ
        uniform = n.initial_bias_max_frac * n.noise_std / np.sqrt(3.0)
        return float(np.hypot(uniform, n.turn_on_bias_std)) + 1e-9

    return EkfModel(
        dt_s=dt,
        gravity_m_s2=cfg.vehicle.gravity_m_s2,
        mag_field_W_mG=np.asarray(s.mag_field_W_mG, float),
        gyro_std=k * s.gyro.noise_std,
        accel_std=k * s.accel.noise_std,
        mag_std=s.mag.noise_std,
        gyro_bias_rw=k * rw(s.gyro.bias_drift),
        accel_bias_rw=k * rw(s.accel.bias_drift),
        mag_bias_rw=rw(s.mag.bias_drift),
        gyro_bias0_std=b0(s.gyro),
        accel_bias0_std=b0(s.accel),
        mag_bias0_std=b0(s.mag),
        gps_position_std_m=s.gps.position_std_m,
        gps_velocity_std_m_s=s.gps.velocity_std_m_s,
        vision_position_std_m=w * e.vision_position_std_m,
        vision_attitude_std_rad=w * e.vision_attitude_std_rad,
        vision_reference_rms_px=e.vision_reference_rms_px,
        gate_probability=e.gate_probability,
        initialisation=e.initialisation,
        triad_attitude_std_rad=e.triad_attitude_std_rad,
        use_vision=use_vision,
        use_gps=e.use_gps or not use_vision,
        use_magnetometer=e.use_magnetometer,
        vision_latency_steps=int(round(cfg.vision.latency_ms * 1e-3 / dt)),
    )


def process_noise(model: EkfModel) -> FloatArray:
    """Diagonal (18,) of the discrete process noise ``Q_d`` per step, in error-state order.

    Zero for δp, ``σ_a² Δt²`` for δv [m²/s²], ``σ_g² Δt²`` for δθ [rad²] and ``β² Δt`` for each
    bias random walk (:mod:`pipeline.estimators.ekf`, "Propagation").
    """
    dt = model.dt_s
    return np.concatenate(
        [
            np.zeros(3),
            np.full(3, (model.accel_std * dt) ** 2),
            np.full(3, (model.gyro_std * dt) ** 2),
            np.full(3, model.gyro_bias_rw**2 * dt),
            np.full(3, model.accel_bias_rw**2 * dt),
            np.full(3, model.mag_bias_rw**2 * dt),
        ]
    )


def bias_std(model: EkfModel) -> FloatArray:
    """(9,) initial std of the gyro, accelerometer and magnetometer biases (P0's bias blocks)."""
    return np.repeat([model.gyro_bias0_std, model.accel_bias0_std, model.mag_bias0_std], 3)


def fixed_vision_covariance(model: EkfModel, reproj_rms_px: float) -> FloatArray:
    """Per-axis vision covariance (6, 6) of ``vision_covariance: fixed`` (δp [m²], δθ [rad²]).

    The model's stds scaled up by ``max(1, rms / vision_reference_rms_px)`` with the frame's PnP
    reprojection RMS ``reproj_rms_px`` [px] when finite (:mod:`pipeline.estimators.ekf`,
    "Updates").
    """
    rms = float(reproj_rms_px)
    scale = max(1.0, rms / model.vision_reference_rms_px) if np.isfinite(rms) else 1.0
    return np.diag(
        [(model.vision_position_std_m * scale) ** 2] * 3
        + [(model.vision_attitude_std_rad * scale) ** 2] * 3
    )
