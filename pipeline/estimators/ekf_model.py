"""The constants of our error-state EKF (:mod:`pipeline.estimators.ekf`), and covariances from them.

:class:`EkfModel` holds them and :func:`ekf_model` reads them from a run's config: the IMU,
magnetometer and GPS noise from ``estimators.ekf.datasheet`` (``tuning: datasheet``, the
default: the parts' published figures) or from the run's ``sensors`` section (``tuning:
simulator``: the simulator's own values, as the paper's filter knew them), times
``noise_scale``; the rest from ``estimators.ekf``, with the vision stds scaled from
``vision_reference_width_px`` to the frames' width. From them: the per-step process noise
``Q_d`` (:func:`process_noise`), the initial bias stds of P0 (:func:`bias_std`) and the vision
pose covariance of ``vision_covariance: fixed`` (:func:`fixed_vision_covariance`; the per-frame
``pnp`` one is :func:`pipeline.estimators.vision_input.pnp_pose_covariance`). The equations are
in the docstring of :mod:`pipeline.estimators.ekf`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.config import Config, NoiseConfig
from pipeline.estimators.vision_input import N_CONSIDER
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
    gps_bias_std_m: float  # stationary σ of the Gauss-Markov GPS error [m] (0: white GPS)
    gps_decay: float  # exp(-Δt/τ) of that error per IMU step (1 with white GPS)
    gps_white_std_m: float  # the per-fix white part of a fix's error [m]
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
    reinit_after_rejections: int = 10  # rejected vision poses in a row before a restart
    #: the covariance (4, 4) [px²] of the calibrated intrinsics' error (fx, fy, cx, cy): the
    #: consider states' P0 (:func:`pipeline.estimators.runner.considered_intrinsics`)
    intrinsics_cov_px2: FloatArray = field(default_factory=lambda: np.zeros((4, 4)))
    #: σ of each accelerometer axis' scale-factor error [] (its states' P0; 0: none)
    accel_scale_std: float = 0.0
    #: σ (3,) [m] of the print's curl, sag and lift: the shape consider states' P0
    #: (``estimators.ekf.board_shape_std_m``; zero where the poses are not the board's)
    board_shape_std_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def considers(self) -> bool:
        """Whether the filter carries any run-constant vision error (its consider states)."""
        return considers(self.intrinsics_cov_px2, self.board_shape_std_m)

    @property
    def gps_fix_std_m(self) -> float:
        """σ per axis of one fix's position error, bias and white part together [m]."""
        return float(np.hypot(self.gps_bias_std_m, self.gps_white_std_m))


@dataclass(frozen=True)
class _Figures:
    """The sensor figures of one tuning, before ``noise_scale``."""

    noise: tuple[float, float, float]  # accel, gyro, mag per-sample σ
    rw: tuple[float, float, float]  # bias random-walk densities
    bias0: tuple[float, float, float]  # power-on bias σ
    gps: tuple[float, float, float, float]  # σ, τ, white σ, velocity σ
    accel_scale: float  # σ of the accelerometer's scale factor per axis


def _figures(cfg: Config) -> _Figures:
    """The filter's sensor figures by ``estimators.ekf.tuning`` (module docstring)."""
    if cfg.estimators.ekf.tuning == "datasheet":
        d = cfg.estimators.ekf.datasheet
        g = d.gps
        parts = (d.accel, d.gyro, d.mag)
        return _Figures(
            tuple(p.noise_std for p in parts), tuple(p.bias_rw for p in parts),  # type: ignore[arg-type]
            tuple(p.bias0_std for p in parts),  # type: ignore[arg-type]
            (g.position_std_m, g.correlation_time_s, g.white_position_std_m, g.velocity_std_m_s),
            d.accel.scale_factor_std,
        )  # fmt: skip
    s = cfg.sensors
    dt = cfg.sim.dt_s

    def rw(beta: float) -> float:  # random-walk density [unit/√s]
        return beta if s.bias_model == "random_walk" else beta / np.sqrt(dt)

    def b0(n: NoiseConfig) -> float:  # uniform ±frac σ (std frac σ / √3) plus the turn-on σ
        uniform = n.initial_bias_max_frac * n.noise_std / np.sqrt(3.0)
        return float(np.hypot(uniform, n.turn_on_bias_std))

    sensors = (s.accel, s.gyro, s.mag)
    r = s.gps
    return _Figures(
        tuple(n.noise_std for n in sensors), tuple(rw(n.bias_drift) for n in sensors),  # type: ignore[arg-type]
        tuple(b0(n) for n in sensors),  # type: ignore[arg-type]
        (r.position_std_m, r.correlation_time_s, r.white_position_std_m, r.velocity_std_m_s),
        s.accel.scale_factor_std,
    )  # fmt: skip


