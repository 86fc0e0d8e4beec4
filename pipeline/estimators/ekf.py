"""Our estimator: an error-state extended Kalman filter fusing the IMU with vision, GPS and compass.

``ekf`` uses vision poses (and GPS and magnetometer when configured); ``gps_ekf`` is the same
filter without vision — what an autopilot does without a landmark.

This module holds the filter: its initialisation, its measurement models and one step
(:class:`Ekf`) and the run over a log with the vision latency (:func:`run_ekf`); the onboard
filter's steady-state start is in :mod:`pipeline.estimators.ekf_steady`. The constants and the
covariances they set (``Q_d``, P0's bias blocks, the fixed vision covariance) are in
:mod:`pipeline.estimators.ekf_model`; the state, the propagation with its Jacobian and the gated
Joseph update in :mod:`pipeline.estimators.ekf_state`.

State
-----
Nominal state ``x = (p_W [m], v_W [m/s], q_WB (wxyz), b_g [rad/s], b_a [m/s²], b_m [mG], b_gps_W
[m], s_a [])`` and a 31-dimensional error state ``δx = (δp, δv, δθ, δb_g, δb_a, δb_m, δb_gps,
δs_a, δk, β)`` with the attitude error in the body frame, ``q_true = q ⊗ Exp(δθ)`` (Solà,
"Quaternion kinematics for the error-state Kalman filter", 2017, §5 and §7). The magnetometer
bias is a state because after 30 s its random walk (0.8 mG) exceeds what 3000 compass samples
average down to (15 mG / √3000 ≈ 0.3 mG). ``b_gps`` is the receiver's slowly wandering position
error (a first-order Gauss-Markov process of σ and τ from the tuning; with a white GPS, τ = 0,
it stays zero with zero variance). ``s_a`` is the accelerometer's scale-factor error per axis (a
sensitivity tolerance, ``a_m = (1 + s_a) a + b_a``; P0 the datasheet's σ, constant): in a hover
it reads as a bias, but a climb or a brake on GPS alone turns 1 % of the thrust's change into a
velocity error that the bias cannot hold (docs/estimators.md "The honest filter"). ``δk = (δf_x,
δf_y, δc_x, δc_y)`` [px] is the error of the calibrated intrinsics the vision poses were solved
with: one constant for the whole run, which a filter taking each pose's error as independent
would average away. It is a *consider* (Schmidt) state: P0 from the calibration's σ, measured
through ``G = ∂pose/∂k``, never updated (its gain rows are zero), so it widens the pose
covariance by what the calibration cannot know and keeps the correlation between frames
(docs/estimators.md "The calibration's error"). ``β = (curl, sag, lift)`` [m] is the print's
shape in the filter's model of it (:func:`pipeline.estimators.vision_input.board_shape_modes`):
PnP fits the printed plane, so a sheet lying curled on the ground moves every pose of a hover by
the same millimetres. It is considered as δk is, P0 ``diag(estimators.ekf.board_shape_std_m²)``,
measured through ``G_β`` (docs/estimators.md "The print's shape").

Propagation (every IMU step Δt, from step k-1 to k)
---------------------------------------------------
    ω = ½(ω_{k-1} + ω_k) - b_g,       a = (a_{k-1} - b_a) / (1 + s_a)  (per axis)
(the rate changes smoothly over a step: trapezoid; the motor forces are held from t_{k-1}, so
the specific force stamped k-1 is the one that acts over the step)
    q_k = q ⊗ Exp(ω Δt),              a_W = R(q ⊗ Exp(ω Δt/2)) a + g_W,   g_W = (0, 0, -g)
    p_k = p + v Δt + ½ a_W Δt²,       v_k = v + a_W Δt
    P_k = Φ P Φᵀ + Q_d,               Φ = I + F Δt + ½ (F Δt)²
with the error dynamics ``δṗ = δv``, ``δv̇ = -R [a]× δθ - R δb_a - R diag(a) δs_a``,
``δθ̇ = -[ω]× δθ - δb_g``, random-walk biases, ``δḃ_gps = -δb_gps / τ`` (``Φ = exp(-Δt/τ)``)
and constant ``δs_a``, ``δk``, ``β``.
``Q_d`` holds ``σ_a² Δt²`` (velocity), ``σ_g² Δt²`` (attitude) — σ the
per-sample white-noise std of Table II, i.e. the density times √rate — and ``β² Δt`` for each
bias random walk β [unit/√s]. Under the paper's literal ``per_step`` bias model the bias ramps
by β every step; the filter then models it as a random walk of β per step (``β²`` per step),
which covers the ramp only while the measurements keep the bias observable.

Updates (after propagation to the step a measurement is stamped with; Joseph form)
----------------------------------------------------------------------------------
- **Vision** (``vision/poses.csv``, found frames): ``z = (p_WB, q_WB)``, residual
  ``(p_z - p, Log(q⁻¹ ⊗ q_z))``, ``H = [I 0 0 …; 0 0 I …]``. Covariance: per frame when given
  (``estimators.ekf.vision_covariance: pnp``: the first-order PnP covariance
  ``σ_px² (JᵀJ)⁻¹`` of the frame's corners, see
  :func:`pipeline.estimators.vision_input.pnp_pose_covariance`), else per-axis std from
  ``estimators.ekf.vision_*_std`` (at ``vision_reference_width_px``, scaled by
  ``reference width / frame width``: angles per pixel grow as frames shrink), scaled up by
  ``max(1, rms / vision_reference_rms_px)`` with the frame's PnP reprojection RMS when known.
- **Vision**, continued: ``H_c = G`` (the frame's ``∂pose/∂(δk, β)``) on the consider states.
- **GPS**: position ``p + b_gps`` and velocity; R holds the white part of the tuning's figures
  (the Gauss-Markov part is the state ``b_gps``).
- **Magnetometer** (every step): ``h = R(q)ᵀ m_W + b_m``, ``H_θ = [R(q)ᵀ m_W]×``, ``H_bm = I``;
  it informs yaw (and tilt a little) in both filters.
- **Outlier gate**: a measurement whose squared Mahalanobis distance ``rᵀ S⁻¹ r`` exceeds the
  χ² quantile ``gate_probability`` for its dimension is rejected and counted (1 disables).

After each update the error is injected into the nominal state and reset, with the attitude
block of the reset Jacobian ``I - ½[δθ]×`` applied to P.

Initialisation (``estimators.ekf.initialisation``)
--------------------------------------------------
``sensors`` (default, a cold start): q0 from the vision pose at t = 0 if found, else TRIAD; p0
from that vision pose, else the GPS fix at t = 0; v0 from GPS; stds of the source (the frame's
PnP covariance for a vision pose, ``triad_attitude_std_rad`` for TRIAD, which reads the thrust
direction as "up" and so misses the tilt of a manoeuvre; a GPS position carries the receiver's
error ``b_gps``, correlated with it). Every later vision pose is gated, the first too; after
``reinit_after_rejections`` rejections in a row the pose restarts from the latest vision pose
(:func:`reinitialise`), so a wrong first pose (the planar twin) cannot lock out the right ones.
``truth`` (the paper profile): the true p0, v0, q0 with a 1 mm / 1 mm/s / 1 mrad std — the start
of the paper's integrators. Biases start at zero with the tuning's power-on σ (``tuning:
simulator``: the sensor model's initial bias, uniform in ±frac σ, std frac σ / √3, combined with
the turn-on bias σ).
No update is applied at t = 0.

The same :class:`Ekf` runs offline (:func:`run_ekf`) and onboard inside the simulation loop
(``controller.feedback: estimate``, :mod:`pipeline.flight`).
"""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass

import numpy as np

from pipeline.estimators.common import Estimate, SensorLog
from pipeline.estimators.conventional import triad
from pipeline.estimators.ekf_model import (
    EkfModel,
    fixed_vision_covariance,
    initial_covariance,
    process_noise,
)
from pipeline.estimators.ekf_state import (
    BM,
    CONSIDER,
    GP,
    N_ERR,
    P_,
    POSE,
    TH,
    V_,
    NominalState,
    attitude_residual,
    propagate,
    update,
)
from pipeline.estimators.hybrid import frame_steps
from pipeline.estimators.vision_input import VisionPoses
from pipeline.geometry import FloatArray, quat_normalize, quat_to_rotmat, rotmat_to_quat, skew
from pipeline.metrics import chi2_ppf


@dataclass(frozen=True)
class EkfResult:
    """A filter run: the estimate, its covariance and what happened to the measurements."""

    estimate: Estimate
    P: FloatArray  # (N, 31, 31) error-state covariance after the step's updates
    b_g: FloatArray  # (N, 3) estimated gyro bias [rad/s]
    b_a: FloatArray  # (N, 3) estimated accelerometer bias [m/s²]
    b_m: FloatArray  # (N, 3) estimated magnetometer bias [mG]
    n_vision_used: int
    n_vision_rejected: int
    n_gps_used: int
    n_gps_rejected: int
    n_mag_rejected: int
    n_vision_reinits: int = 0


