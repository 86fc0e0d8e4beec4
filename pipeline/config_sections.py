"""The sections of the configuration: typed, unit-carrying, range-checked dataclasses.

They carry no defaults (``configs/default.yaml`` is the single source of them); the whole
:class:`pipeline.config.Config`, its loading and its cross-section checks are in
:mod:`pipeline.config`. Ranges are in each field's metadata (:mod:`pipeline.configio`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

POS = {"gt": 0.0}
NONNEG = {"min": 0.0}


@dataclass(frozen=True)
class SimConfig:
    """Simulation clock and set-point."""

    rate_hz: float = field(metadata=POS)  # system frequency f_s (Table I)
    camera_every_n_steps: int = field(metadata={"min": 1})  # N of paper §5 (vision at 10 Hz)
    altitude_m: float = field(metadata=POS)  # hover set-point height above the board
    dynamics_substeps: int = field(metadata={"min": 1})  # RK4 substeps per system step
    max_steps: int = field(metadata={"min": 2})  # longest flight a run may ask for [steps]

    @property
    def dt_s(self) -> float:
        """System step Δt [s]."""
        return 1.0 / self.rate_hz

    @property
    def dt_ns(self) -> int:
        """System step [ns]; must be an integer number of nanoseconds."""
        return int(round(1e9 / self.rate_hz))

    def validate(self) -> None:
        if abs(1e9 / self.rate_hz - round(1e9 / self.rate_hz)) > 1e-6:
            raise ValueError("rate_hz must divide 1 s into whole nanoseconds")


@dataclass(frozen=True)
class VehicleConfig:
    """Gyrofly-UFABC quadrotor (paper Table I) and modelling switches."""

    mass_kg: float = field(metadata=POS)
    arm_length_m: float = field(metadata=POS)  # D, motor to centre of gravity
    arm_thickness_m: float = field(metadata=POS)  # l
    inertia_diag_kg_m2: tuple[float, float, float] = field(metadata=POS)  # J_xx, J_yy, J_zz
    inertia_offdiag_kg_m2: tuple[float, float, float]  # J_xy, J_xz, J_yz
    rotor_inertia_kg_m2: float = field(metadata=NONNEG)  # I_R
    thrust_coeff_N_s2: float = field(metadata=POS)  # K_f: u_i = K_f w_i^2
    torque_coeff_N_m_s2: float = field(metadata=POS)  # K_m: torque_i = K_m w_i^2
    drag_coeff: float = field(metadata=NONNEG)  # C_d
    air_density_kg_m3: float = field(metadata=NONNEG)  # rho
    gravity_m_s2: float = field(metadata=POS)  # G
    motor_force_min_N: float = field(metadata=NONNEG)
    motor_force_max_N: float = field(metadata=POS)
    translational_drag: bool
    rotational_drag: bool
    gyroscopic: bool

    @property
    def inertia_kg_m2(self) -> npt.NDArray[np.float64]:
        """The symmetric 3x3 inertia matrix J [kg m^2] (paper Table I)."""
        jxx, jyy, jzz = self.inertia_diag_kg_m2
        jxy, jxz, jyz = self.inertia_offdiag_kg_m2
        return np.array([[jxx, jxy, jxz], [jxy, jyy, jyz], [jxz, jyz, jzz]])

    def validate(self) -> None:
        eig = np.linalg.eigvalsh(self.inertia_kg_m2)
        if not np.all(eig > 0):
            raise ValueError(
                "inertia_diag_kg_m2 with inertia_offdiag_kg_m2 is not positive definite "
                f"(eigenvalues {', '.join(f'{v:.3g}' for v in eig)} kg m^2)"
            )
        if self.motor_force_max_N <= self.motor_force_min_N:
            raise ValueError("motor_force_max_N must exceed motor_force_min_N")
        if 4 * self.motor_force_max_N <= self.mass_kg * self.gravity_m_s2:
            raise ValueError("4 * motor_force_max_N cannot lift mass_kg * gravity_m_s2")


@dataclass(frozen=True)
class NoiseConfig:
    """White noise plus drifting bias of one three-axis sensor (paper Table II)."""

    noise_std: float = field(metadata=NONNEG)  # per-sample standard deviation, sensor units
    bias_drift: float = field(metadata=NONNEG)  # see SensorsConfig.bias_model for its unit
    initial_bias_max_frac: float = field(metadata=NONNEG)  # |b0| <= frac * noise_std per axis
    turn_on_bias_std: float = field(metadata=NONNEG)  # N(0, σ²) per axis added at power-on
    scale_factor_std: float = field(metadata=NONNEG)  # sensitivity error per axis [fraction]
    cross_axis_std: float = field(metadata=NONNEG)  # each off-diagonal term [fraction]


@dataclass(frozen=True)
class GyroNoiseConfig(NoiseConfig):
    """The gyroscope's errors, and its sensitivity to the specific force."""

    g_sensitivity_std: float = field(metadata=NONNEG)  # each term of G [rad/s per m/s²]


