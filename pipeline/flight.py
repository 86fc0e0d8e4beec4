"""The simulation loop: a controller flies a trajectory; the sensors sample the flight (pure).

Every step k: the wind and the sensors' noise are drawn for the whole flight beforehand (each on
its own stream, :mod:`pipeline.seeds`); the gyroscope, magnetometer and GPS sample the true state
at t_k; with ``controller.feedback: estimate`` the onboard ``gps_ekf`` takes those samples (and
the accelerometer sample of step k-1) and the controller acts on its estimate, with ``vision``
the onboard ``ekf`` takes the camera's poses as well (below), otherwise it acts on the true
state; the commanded forces pass the motor model (:mod:`pipeline.motors`); the
accelerometer samples the specific force of the forces applied from t_k; the dynamics advance
under those forces and the wind (:mod:`pipeline.wind`).

Onboard filter: it is :class:`pipeline.estimators.ekf.Ekf` without vision (the offline
``gps_ekf``), started as a filter that has run since before take-off: its covariance is the
level-hover steady state at the start's heading
(:func:`~pipeline.estimators.ekf_steady.steady_state_covariance`), its attitude std floored at
``controller.estimate_init_attitude_std_rad`` (rows and columns rescaled, so the floored P0 is
no longer exactly a steady state, but the start is consistent with it), and its initial error is
one draw from that P0 (stream ``onboard_estimator``), biases included; the start's tilt and
velocity (a random start) are not in the steady state. The controller gets the estimated
position, velocity and attitude and the gyro rate minus the estimated bias. Replaying the saved
start through :func:`~pipeline.estimators.ekf.run_ekf` on the run's files gives the same
estimate (a test says so).

Vision in the loop (``controller.feedback: vision``): the onboard filter is the ``ekf`` with
vision, started as above (its calibration's consider states at the calibration's σ), and its
poses arrive through a :class:`VisionLink` the caller provides (the ``fly`` stage,
:mod:`pipeline.stages.fly`, renders, develops and detects each frame). Frame j, stamped at step
s_j, is exposed until ``s_j + ready_steps - 1`` (its exposure and read-out keys,
:func:`frame_ready_steps`); at the start of step ``s_j + ready_steps`` every row of the flight
before it is final, the link measures the frame from :meth:`Flight.head` of those rows, and the
pose joins the filter's buffer at its stamp: it is applied at step ``s_j + L`` (``L =
vision_latency_steps`` ≥ ``ready_steps``, a config rule) by the delayed update
(:func:`~pipeline.estimators.ekf.step_delayed`), so the controller flies on what the filter
could know. A frame without a board is no update: the filter goes on with the IMU, compass
and GPS.

Nothing here touches a file: :func:`fly` returns arrays, and the ``simulate`` stage
(:mod:`pipeline.stages.simulate`) writes them as a run directory.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, fields, replace

import numpy as np
from tqdm import tqdm

from pipeline import seeds
from pipeline.config import Config
from pipeline.controllers import make_controller
from pipeline.controllers.ppo import NumpyPolicy
from pipeline.dynamics import State, make_vehicle, rotor_speeds, specific_force_B, step
from pipeline.errors import ConfigError, UserError
from pipeline.estimators.ekf import (
    Ekf,
    StepMeasurements,
    UpdateCounts,
    VisionMeasurement,
    step_delayed,
)
from pipeline.estimators.ekf_model import EkfModel, consider_covariance, ekf_model
from pipeline.estimators.ekf_state import CONSIDER, GP, N_NAV, SA, NominalState
from pipeline.estimators.ekf_steady import steady_state_covariance
from pipeline.geometry import (
    FloatArray,
    quat_from_rotvec,
    quat_mul,
    quat_normalize,
    quat_to_euler321,
    quat_to_rotmat,
)
from pipeline.motors import motor_step
from pipeline.sensors import Measurements, SensorErrors, SensorModel, SensorStreams, draw_noise
from pipeline.trajectories import make_flight, search_offset_W
from pipeline.wind import wind_series


class FlightDiverged(UserError):
    """The simulated flight left what the model describes (the stage writes nothing)."""


#: beyond these the model (no ground contact, rigid body in free air) no longer describes it
MAX_SPEED_M_S = 100.0
MAX_DISTANCE_M = 1000.0
MAX_RATE_RAD_S = 100.0


def divergence(state: State) -> str | None:
    """Why ``state`` is outside the model, or None: a non-finite value, below the ground plane
    (z < 0: the model has no ground contact), upside down (a tumble: body z below the
    horizon), a speed, distance or rate past :data:`MAX_SPEED_M_S`, :data:`MAX_DISTANCE_M`,
    :data:`MAX_RATE_RAD_S`."""
    x = state.to_vector()
    if not np.all(np.isfinite(x)):
        return "a non-finite state (NaN or inf)"
    if state.p_W[2] < 0.0:
        return f"below the ground (z = {state.p_W[2]:.2f} m): it fell"
    if quat_to_rotmat(state.q_WB)[2, 2] < 0.0:
        return "upside down: it tumbled"
    if np.linalg.norm(state.v_W) > MAX_SPEED_M_S or np.linalg.norm(state.p_W) > MAX_DISTANCE_M:
        return "speed or distance out of bounds"
    if np.linalg.norm(state.omega_B) > MAX_RATE_RAD_S:
        return f"spinning at {np.linalg.norm(state.omega_B):.0f} rad/s"
    return None


@dataclass(frozen=True)
class OnboardEstimate:
    """The onboard filter's estimate at every step (``controller.feedback: estimate|vision``)."""

    x: FloatArray  # (N, 19) p_W, q_WB (wxyz), v_W, b_g, b_a, b_m (rundir.ONBOARD_HEADER)
    std: FloatArray  # (N, 9) standard deviations of δp, δv, δθ [m, m/s, rad]
    P0: FloatArray  # (31, 31) the covariance it started with
    counts: UpdateCounts | None = None  # its updates (vision feedback)