def initial_state(
    model: EkfModel,
    log: SensorLog,
    truth0: tuple[FloatArray, FloatArray, FloatArray],
    vision0: VisionMeasurement | None = None,
) -> tuple[NominalState, FloatArray]:
    """Initial nominal state and covariance (see the module docstring, "Initialisation").

    ``vision0``: the vision pose at t = 0 as the filter takes it (its own covariance and
    consider Jacobian), if any. A cold start takes it when it passes the χ² gate against the
    TRIAD and GPS prior, else starts from the prior.
    """
    z3 = np.zeros(3)
    sd_p, sd_v, sd_th = model.truth_init_std
    if model.initialisation == "truth":
        p0, v0, q0 = (np.asarray(a, float) for a in truth0)
        nav = np.concatenate([np.full(3, sd_p), np.full(3, sd_v), np.full(3, sd_th)])
        return NominalState(p0, v0, quat_normalize(q0), z3, z3, z3, z3), initial_covariance(
            model, nav, False
        )
    t0 = log.timestamps_ns[0]
    has_gps0 = len(log.gps_timestamps_ns) > 0 and log.gps_timestamps_ns[0] == t0
    v0, sd_v = (log.gps_v_W[0].copy(), model.gps_velocity_std_m_s) if has_gps0 else (z3, 5.0)
    R0 = triad(log.accel_B[0], log.mag_B[0], np.array([0.0, 0.0, 1.0]), model.mag_field_W_mG)
    p0, sd_p = (log.gps_p_W[0].copy(), model.gps_fix_std_m) if has_gps0 else (z3, 10.0)
    nav = np.concatenate(
        [np.full(3, sd_p), np.full(3, sd_v), np.full(3, model.triad_attitude_std_rad)]
    )
    x = NominalState(p0, v0, quat_normalize(rotmat_to_quat(R0)), z3, z3, z3, z3)
    P = initial_covariance(model, nav, has_gps0)
    if vision0 is None:
        return x, P
    # the pose at t = 0, gated against the prior (a pose metres or radians from what the IMU,
    # compass and GPS say is not taken); then its own covariance, as a re-initialisation
    S = P[np.ix_(POSE, POSE)] + vision0.cov
    if vision0.consider_jac is not None:
        S = S + vision0.consider_jac @ P[CONSIDER, CONSIDER] @ vision0.consider_jac.T
    r = np.concatenate([vision0.p_WB - x.p_W, attitude_residual(x.q_WB, vision0.q_WB)])
    if float(r @ np.linalg.solve(S, r)) > _gate(model, 6):
        return x, P
    return reinitialise(model, x, P, vision0, velocity_std_m_s=sd_v)


def _gate(model: EkfModel, dof: int) -> float:
    if model.gate_probability >= 1.0:
        return float("inf")
    return chi2_ppf(model.gate_probability, dof)


@dataclass(frozen=True)
class StepMeasurements:
    """What reaches the filter at one IMU step k > 0 (the propagation's samples and updates)."""

    gyro_prev_B: FloatArray  # (3,) sample k-1 [rad/s]
    gyro_B: FloatArray  # (3,) sample k [rad/s]
    accel_prev_B: FloatArray  # (3,) sample k-1 [m/s²]: the force that acts over k-1 → k
    mag_B: FloatArray | None  # (3,) sample k [mG]
    gps: tuple[FloatArray, FloatArray] | None = None  # (p_W [m], v_W [m/s]) stamped k
    vision: VisionMeasurement | None = None


@dataclass(frozen=True)
class VisionMeasurement:
    """One vision pose as the filter takes it."""

    p_WB: FloatArray  # (3,) [m]
    q_WB: FloatArray  # (4,) wxyz
    cov: FloatArray  # (6, 6) its noise (δp [m], δθ [rad])
    #: (6, 7) ∂pose/∂(f_x, f_y, c_x, c_y [px], curl, sag, lift [m]): the consider states' H
    consider_jac: FloatArray | None = None


@dataclass
class UpdateCounts:
    """How many measurements the filter used and rejected (mutable tallies of one run)."""

    vision_used: int = 0
    vision_rejected: int = 0
    gps_used: int = 0
    gps_rejected: int = 0
    mag_rejected: int = 0
    vision_rejected_in_a_row: int = 0
    vision_reinits: int = 0