@dataclass(frozen=True)
class GpsConfig:
    """GPS fixes: a Gauss-Markov position error plus white jitter, white velocity errors."""

    rate_hz: float = field(metadata=POS)
    position_std_m: float = field(metadata=NONNEG)  # stationary σ per axis [m]
    correlation_time_s: float = field(metadata=NONNEG)  # τ of the position error; 0: white
    white_position_std_m: float = field(metadata=NONNEG)  # independent per fix [m]
    velocity_std_m_s: float = field(metadata=NONNEG)  # white per fix [m/s]


@dataclass(frozen=True)
class SensorsConfig:
    """Sensor models.

    ``bias_model``: ``random_walk`` (default) adds ``bias_drift * sqrt(dt) * N(0, 1)`` each step,
    so ``bias_drift`` is a random-walk density [unit/√s] (Kalibr's ``*_random_walk``);
    ``per_step`` is the paper's literal reading: ``bias_drift`` [unit] is added to the bias at every
    step along a fixed random sign per axis (a linear ramp).
    """

    bias_model: Literal["random_walk", "per_step"]
    accel: NoiseConfig  # [m s^-2]
    gyro: GyroNoiseConfig  # [rad s^-1]
    mag: NoiseConfig  # [mG]
    mag_field_W_mG: tuple[float, float, float]  # Earth field in the world frame [mG]
    gps: GpsConfig


@dataclass(frozen=True)
class LqrConfig:
    """Weights of the LQR about hover (diagonal Q over the 12 states, R over the 4 forces)."""

    q_position: float = field(metadata=POS)
    q_velocity: float = field(metadata=POS)
    q_angle: float = field(metadata=POS)
    q_rate: float = field(metadata=POS)
    q_yaw: float = field(metadata=POS)
    r_force: float = field(metadata=POS)
    max_position_error_m: float = field(metadata=POS)
    max_velocity_error_m_s: float = field(metadata=POS)


@dataclass(frozen=True)
class ControllerConfig:
    """Which controller flies, and on what.

    ``feedback``: ``truth`` (the exact state, the paper's simulation), ``estimate``: the
    ``gps_ekf`` (IMU + GPS + magnetometer) runs online in the loop and the controller acts on its
    estimate, as on a flight computer (pipeline/flight.py), or ``vision``: the onboard ``ekf``
    also takes the poses of the frames Cycles renders as it flies (``python -m pipeline fly``).
    """

    kind: Literal["classical", "ppo"]
    lqr: LqrConfig
    ppo_policy: str  # path of the exported NumPy policy, relative to the repository root
    feedback: Literal["truth", "estimate", "vision"]
    estimate_init_attitude_std_rad: float = field(metadata=NONNEG)  # online filter's start error
    # the search (feedback: vision): after search_after_s with no pose taken by the onboard
    # filter, the reference climbs search_climb_m and spirals out from the set-point (turns
    # search_spacing_m apart, at search_speed_m_s, out to search_radius_m) until one is;
    # search_spacing_m 0: no search (pipeline.trajectories.search_offset_W)
    search_spacing_m: float = field(default=1.6, metadata=NONNEG)
    search_speed_m_s: float = field(default=1.2, metadata=POS)
    search_after_s: float = field(default=1.0, metadata=NONNEG)
    search_radius_m: float = field(default=4.0, metadata=POS)
    search_climb_m: float = field(default=3.0, metadata=NONNEG)


