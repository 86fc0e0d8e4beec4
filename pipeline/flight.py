"""The simulation loop: a controller flies a trajectory; the sensors sample the flight (pure).

The controller flies on ground truth; the estimators run and are scored offline by the
``evaluate`` stage. Nothing here touches a file: :func:`fly` returns arrays, and the ``simulate``
stage (:mod:`pipeline.stages.simulate`) writes them as a run directory.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from pipeline import seeds
from pipeline.config import Config
from pipeline.controllers import make_controller
from pipeline.dynamics import State, make_vehicle, specific_force_B, step
from pipeline.geometry import FloatArray, quat_to_rotmat
from pipeline.sensors import Measurements, SensorStreams, simulate_sensors
from pipeline.trajectories import make_flight


@dataclass(frozen=True)
class Flight:
    """One simulated flight on the system clock ``t_ns`` (N steps)."""

    trajectory: str
    t_ns: np.ndarray  # (N,) int64 [ns]
    X: FloatArray  # (N, 13) state rows: p_W, v_W, q_WB (wxyz), omega_B (State.to_vector)
    U: FloatArray  # (N, 4) motor forces applied from t_k [N]
    A_W: FloatArray  # (N, 3) inertial acceleration [m s^-2]
    sensors: Measurements
    camera_t_ns: np.ndarray  # (F,) frame timestamps [ns], every ``sim.camera_every_n_steps``

    @property
    def n_steps(self) -> int:
        return len(self.t_ns)

    @property
    def duration_s(self) -> float:
        return int(self.t_ns[-1]) / 1e9


def fly(cfg: Config, traj_name: str, *, progress: bool = True) -> Flight:
    """Fly trajectory ``traj_name`` of ``cfg`` for its ``duration_s`` and sample the sensors.

    Every random draw comes from the run seed's streams (:mod:`pipeline.seeds`).

    Raises
    ------
    ConfigError
        Unknown trajectory name.
    """
    traj = cfg.trajectory(traj_name)
    dt = cfg.sim.dt_s
    n = int(round(traj.duration_s / dt)) + 1
    rng = {k: np.random.default_rng(s) for k, s in seeds.spawn_streams(cfg.seed).items()}
    vehicle = make_vehicle(cfg.vehicle)
    controller = make_controller(cfg.controller, vehicle, dt)
    flight = make_flight(traj, cfg.sim.altitude_m, n, dt, rng["initial_state"])

    X = np.empty((n, 13))
    U = np.empty((n, 4))
    F_B = np.empty((n, 3))
    A_W = np.empty((n, 3))
    state: State = flight.initial
    g = np.array([0.0, 0.0, cfg.vehicle.gravity_m_s2])
    for k in tqdm(range(n), desc=f"simulate {traj_name}", unit="step", disable=not progress):
        u = np.clip(
            controller(state, flight.p_ref_W[k]),
            cfg.vehicle.motor_force_min_N, cfg.vehicle.motor_force_max_N,
        )  # fmt: skip
        X[k], U[k] = state.to_vector(), u
        F_B[k] = specific_force_B(vehicle, state, u)
        A_W[k] = quat_to_rotmat(state.q_WB) @ F_B[k] - g
        if k + 1 < n:
            state = step(vehicle, state, u, dt, cfg.sim.dynamics_substeps)

    R_WB = quat_to_rotmat(X[:, 6:10])
    sens = simulate_sensors(
        cfg.sensors, dt, F_B, X[:, 10:13], R_WB, X[:, 0:3], X[:, 3:6],
        SensorStreams(rng["accel"], rng["gyro"], rng["mag"], rng["gps"]),
    )  # fmt: skip
    t_ns = np.arange(n, dtype=np.int64) * cfg.sim.dt_ns
    return Flight(traj_name, t_ns, X, U, A_W, sens, t_ns[:: cfg.sim.camera_every_n_steps])