@dataclass(frozen=True)
class VisionLink:
    """The camera of ``controller.feedback: vision``, as the pure loop sees it.

    ``model``: the onboard ``ekf`` (with vision; its latency and its calibration's σ);
    ``ready_steps``: :func:`frame_ready_steps`; ``measure(j, head)``: frame j's pose from the
    flight so far (``head``: :meth:`Flight.head`, every row the frame's exposure needs), or None
    (no board).
    """

    model: EkfModel
    ready_steps: int
    measure: Callable[[int, Flight], VisionMeasurement | None]


def frame_ready_steps(exposure_end_s: float, dt_s: float) -> int:
    """Steps from a frame's stamp to the first step at which it can be rendered: its last
    exposure key ``exposure_end_s`` [s] after the stamp (offset + half the blur window) lies
    within the flight's final rows, i.e. ``ceil(exposure_end_s / dt) + 1`` (the sample at or
    after the key, and the motor forces of that step, which turn the propellers)."""
    return max(0, int(np.ceil(exposure_end_s / dt_s - 1e-9))) + 1


@dataclass(frozen=True)
class Flight:
    """One simulated flight on the system clock ``t_ns`` (N steps)."""

    trajectory: str
    t_ns: np.ndarray  # (N,) int64 [ns]
    X: FloatArray  # (N, 13) state rows: p_W, v_W, q_WB (wxyz), omega_B (State.to_vector)
    U: FloatArray  # (N, 4) motor forces applied from t_k (mean over the step) [N]
    U_cmd: FloatArray  # (N, 4) commanded motor forces [N]
    A_W: FloatArray  # (N, 3) inertial acceleration [m s^-2]
    wind_W: FloatArray  # (N, 3) air velocity held over step k [m s^-1]
    sensors: Measurements
    camera_t_ns: np.ndarray  # (F,) frame timestamps [ns], every ``sim.camera_every_n_steps``
    onboard: OnboardEstimate | None  # None with truth feedback

    @property
    def n_steps(self) -> int:
        return len(self.t_ns)

    def head(self, n: int) -> Flight:
        """The flight's first ``n`` steps (the frames stamped within them; no onboard record):
        what a file writer needs to write the flight so far."""
        s = self.sensors
        gps = s.gps_index < n

        def cut(e: SensorErrors) -> SensorErrors:
            return SensorErrors(e.bias[:n], e.measured[:n])

        return Flight(
            self.trajectory, self.t_ns[:n], self.X[:n], self.U[:n], self.U_cmd[:n],
            self.A_W[:n], self.wind_W[:n],
            Measurements(cut(s.accel), cut(s.gyro), cut(s.mag), s.gps_index[gps],
                         s.gps_p_W[gps], s.gps_v_W[gps]),
            self.camera_t_ns[self.camera_t_ns <= self.t_ns[n - 1]], None,
        )  # fmt: skip

    @property
    def duration_s(self) -> float:
        return int(self.t_ns[-1]) / 1e9