@dataclass(frozen=True)
class WindConfig:
    """Mean wind plus Dryden turbulence (MIL-F-8785C low-altitude forms; pipeline/wind.py)."""

    mean_W_m_s: tuple[float, float, float]  # mean wind velocity in W (air moving towards +x...)
    # mean_wind: W20 from the mean wind (log profile); light, moderate, severe: 15, 30, 45 kt
    turbulence: Literal["none", "mean_wind", "light", "moderate", "severe"]
    min_airspeed_m_s: float = field(metadata=POS)  # Dryden's V floor (hovering in calm air)


@dataclass(frozen=True)
class MotorConfig:
    """Motor and propeller response between the commanded and the produced force."""

    time_constant_s: float = field(metadata=NONNEG)  # first-order lag τ; 0: instantaneous
    thrust_noise_frac: float = field(metadata=NONNEG)  # white per-step thrust noise, of the force


@dataclass(frozen=True)
class VibrationConfig:
    """Airframe vibration at the rotor frequency, seen by the IMU (0 amplitudes: off)."""

    accel_amplitude_m_s2: float = field(metadata=NONNEG)  # in-plane imbalance, per rotor sum
    gyro_amplitude_rad_s: float = field(metadata=NONNEG)


@dataclass(frozen=True)
class DisturbancesConfig:
    """What the paper's still-air simulation leaves out; each on its own seeded stream."""

    wind: WindConfig
    motors: MotorConfig
    vibration: VibrationConfig


@dataclass(frozen=True)
class PpoConfig:
    """PPO training of the motor-force policy (paper §3; docs/controller.md).

    Episodes start from trajectory ``trajectory``'s initial distribution and are truncated after
    ``episode_s``. The reward per step is ``mean_i exp(-|e| / reward_scales[i]) -
    action_penalty * mean(a^2)`` with ``|e|`` the paper's 12-state error norm and ``a`` the
    normalised action; an episode terminates when a state leaves the safety box.
    """

    trajectory: str  # name in ``trajectories`` whose ranges give the initial distribution
    episode_s: float = field(metadata=POS)
    total_timesteps: int = field(metadata={"min": 1})
    seed: int = field(metadata=NONNEG)
    n_envs: int = field(metadata={"min": 1})
    n_steps: int = field(metadata={"min": 2})  # rollout length per environment
    batch_size: int = field(metadata={"min": 2})
    n_epochs: int = field(metadata={"min": 1})
    learning_rate: float = field(metadata=POS)  # Adam step size until ``lr_decay_start``
    learning_rate_final: float = field(metadata=POS)  # reached at ``lr_decay_end`` (log-linear)
    lr_decay_start: int = field(metadata=NONNEG)  # timesteps
    lr_decay_end: int = field(metadata=NONNEG)  # timesteps; <= start: no decay
    gamma: float = field(metadata={"gt": 0.0, "max": 1.0})
    gae_lambda: float = field(metadata={"min": 0.0, "max": 1.0})
    clip_range: float = field(metadata=POS)
    ent_coef: float = field(metadata=NONNEG)
    vf_coef: float = field(metadata=POS)
    max_grad_norm: float = field(metadata=POS)
    log_std_init: float
    net_arch: tuple[int, ...] = field(metadata={"min": 1})  # hidden widths of actor and critic
    torch_threads: int = field(metadata={"min": 1})
    reward_scales: tuple[float, ...] = field(metadata=POS)  # error-norm scales of the exp terms
    action_penalty: float = field(metadata=NONNEG)
    box_position_m: float = field(metadata=POS)  # safety box about the set-point, per axis
    box_velocity_m_s: float = field(metadata=POS)
    box_angle_rad: float = field(metadata=POS)  # roll and pitch
    box_rate_rad_s: float = field(metadata=POS)
    curriculum_timesteps: int = field(metadata=NONNEG)  # initial ranges grow over these steps
    curriculum_start: float = field(metadata={"gt": 0.0, "max": 1.0})  # from this fraction
    eval_every_timesteps: int = field(metadata={"min": 1})
    eval_episodes: int = field(metadata={"min": 1})
    eval_seed: int = field(metadata=NONNEG)  # validation episodes (never used for training)
    success_norm: float = field(metadata=POS)  # paper: final error norm <= 0.01 ...
    success_fraction: float = field(metadata={"gt": 0.0, "max": 1.0})  # ... in 95% of episodes