class Ekf:
    """The filter's fixed matrices, and one step of it (:meth:`step`), online or offline.

    The state lives outside (``x``, ``P``), so the same object runs a whole log
    (:func:`run_ekf`) or a step at a time inside the simulation loop (:mod:`pipeline.flight`).
    """

    def __init__(self, model: EkfModel) -> None:
        self.model = model
        self.g3, self.g6 = _gate(model, 3), _gate(model, 6)
        self.q_diag = process_noise(model)
        self.H_vis = np.zeros((6, N_ERR))
        self.H_vis[0:3, P_] = np.eye(3)
        self.H_vis[3:6, TH] = np.eye(3)
        self.H_gps = np.zeros((6, N_ERR))
        self.H_gps[0:3, P_] = np.eye(3)
        self.H_gps[0:3, GP] = np.eye(3)  # a fix is p + b_gps + white
        self.H_gps[3:6, V_] = np.eye(3)
        self.R_gps = np.diag([model.gps_white_std_m**2] * 3 + [model.gps_velocity_std_m_s**2] * 3)
        self.R_mag = np.eye(3) * model.mag_std**2
        self.H_mag = np.zeros((3, N_ERR))
        self.H_mag[:, BM] = np.eye(3)

    def step(
        self, x: NominalState, P: FloatArray, z: StepMeasurements, counts: UpdateCounts
    ) -> tuple[NominalState, FloatArray]:
        """Propagate from step k-1 to k, then apply the step's magnetometer, GPS and vision."""
        x, P = self.predict_and_aid(x, P, z, counts)
        return self.update_vision(x, P, z.vision, counts)

    def predict_and_aid(
        self, x: NominalState, P: FloatArray, z: StepMeasurements, counts: UpdateCounts | None
    ) -> tuple[NominalState, FloatArray]:
        """Propagate from step k-1 to k and apply the step's magnetometer and GPS (not vision).

        ``counts`` None: a replay (:func:`run_ekf` with latency), whose updates are not counted.
        """
        model = self.model
        tally = counts if counts is not None else UpdateCounts()
        gyro = 0.5 * (z.gyro_prev_B + z.gyro_B)
        x, P = propagate(model, x, P, gyro, z.accel_prev_B, self.q_diag)
        if model.use_magnetometer and z.mag_B is not None:
            m_B = quat_to_rotmat(x.q_WB).T @ model.mag_field_W_mG
            self.H_mag[:, TH] = skew(m_B)
            r = z.mag_B - (m_B + x.b_m)
            x, P, ok = update(x, P, r, self.H_mag, self.R_mag, self.g3)
            tally.mag_rejected += not ok
        if model.use_gps and z.gps is not None:
            r = np.concatenate([z.gps[0] - x.p_W - x.b_gps_W, z.gps[1] - x.v_W])
            x, P, ok = update(x, P, r, self.H_gps, self.R_gps, self.g6)
            tally.gps_used += ok
            tally.gps_rejected += not ok
        return x, P

    def update_vision(
        self, x: NominalState, P: FloatArray, vision: VisionMeasurement | None,
        counts: UpdateCounts,
    ) -> tuple[NominalState, FloatArray]:  # fmt: skip
        """Apply one vision pose stamped at the state's step (None: none).

        Every pose is gated, the first of a cold start too (against the TRIAD and GPS prior,
        whose σ admit a true pose but not one metres or radians away). After
        ``reinit_after_rejections`` rejected poses in a row the filter starts its pose again
        from the latest one (:func:`reinitialise`): a wrong first pose (PnP's planar twin) or a
        drift past the gate cannot lock out every right pose.
        """
        model = self.model
        if not model.use_vision or vision is None:
            return x, P
        H = self.H_vis
        H[:, CONSIDER] = 0.0 if vision.consider_jac is None else vision.consider_jac
        r = np.concatenate([vision.p_WB - x.p_W, attitude_residual(x.q_WB, vision.q_WB)])
        x, P, ok = update(x, P, r, H, vision.cov, self.g6)
        counts.vision_used += ok
        counts.vision_rejected += not ok
        counts.vision_rejected_in_a_row = 0 if ok else counts.vision_rejected_in_a_row + 1
        if counts.vision_rejected_in_a_row >= model.reinit_after_rejections:
            x, P = reinitialise(model, x, P, vision)
            counts.vision_reinits += 1
            counts.vision_rejected_in_a_row = 0
        return x, P