def ekf_model(
    cfg: Config, use_vision: bool, frame_width_px: int | None = None,
    intrinsics_cov_px2: FloatArray | None = None,
) -> EkfModel:  # fmt: skip
    """The filter's constants from a run's config (``use_vision=False`` gives ``gps_ekf``).

    ``frame_width_px``: width of the frames the vision poses came from (None: poses not from
    frames, e.g. synthetic ones, whose σ are given in metres and radians).
    ``intrinsics_cov_px2``: the covariance (4, 4) [px²] of the error of the intrinsics the poses
    were solved with (the calibration's; None or zero with the exact K): the consider states'
    P0, with the print's shape σ (``board_shape_std_m``) when the filter takes vision.
    """
    e = cfg.estimators.ekf
    dt = cfg.sim.dt_s
    k = e.noise_scale
    w = 1.0 if frame_width_px is None else e.vision_reference_width_px / frame_width_px
    f = _figures(cfg)
    (a_n, g_n, m_n), (a_rw, g_rw, m_rw), (a_b0, g_b0, m_b0) = f.noise, f.rw, f.bias0
    gps_std, tau, gps_white, gps_vel = f.gps
    correlated = tau > 0.0
    return EkfModel(
        dt_s=dt,
        gravity_m_s2=cfg.vehicle.gravity_m_s2,
        mag_field_W_mG=np.asarray(cfg.sensors.mag_field_W_mG, float),
        gyro_std=k * g_n,
        accel_std=k * a_n,
        mag_std=k * m_n,
        gyro_bias_rw=k * g_rw,
        accel_bias_rw=k * a_rw,
        mag_bias_rw=k * m_rw,
        gyro_bias0_std=k * g_b0 + 1e-9,
        accel_bias0_std=k * a_b0 + 1e-9,
        mag_bias0_std=k * m_b0 + 1e-9,
        gps_bias_std_m=k * gps_std if correlated else 0.0,
        gps_decay=float(np.exp(-dt / tau)) if correlated else 1.0,
        # a correlated receiver's white part, at least 1 mm (a simulator without jitter would
        # leave R's position block zero); a white receiver's whole error
        gps_white_std_m=k
        * (max(gps_white, 1e-3) if correlated else float(np.hypot(gps_std, gps_white))),
        gps_velocity_std_m_s=k * gps_vel,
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
        reinit_after_rejections=e.reinit_after_rejections,
        intrinsics_cov_px2=np.zeros((4, 4))
        if intrinsics_cov_px2 is None
        else np.array(intrinsics_cov_px2, dtype=np.float64).reshape(4, 4),
        accel_scale_std=k * f.accel_scale,
        board_shape_std_m=tuple(e.board_shape_std_m) if use_vision else (0.0, 0.0, 0.0),  # type: ignore[arg-type]
    )


def consider_covariance(
    intrinsics_cov_px2: FloatArray, board_shape_std_m: tuple[float, float, float]
) -> FloatArray:
    """The consider states' covariance (7, 7): the intrinsics' error (4, 4) [px²] and the
    print's shape σ (3,) [m], independent (:data:`pipeline.estimators.vision_input.N_CONSIDER`'s
    order)."""
    C = np.zeros((N_CONSIDER, N_CONSIDER))
    C[:4, :4] = intrinsics_cov_px2
    C[4:, 4:] = np.diag(np.square(board_shape_std_m))
    return C


def considers(
    intrinsics_cov_px2: FloatArray, board_shape_std_m: tuple[float, float, float]
) -> bool:
    """Whether there is a run-constant vision error to consider (the one rule: a vision pose
    then carries its consider Jacobian ``G``)."""
    return bool(np.any(consider_covariance(intrinsics_cov_px2, board_shape_std_m)))


def process_noise(model: EkfModel) -> FloatArray:
    """Diagonal (31,) of the discrete process noise ``Q_d`` per step, in error-state order.

    Zero for δp, ``σ_a² Δt²`` for δv [m²/s²], ``σ_g² Δt²`` for δθ [rad²], ``β² Δt`` for each
    bias random walk, ``σ² (1 - a²)`` for the Gauss-Markov GPS error (``a = exp(-Δt/τ)``, which
    keeps its variance at σ²), zero for the accelerometer's scale factors (constants, estimated)
    and for the consider states (the intrinsics' error and the print's shape: constants,
    considered, not estimated) (:mod:`pipeline.estimators.ekf`, "Propagation").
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
            np.full(3, model.gps_bias_std_m**2 * (1.0 - model.gps_decay**2)),
            np.zeros(3),
            np.zeros(N_CONSIDER),
        ]
    )


def bias_std(model: EkfModel) -> FloatArray:
    """(9,) initial std of the gyro, accelerometer and magnetometer biases (P0's bias blocks)."""
    return np.repeat([model.gyro_bias0_std, model.accel_bias0_std, model.mag_bias0_std], 3)


def initial_covariance(model: EkfModel, nav_std: FloatArray, p_from_gps: bool) -> FloatArray:
    """P0 (31, 31) from the stds of δp, δv, δθ (``nav_std`` (9,)) and the model's biases.

    The GPS error starts at its stationary σ; a position taken from a GPS fix carries that error
    (``δp = -b_gps - white``), hence the covariance ``-σ²`` between them. The accelerometer's
    scale factors start at their datasheet σ, the consider states at
    :func:`consider_covariance`.
    """
    sd = np.concatenate([
        nav_std, bias_std(model), np.full(3, model.gps_bias_std_m),
        np.full(3, model.accel_scale_std),
    ])  # fmt: skip
    n = len(sd)  # the consider states are the last
    P = np.zeros((n + N_CONSIDER, n + N_CONSIDER))
    P[:n, :n] = np.diag(sd**2)
    P[n:, n:] = consider_covariance(model.intrinsics_cov_px2, model.board_shape_std_m)
    if p_from_gps:
        P[0:3, 18:21] = P[18:21, 0:3] = -np.eye(3) * model.gps_bias_std_m**2
    return P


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