@dataclass(frozen=True)
class TrajectoryConfig:
    """One named flight.

    ``hover`` starts at the set-point; ``random`` draws the initial state uniformly in the paper's
    ranges about the set-point (Table IV); ``survey`` flies a smooth lemniscate over the board.
    """

    kind: Literal["hover", "random", "survey"]
    duration_s: float = field(metadata=POS)
    position_range_m: float = field(metadata=NONNEG)
    velocity_range_m_s: float = field(metadata=NONNEG)
    angle_range_rad: float = field(metadata=NONNEG)
    rate_range_rad_s: float = field(metadata=NONNEG)
    survey_amplitude_m: float = field(metadata=NONNEG)
    survey_period_s: float = field(metadata=POS)


@dataclass(frozen=True)
class ConventionalConfig:
    """Conventional MEMS estimator (paper §2). ``triad_gain`` blends the gyro-propagated attitude
    (eq. 10) towards TRIAD on quasi-static steps: 0 = pure gyro integration, 1 = pure TRIAD."""

    triad_gain: float = field(metadata={"min": 0.0, "max": 1.0})
    triad_accel_gate: float = field(metadata=NONNEG)  # relative: use TRIAD if ||a|-g| <= gate g
    accel_sample: Literal["previous", "current"]  # step k-1 → k integrates a_{k-1} or a_k


@dataclass(frozen=True)
class SensorTuning:
    """One three-axis sensor's figures as the filter takes them (per-sample σ, densities)."""

    noise_std: float = field(metadata=POS)  # per sample, sensor units
    bias_rw: float = field(metadata=NONNEG)  # bias random-walk density [unit/√s]
    bias0_std: float = field(metadata=NONNEG)  # σ of the bias at power-on, sensor units


@dataclass(frozen=True)
class AccelTuning(SensorTuning):
    """The accelerometer's figures as the filter takes them: a sensor's, and the σ of each
    axis' scale factor (the filter's ``s_a`` states)."""

    scale_factor_std: float = field(metadata=NONNEG)  # per axis [fraction]


@dataclass(frozen=True)
class GpsTuning:
    """The receiver's figures as the filter takes them (a Gauss-Markov position error)."""

    position_std_m: float = field(metadata=POS)  # stationary σ per axis [m]
    correlation_time_s: float = field(metadata=NONNEG)  # τ; 0: white
    white_position_std_m: float = field(metadata=POS)  # per fix [m] (> 0: R's position part)
    velocity_std_m_s: float = field(metadata=POS)  # per fix [m/s]


@dataclass(frozen=True)
class DatasheetTuning:
    """The filter's own sensor figures (``estimators.ekf.tuning: datasheet``)."""

    accel: AccelTuning  # [m/s²]
    gyro: SensorTuning  # [rad/s]
    mag: SensorTuning  # [mG]
    gps: GpsTuning