#: steady states already computed in this process, by (model, GPS period, heading): a pure
#: function of them, about 1 s of CPU each (a sweep or a seed study flies many from one heading)
_STEADY_STATES: dict[tuple[object, int, float], FloatArray] = {}


def onboard_covariance(cfg: Config, truth0: State) -> FloatArray:
    """P0 (31, 31) of the onboard filter: the level-hover steady state at the start's heading,
    its attitude std floored at ``controller.estimate_init_attitude_std_rad`` (about 1 s of CPU the
    first time for a model and heading)."""
    model = ekf_model(cfg, use_vision=False)
    every = int(round(cfg.sim.rate_hz / cfg.sensors.gps.rate_hz))
    yaw = float(quat_to_euler321(truth0.q_WB)[2])
    exact = tuple(  # every figure of the model, exactly
        np.ravel(v).tolist() if isinstance(v, np.ndarray) else v
        for v in (getattr(model, f.name) for f in fields(model))
    )
    key = (repr(exact), every, yaw)
    if key not in _STEADY_STATES:
        _STEADY_STATES[key] = steady_state_covariance(model, every, yaw)
    P0 = _STEADY_STATES[key].copy()
    floor = cfg.controller.estimate_init_attitude_std_rad**2
    for i in range(6, 9):  # floor the attitude std (rescaling its row and column)
        if P0[i, i] < floor:
            s = np.sqrt(floor / P0[i, i])
            P0[:, i] *= s
            P0[i, :] *= s
    return P0


def onboard_draw(
    P0: FloatArray, truth0: State, biases0: tuple[FloatArray, FloatArray, FloatArray],
    rng: np.random.Generator, gps_wander0: FloatArray | None = None,
    accel_scale0: FloatArray | None = None,
) -> NominalState:  # fmt: skip
    """The onboard filter's initial state: truth minus one draw ``d`` (δx = truth - estimate).

    ``biases0``: the true gyro, accelerometer and magnetometer biases at t = 0;
    ``gps_wander0``: the receiver's true Gauss-Markov error at t = 0 [m]; ``accel_scale0``: the
    accelerometer's true scale-factor errors []. The filter's estimates of both are zero (what
    GPS alone cannot tell), so their errors are those true values, and a filter that has
    tracked the fixes since before take-off carries them in its navigation states (P0
    correlates δp with δb_gps ≈ -1, and δb_a,z with δs_a,z: in a hover the bias and the scale
    read the same): the navigation error is drawn conditioned on them,
    ``d ~ N(P_nk P_kk⁻¹ k, P_nn - P_nk P_kk⁻¹ P_kn)`` over the known states of positive
    variance. Without any it is the plain draw from P0. 18 normals either way (no intrinsics
    without vision).
    """
    n, P_nn = rng.standard_normal(N_NAV), P0[:N_NAV, :N_NAV]
    known = [(sl, np.asarray(v, float)) for sl, v in ((GP, gps_wander0), (SA, accel_scale0))
             if v is not None]  # fmt: skip
    idx = np.array([i for sl, _ in known for i in range(sl.start, sl.stop)], dtype=np.int64)
    val = np.array([x for _, v in known for x in v])
    keep = np.diag(P0)[idx] > 0.0
    idx, val = idx[keep], val[keep]
    if len(idx):
        P_nk, P_kk = P0[:N_NAV][:, idx], P0[np.ix_(idx, idx)]
        gain = np.linalg.solve(P_kk, P_nk.T).T
        d = gain @ val + np.linalg.cholesky(P_nn - gain @ P_nk.T) @ n
    else:
        d = np.linalg.cholesky(P_nn) @ n
    b_g, b_a, b_m = biases0
    return NominalState(
        truth0.p_W - d[0:3], truth0.v_W - d[3:6],
        quat_normalize(quat_mul(truth0.q_WB, quat_from_rotvec(-d[6:9]))),
        b_g - d[9:12], b_a - d[12:15], b_m - d[15:18], np.zeros(3),
    )  # fmt: skip