#: σ of the velocity after a re-initialisation [m/s]: a filter that followed a wrong pose has
#: integrated its wrong tilt into v, metres per second within a second
REINIT_VELOCITY_STD_M_S = 5.0


def reinitialise(
    model: EkfModel, x: NominalState, P: FloatArray, vision: VisionMeasurement,
    velocity_std_m_s: float = REINIT_VELOCITY_STD_M_S,
) -> tuple[NominalState, FloatArray]:  # fmt: skip
    """The filter restarted from a vision pose: p, q from it with its own covariance, the
    velocity kept at σ ``velocity_std_m_s`` (default :data:`REINIT_VELOCITY_STD_M_S`: GPS
    corrects it), the IMU and compass biases kept at their power-on σ, every correlation
    dropped; the receiver's error and the consider states (the calibration's error, the print's
    shape) keep their covariance (the pose carries the latter through ``G``). Also the cold
    start from the vision pose at t = 0."""
    nav = np.concatenate([
        np.zeros(3), np.full(3, velocity_std_m_s), np.zeros(3),
    ])  # fmt: skip
    P_new = initial_covariance(model, nav, False)
    P_new[GP, GP] = P[GP, GP]
    C = CONSIDER
    P_new[C, C] = P[C, C]
    idx = POSE  # δp, δθ
    P_new[np.ix_(idx, idx)] = vision.cov
    if vision.consider_jac is not None:  # the pose carries the run's constant errors:
        # z = x + G c + n, so the restarted pose's error is -G c - n (c = δk, β)
        PC = vision.consider_jac @ P[C, C]
        P_new[idx, C] = -PC
        P_new[C, idx] = -PC.T
        P_new[np.ix_(idx, idx)] += PC @ vision.consider_jac.T
    x = dataclasses.replace(x, p_W=vision.p_WB.copy(), q_WB=quat_normalize(vision.q_WB))
    return x, P_new


def vision_measurement(
    model: EkfModel, vision: VisionPoses, i: int, vision_cov: FloatArray | None,
    vision_consider_jac: FloatArray | None,
) -> VisionMeasurement:  # fmt: skip
    """Frame ``i``'s pose as the filter takes it: its covariance (else the model's fixed σ) and
    its consider Jacobian (else none)."""
    cov = (
        vision_cov[i] if vision_cov is not None
        else fixed_vision_covariance(model, vision.reproj_rms_px[i])
    )  # fmt: skip
    G = None if vision_consider_jac is None else vision_consider_jac[i]
    return VisionMeasurement(vision.p_WB[i], vision.q_WB[i], cov, G)


def step_delayed(
    ekf: Ekf,
    history: deque[tuple[int, NominalState, FloatArray, StepMeasurements]],
    k: int, x: NominalState, P: FloatArray, z: StepMeasurements, counts: UpdateCounts,
) -> tuple[NominalState, FloatArray]:  # fmt: skip
    """Step k of a filter whose vision poses arrive ``L = vision_latency_steps`` late.

    The step's IMU, magnetometer and GPS are applied at once; the state before vision is kept
    for the last L + 1 steps. The vision pose stamped k - L arrives now: the filter goes back to
    the kept state of step k - L, applies it there, and re-propagates through the kept inputs of
    steps k - L + 1 … k (a buffer and re-propagation), so from step k on the estimate is the
    undelayed filter's, bit for bit; between the stamp and the arrival it is what the filter
    could know. Replayed magnetometer and GPS updates are not counted again.
    """
    x, P = ekf.predict_and_aid(x, P, z, counts)
    history.append((k, x, P, z))
    L = ekf.model.vision_latency_steps
    stamped, xs, Ps, zs = history[0]
    if stamped != k - L or zs.vision is None:
        return x, P
    xs, Ps = ekf.update_vision(xs, Ps, zs.vision, counts)
    for i in range(1, len(history)):
        ki, _, _, zi = history[i]
        xs, Ps = ekf.predict_and_aid(xs, Ps, zi, None)
        history[i] = (ki, xs, Ps, zi)  # later arrivals replay from the corrected states
    return xs, Ps