@dataclass(frozen=True)
class EkfConfig:
    """Our error-state EKF (``ekf``; ``gps_ekf`` without vision): pipeline/estimators/ekf.py
    (these keys become its constants in pipeline/estimators/ekf_model.py).

    ``tuning`` says where its sensor noise figures come from: ``datasheet`` (default) the
    ``datasheet`` block, a receiver's and an IMU's published figures, never the simulator's
    values; ``simulator`` the run's ``sensors`` section (the paper profile: the paper's filter
    knew its sensors exactly). ``noise_scale`` multiplies every one of them (the tuning table).
    """

    initialisation: Literal["truth", "sensors"]  # truth: p0, v0, q0 as the paper's integrators
    tuning: Literal["datasheet", "simulator"]
    datasheet: DatasheetTuning
    noise_scale: float = field(metadata=POS)  # multiplies every sensor noise figure
    triad_attitude_std_rad: float = field(metadata=POS)  # P0 of a TRIAD start (covers a tilt)
    converged_position_m: float = field(metadata=POS)  # "time to converge" threshold
    vision_position_std_m: float = field(metadata=POS)  # per axis, at the reference RMS
    vision_attitude_std_rad: float = field(metadata=POS)  # per axis, at the reference RMS
    vision_reference_rms_px: float = field(metadata=POS)  # larger reprojection RMS scales σ up
    vision_reference_width_px: int = field(metadata={"min": 1})  # σ hold at this frame width
    vision_covariance: Literal["pnp", "fixed"]  # pnp: σ_px² (JᵀJ)⁻¹ of the frame's corners
    vision_model_position_std_m: float = field(metadata=NONNEG)  # added to pnp (model error)
    vision_model_attitude_std_rad: float = field(metadata=NONNEG)  # added to pnp (model error)
    vision_scale_std: float = field(metadata=NONNEG)  # the detector's image-scale bias (relative)
    board_shape_std_m: tuple[float, float, float] = field(metadata=NONNEG)  # curl, sag, lift σ
    gate_probability: float = field(metadata={"gt": 0.0, "max": 1.0})  # χ² gate; 1 disables
    reinit_after_rejections: int = field(metadata={"min": 1})  # consecutive rejected poses
    use_magnetometer: bool
    use_gps: bool  # GPS in ``ekf`` too (``gps_ekf`` always uses it)


@dataclass(frozen=True)
class SyntheticVisionConfig:
    """Vision poses made from ground truth plus noise (``evaluate --vision synthetic``)."""

    position_std_m: float = field(metadata=NONNEG)  # per axis, at the reference distance
    attitude_std_rad: float = field(metadata=NONNEG)  # per axis, at the reference distance
    reference_distance_m: float = field(metadata=POS)  # σ grow linearly with camera distance
    image_margin_px: float = field(metadata=NONNEG)  # found iff every corner is this far inside
    # σ of the calibrated intrinsics' error (fx, fy, cx, cy) [px] at 1920 px wide, drawn once per
    # run (stream calibration_error) and seen through every pose; the ekf considers it
    calibration_std_px: tuple[float, float, float, float] = field(metadata=NONNEG)


@dataclass(frozen=True)
class EvaluationConfig:
    """Scoring (pipeline/metrics.py) and the ``paper`` reproduction."""

    rpe_delta_s: float = field(metadata=POS)  # relative pose error over this interval
    nees_confidence: float = field(metadata={"gt": 0.0, "lt": 1.0})  # two-sided χ² interval
    contact_sheet_frames: int = field(metadata={"min": 1})
    paper_hover_episodes: int = field(metadata={"min": 1})  # seeds 0..n-1, Table III
    paper_random_episodes: int = field(metadata={"min": 1})  # seeds 0..n-1, Table IV