def flight_sensors(
    cfg: Config, n: int, rng: dict[str, np.random.Generator] | None = None
) -> SensorModel:
    """The sensors of an ``n``-step flight of ``cfg``, their noise drawn from the run seed's
    streams (``rng``: :func:`pipeline.seeds.spawn_streams` generators already made, else new)."""
    if rng is None:
        rng = {k: np.random.default_rng(s) for k, s in seeds.spawn_streams(cfg.seed).items()}
    streams = SensorStreams(
        rng["accel"], rng["gyro"], rng["mag"], rng["gps"],
        seeds.rng(cfg.seed, "turn_on_bias"), seeds.rng(cfg.seed, "vibration"),
        seeds.rng(cfg.seed, "sensor_errors"),
    )  # fmt: skip
    dt = cfg.sim.dt_s
    noise = draw_noise(cfg.sensors, n, dt, streams)
    return SensorModel(
        cfg.sensors, cfg.disturbances.vibration, noise, n, dt, cfg.vehicle.gravity_m_s2
    )


def fly(
    cfg: Config, traj_name: str, *, policy: NumpyPolicy | None = None, progress: bool = True,
    vision: VisionLink | None = None, clock: dict[str, float] | None = None,
) -> Flight:  # fmt: skip
    """Fly trajectory ``traj_name`` of ``cfg`` for its ``duration_s`` and sample the sensors.

    ``policy`` is the PPO policy a ``controller.kind: ppo`` flight needs (the caller reads it:
    :func:`pipeline.files.policy.flight_policy`); a classical flight needs none. ``vision``: the
    camera a ``controller.feedback: vision`` flight needs (module docstring). ``clock``, if
    given, receives the seconds the onboard filter (``filter_s``) and the controller
    (``controller_s``) took.

    Every random draw comes from the run seed's streams (:mod:`pipeline.seeds`).

    Raises
    ------
    ConfigError
        Unknown trajectory name.
    PolicyError
        A ``ppo`` flight without ``policy``, or one trained for another vehicle.
    ConfigError
        A ``vision`` flight without ``vision``, or one whose latency is shorter than its frames
        need.
    """
    traj = cfg.trajectory(traj_name)
    dt = cfg.sim.dt_s
    n = int(round(traj.duration_s / dt)) + 1
    rng = {k: np.random.default_rng(s) for k, s in seeds.spawn_streams(cfg.seed).items()}
    vehicle = make_vehicle(cfg.vehicle)
    controller = make_controller(cfg.controller, vehicle, dt, policy)
    flight = make_flight(traj, cfg.sim.altitude_m, n, dt, rng["initial_state"])
    dist = cfg.disturbances
    sensors = flight_sensors(cfg, n, rng)
    noise = sensors.noise
    wind = wind_series(dist.wind, cfg.sim.altitude_m, n, dt, seeds.rng(cfg.seed, "wind"))
    still_air = dist.wind.turbulence == "none" and not np.any(dist.wind.mean_W_m_s)
    motor_noise = seeds.rng(cfg.seed, "motors").standard_normal((n, 4))
    feedback = cfg.controller.feedback
    onboard = feedback in ("estimate", "vision")
    if feedback == "vision":
        vision = check_vision_link(vision)

    X = np.empty((n, 13))
    U = np.empty((n, 4))
    U_cmd = np.empty((n, 4))
    A_W = np.empty((n, 3))
    est_x = np.full((n, 19), np.nan)
    est_sd = np.full((n, 9), np.nan)
    state: State = flight.initial
    g = np.array([0.0, 0.0, cfg.vehicle.gravity_m_s2])
    f_motor = np.full(4, vehicle.hover_force_N)  # the motors were holding hover before t = 0
    lo, hi = cfg.vehicle.motor_force_min_N, cfg.vehicle.motor_force_max_N
    t_all = np.arange(n, dtype=np.int64) * cfg.sim.dt_ns
    cam_all = t_all[:: cfg.sim.camera_every_n_steps]

    def partial(k: int) -> Flight:  # rows 0 … k-1 are final
        whole = Flight(traj_name, t_all, X, U, U_cmd, A_W, wind, sensors.measurements(),
                       cam_all, None)  # fmt: skip
        return whole.head(k)

    if onboard:
        ekf = Ekf(ekf_model(cfg, use_vision=False) if vision is None else vision.model)
        counts = UpdateCounts()
        bias0 = (noise.gyro.bias[0], noise.accel.bias[0], noise.mag.bias[0])
        P = onboard_covariance(cfg, state)
        rng_onboard = seeds.rng(cfg.seed, "onboard_estimator")
        x_hat = onboard_draw(P, state, bias0, rng_onboard, noise.gps_wander[0],
                             np.diag(noise.axes.accel_M) - 1.0)  # fmt: skip
        if vision is not None:  # the calibration's error and the print's shape, considered
            m = vision.model
            P[CONSIDER, CONSIDER] = consider_covariance(m.intrinsics_cov_px2, m.board_shape_std_m)
        P0 = P.copy()
    # vision feedback: the filter's buffer of the last L + 1 steps (step 0 too: frame 0's pose
    # is applied there), and the frames' stamps
    history: deque[tuple[int, NominalState, FloatArray, StepMeasurements]] = deque()
    frame_step: dict[int, int] = {}  # the step at which each frame is measured -> the frame
    if vision is not None:
        every = cfg.sim.camera_every_n_steps
        history = deque(maxlen=vision.model.vision_latency_steps + 1)
        z0 = StepMeasurements(np.zeros(3), np.zeros(3), np.zeros(3), None)
        history.append((0, x_hat, P, z0))
        frame_step = {s + vision.ready_steps: j for j, s in enumerate(range(0, n, every))}
    why = divergence(state)
    if why is not None:
        raise FlightDiverged(
            f"the {traj_name} flight starts outside the model: {why} (seed {cfg.seed}): "
            "narrow the start ranges or fly higher"
        )
    for k in tqdm(range(n), desc=f"simulate {traj_name}", unit="step", disable=not progress):
        R_WB = quat_to_rotmat(state.q_WB)
        gyro, mag, fix = sensors.sample_motion(k, state.omega_B, R_WB, state.p_W, state.v_W)
        seen = state
        if vision is not None and k in frame_step:  # a frame's exposure is over: its pose
            j = frame_step[k]
            head = partial(k)
            meas = vision.measure(j, head)
            if meas is not None:
                _stamp_vision(history, j * cfg.sim.camera_every_n_steps, meas)
        t0 = time.perf_counter()
        if onboard:
            if k > 0:
                z = StepMeasurements(sensors.gyro[k - 1], gyro, sensors.accel[k - 1], mag, fix)
                if vision is None:
                    x_hat, P = ekf.step(x_hat, P, z, counts)
                else:
                    x_hat, P = step_delayed(ekf, history, k, x_hat, P, z, counts)
            est_x[k] = np.concatenate(
                [x_hat.p_W, x_hat.q_WB, x_hat.v_W, x_hat.b_g, x_hat.b_a, x_hat.b_m]
            )
            est_sd[k] = np.sqrt(np.diag(P)[:9])
            seen = State(x_hat.p_W, x_hat.v_W, x_hat.q_WB, gyro - x_hat.b_g)
        t1 = time.perf_counter()
        p_ref = flight.p_ref_W[k]
        if vision is not None and counts.vision_used == 0:  # the board not found yet: search
            c = cfg.controller
            p_ref = p_ref + search_offset_W(k * dt - c.search_after_s, c.search_spacing_m,
                                            c.search_speed_m_s, c.search_radius_m,
                                            c.search_climb_m)  # fmt: skip
        u_cmd = np.clip(controller(seen, p_ref), lo, hi)
        if clock is not None:
            t2 = time.perf_counter()
            clock["filter_s"] = clock.get("filter_s", 0.0) + t1 - t0
            clock["controller_s"] = clock.get("controller_s", 0.0) + t2 - t1
        u_mean, f_motor = motor_step(dist.motors, f_motor, u_cmd, dt, motor_noise[k])
        u = np.clip(u_mean, lo, hi)
        w = None if still_air else wind[k]
        X[k], U[k], U_cmd[k] = state.to_vector(), u, u_cmd
        F_B = specific_force_B(vehicle, state, u, w)
        A_W[k] = R_WB @ F_B - g
        sensors.sample_accel(k, F_B, rotor_speeds(vehicle, u))
        if k + 1 < n:
            state = step(vehicle, state, u, dt, cfg.sim.dynamics_substeps, w)
            why = divergence(state)
            if why is not None:
                raise FlightDiverged(
                    f"the {traj_name} flight diverged at t = {(k + 1) * dt:.2f} s: {why} "
                    f"(controller {cfg.controller.kind}, seed {cfg.seed}); nothing was written"
                )
    ob = OnboardEstimate(est_x, est_sd, P0, counts if vision else None) if onboard else None
    return Flight(traj_name, t_all, X, U, U_cmd, A_W, wind, sensors.measurements(), cam_all, ob)