def run_ekf(
    model: EkfModel,
    log: SensorLog,
    vision: VisionPoses | None,
    p0_W: FloatArray,
    v0_W: FloatArray,
    q0_WB: FloatArray,
    vision_cov: FloatArray | None = None,
    initial: tuple[NominalState, FloatArray] | None = None,
    vision_consider_jac: FloatArray | None = None,
) -> EkfResult:
    """Run the filter over a whole sensor log.

    Parameters
    ----------
    vision : VisionPoses or None
        Per-frame vision poses (ignored when ``model.use_vision`` is false).
    vision_cov : (F, 6, 6), optional
        Per-frame covariance of the vision pose error (δp [m], δθ [rad]); else the model's σ.
    vision_consider_jac : (F, 6, 7), optional
        Per-frame ``∂pose/∂(δk, β)`` of the intrinsics' error and the print's shape (the
        consider states' measurement Jacobian,
        :func:`pipeline.estimators.vision_input.pnp_pose_jacobians`); else none considered.
    p0_W, v0_W, q0_WB : (3,), (3,), (4,)
        The true initial state, used only with ``initialisation: truth``.
    initial : (NominalState, (31, 31)), optional
        Start from this state and covariance instead (the onboard filter's start, to replay
        it); a pose stamped at the first step is then an update, not the start.

    Returns
    -------
    EkfResult
        Estimate on the IMU clock, with the covariance after each step's updates.
    """
    n = len(log.timestamps_ns)
    if initial is None:
        vis0 = None
        if model.use_vision and vision is not None and len(vision.timestamps_ns):
            if vision.found[0] and vision.timestamps_ns[0] == log.timestamps_ns[0]:
                vis0 = vision_measurement(model, vision, 0, vision_cov, vision_consider_jac)
        x, P = initial_state(model, log, (p0_W, v0_W, q0_WB), vis0)
    else:
        x, P = initial
    vis_at = np.full(n, -1, dtype=np.int64)
    if model.use_vision and vision is not None:
        steps = frame_steps(log.timestamps_ns, vision.timestamps_ns)
        vis_at[steps[vision.found]] = np.flatnonzero(vision.found)
    gps_at = np.full(n, -1, dtype=np.int64)
    if model.use_gps and len(log.gps_timestamps_ns):
        gps_at[frame_steps(log.timestamps_ns, log.gps_timestamps_ns)] = np.arange(
            len(log.gps_timestamps_ns)
        )
    ekf = Ekf(model)
    counts = UpdateCounts()
    lag = model.vision_latency_steps
    history: deque[tuple[int, NominalState, FloatArray, StepMeasurements]] = deque(maxlen=lag + 1)
    if initial is not None and vis_at[0] >= 0 and vision is not None:  # a pose at the start:
        first = vision_measurement(model, vision, int(vis_at[0]), vision_cov, vision_consider_jac)
        z0 = StepMeasurements(np.zeros(3), np.zeros(3), np.zeros(3), None, None, first)
        x, P = ekf.update_vision(x, P, first, counts) if lag == 0 else (x, P)
        history.extend([(0, x, P, z0)] if lag else [])  # applied L steps later, at its stamp
    out_p = np.empty((n, 3))
    out_v = np.empty((n, 3))
    out_q = np.empty((n, 4))
    out_b = np.empty((n, 9))
    out_P = np.empty((n, N_ERR, N_ERR))
    for k in range(n):
        if k > 0:
            j, i = gps_at[k], vis_at[k]
            vis = None
            if i >= 0 and vision is not None:
                vis = vision_measurement(model, vision, int(i), vision_cov, vision_consider_jac)
            z = StepMeasurements(
                log.gyro_B[k - 1], log.gyro_B[k], log.accel_B[k - 1], log.mag_B[k],
                (log.gps_p_W[j], log.gps_v_W[j]) if j >= 0 else None, vis,
            )  # fmt: skip
            if lag == 0:
                x, P = ekf.step(x, P, z, counts)
            else:
                x, P = step_delayed(ekf, history, k, x, P, z, counts)
        out_p[k], out_v[k], out_q[k] = x.p_W, x.v_W, x.q_WB
        out_b[k] = np.concatenate([x.b_g, x.b_a, x.b_m])
        out_P[k] = P
    est = Estimate(log.timestamps_ns.copy(), out_p, out_q, out_v)
    return EkfResult(
        est, out_P, out_b[:, 0:3], out_b[:, 3:6], out_b[:, 6:9], counts.vision_used,
        counts.vision_rejected, counts.gps_used, counts.gps_rejected, counts.mag_rejected,
        counts.vision_reinits,
    )  # fmt: skip