@dataclass(frozen=True)
class EstimatorsConfig:
    conventional: ConventionalConfig
    ekf: EkfConfig
    synthetic_vision: SyntheticVisionConfig
    evaluation: EvaluationConfig


@dataclass(frozen=True)
class CalibrationConfig:
    """Calibration views (paper §4: 70 images of the board in slightly different poses).

    Camera poses are drawn with seed ``seed``: distance to an aim point uniform in
    ``distance_m``; optical axis tilted from the vertical uniformly in ``tilt_deg`` towards a
    uniform azimuth; aim point within ±``target_jitter_m`` of the board centre; image roll about
    the optical axis uniform in ±``roll_deg``; every inner corner at least ``margin_frac`` of the
    image width inside the frame.
    """

    n_images: int = field(metadata={"min": 4})
    seed: int = field(metadata=NONNEG)
    distance_m: tuple[float, float] = field(metadata=POS)
    tilt_deg: tuple[float, float] = field(metadata={"min": 0.0, "max": 80.0})
    roll_deg: float = field(metadata={"min": 0.0, "max": 180.0})
    target_jitter_m: float = field(metadata=NONNEG)
    margin_frac: float = field(metadata={"min": 0.0, "max": 0.4})
    distortion: Literal["fixed_zero", "free"]  # the fit detection uses (paper: fixed_zero)
    target_std_m: float = field(metadata=NONNEG)  # σ of the printed target's corners, in-plane

    def validate(self) -> None:
        if self.distance_m[0] > self.distance_m[1] or self.tilt_deg[0] > self.tilt_deg[1]:
            raise ValueError("distance_m and tilt_deg must be [min, max] ranges")


@dataclass(frozen=True)
class VisionConfig:
    """Bounded-time chessboard detection and PnP (``pipeline.vision``; docs/vision.md)."""

    budget_ms: float = field(metadata=POS)  # no new stage starts past this work [WORK_MS ms]
    search_width_px: int = field(metadata={"min": 64})  # width of the downscaled full search
    target_square_px: float = field(metadata=POS)  # square size at the working scale, with prior
    roi_margin_frac: float = field(metadata=NONNEG)  # predicted footprint grown by this fraction
    min_contrast: float = field(metadata=POS)  # grey levels (8-bit): contrast gate, X-corner ring
    min_xcorners_frac: float = field(metadata={"gt": 0.0, "max": 1.0})  # of the inner corners
    prior_max_age_s: float = field(metadata=NONNEG)  # a detection this recent predicts the next
    pnp_method: Literal["ippe", "iterative", "sqpnp"]
    reproj_max_px: float = field(metadata=POS)  # reject a pose above this RMS [px]
    ambiguity_ratio: float = field(metadata={"min": 1.0})  # planar twins this close: use prior
    # PnP drops the corners whose residual exceeds max(outlier_min_px, outlier_ratio x the
    # median) and solves again (pipeline.vision.pnp.outliers): a leaf over a corner
    outlier_min_px: float = field(metadata=POS)
    outlier_ratio: float = field(metadata={"min": 1.0})
    latency_ms: float = field(metadata=NONNEG)  # exposure → pose at the estimator [ms]
    calibration: CalibrationConfig
    subpix_blur_px: float = field(default=1.5, metadata={"min": 0.0, "max": 5.0})  # refiner σ
    # the corners' last refinement: ``edges``, cv2.cornerSubPix checked by the crossing of each
    # corner's two edges located robustly along their arms (pipeline.vision.edges: a shadow's
    # edge does not pull it), cornerSubPix's corner kept where the two agree within
    # ``edges_tolerance_px`` (0: the crossing always, the default since 2026-12-25); ``subpix``,
    # cv2.cornerSubPix alone (every result before b168cf2, 2026-12-24)
    corner_refiner: Literal["edges", "subpix"] = "edges"
    edges_tolerance_px: float = field(default=0.0, metadata=NONNEG)