def check_vision_link(vision: VisionLink | None) -> VisionLink:
    """``vision`` if a vision-feedback flight can fly on it (ConfigError otherwise)."""
    if vision is None:
        raise ConfigError(
            "controller.feedback: vision renders the frames as it flies: fly it with "
            "`python -m pipeline fly` (make fly)"
        )
    check_latency(vision.model, vision.ready_steps)
    return vision


def check_latency(model: EkfModel, ready_steps: int) -> None:
    """ConfigError unless a pose ``ready_steps`` after its stamp can reach the filter: the
    vision latency (``model.vision_latency_steps``) is at least that."""
    L = model.vision_latency_steps
    if ready_steps > L:
        dt_ms = 1e3 * model.dt_s
        raise ConfigError(
            f"vision.latency_ms {L * dt_ms:g} is shorter than a frame needs with vision "
            f"feedback: its exposure and read-out end, plus the step that closes it, take "
            f"{ready_steps} steps ({ready_steps * dt_ms:g} ms)"
        )


def _stamp_vision(
    history: deque[tuple[int, NominalState, FloatArray, StepMeasurements]], step: int,
    meas: VisionMeasurement,
) -> None:  # fmt: skip
    """Put frame pose ``meas`` into the filter's buffer at its stamp ``step``."""
    for i, (ki, xi, Pi, zi) in enumerate(history):
        if ki == step:
            history[i] = (ki, xi, Pi, replace(zi, vision=meas))
            return
    raise AssertionError(f"step {step} is no longer in the filter's buffer")  # config rule
