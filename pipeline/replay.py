"""A recorded trajectory flown as a run: the sensors sample a spline through its poses (pure).

Where :func:`pipeline.flight.fly` integrates the dynamics under a controller, :func:`replay`
takes the motion as given: the poses (a motion-capture flight, a planned path, a EuRoC ground
truth) are splined (:mod:`pipeline.pose_spline`), the spline is sampled on the simulator's grid
(``sim.dt_s``, t = 0 at the first pose, up to the last whole step), and every sensor samples it
exactly as in a simulated flight, from the same seeded streams: the gyroscope the body rate, the
accelerometer the specific force ``R_WBᵀ (a_W + g e_z)`` (what the motion needs, whether or not
this vehicle's rotors could produce it), the magnetometer the attitude, the GPS the position and
velocity, at the configured rates, biases, noise, axis errors and vibration. The camera's frames
are every ``sim.camera_every_n_steps`` steps, on the same clock as the IMU.

The motor forces a run records (truth ``u``: the vibration's rotor speeds come from them) are
the vehicle model's inverse dynamics: the thrust along z_B and the torques that give the
spline's body-z specific force and angular acceleration, through the mixer (eq. 1) with the
model's drag (eqs. 2, 4) in still air. The wind is zero. A motion this vehicle could not fly
needs forces outside the motor range, or a sideways specific force (along x_B, y_B) that the
drag does not give (rotors push along z_B only): :attr:`Replay.infeasible` says for what
fraction of the steps either holds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.config import Config
from pipeline.dynamics import Vehicle, make_vehicle, rotor_speeds
from pipeline.flight import Flight, flight_sensors
from pipeline.geometry import FloatArray, quat_to_rotmat
from pipeline.pose_spline import PoseSpline

#: the trajectory name of an imported run (``config.yaml`` run block)
IMPORTED = "imported"
#: a sideways specific force further than this from the drag's is not this vehicle's [m s^-2]
SIDEWAYS_TOLERANCE_M_S2 = 0.5


@dataclass(frozen=True)
class Replay:
    """An imported flight and what the vehicle model says about it."""

    flight: Flight
    infeasible: float  # fraction of steps out of the motor range or with a sideways force


def inverse_dynamics_forces(
    vehicle: Vehicle, v_B: FloatArray, omega_B: FloatArray, omega_dot_B: FloatArray,
    f_B: FloatArray,
) -> FloatArray:  # fmt: skip
    """Motor forces (N, 4) [N] that give specific force ``f_B`` (its z_B part) and angular
    acceleration ``omega_dot_B`` at body velocity ``v_B`` and rate ``omega_B`` in still air:
    eq. 5 solved for the torques, eq. 2's z drag added to the thrust, the mixer (eq. 1)
    inverted; with the gyroscopic term on, its torque is taken from the rotor speeds of that
    first solution and the mixer inverted again (one fixed-point step)."""
    cfg = vehicle.config
    J = vehicle.J
    cz = vehicle.trans_drag[2]
    thrust = cfg.mass_kg * f_B[:, 2] + cz * np.abs(v_B[:, 2]) * v_B[:, 2]
    J_omega = omega_B @ J.T
    torque = omega_dot_B @ J.T + np.cross(omega_B, J_omega)
    torque += vehicle.rot_drag * np.abs(omega_B) * omega_B
    U = np.column_stack([thrust, torque]) @ vehicle.mixer_inv.T
    if cfg.gyroscopic:  # τ_mixer = τ + ω × H_R, H_R = (0, 0, -I_r w_r)
        w = rotor_speeds(vehicle, U)
        h = -cfg.rotor_inertia_kg_m2 * (-w[:, 0] + w[:, 1] - w[:, 2] + w[:, 3])
        torque = torque + np.column_stack([omega_B[:, 1] * h, -omega_B[:, 0] * h, 0.0 * h])
        U = np.column_stack([thrust, torque]) @ vehicle.mixer_inv.T
    return np.asarray(U)


def replay(cfg: Config, spline: PoseSpline) -> Replay:
    """The flight along ``spline`` sampled on ``cfg``'s grid, with ``cfg``'s sensors and seed.

    The run lasts the whole steps within the spline (``floor(duration / dt) dt``); every
    random draw comes from the run seed's streams, as in :func:`pipeline.flight.fly`.
    """
    dt = cfg.sim.dt_s
    n = int(np.floor(spline.duration_s / dt + 1e-9)) + 1
    t_ns = np.arange(n, dtype=np.int64) * cfg.sim.dt_ns
    m = spline(t_ns * 1e-9)
    R_WB = quat_to_rotmat(m.q_WB)
    g = np.array([0.0, 0.0, cfg.vehicle.gravity_m_s2])
    f_B = np.einsum("nji,nj->ni", R_WB, m.a_W + g)
    v_B = np.einsum("nji,nj->ni", R_WB, m.v_W)
    vehicle = make_vehicle(cfg.vehicle)
    U = inverse_dynamics_forces(vehicle, v_B, m.omega_B, m.omega_dot_B, f_B)
    lo, hi = cfg.vehicle.motor_force_min_N, cfg.vehicle.motor_force_max_N
    drag_B = -vehicle.trans_drag[:2] * np.abs(v_B[:, :2]) * v_B[:, :2] / cfg.vehicle.mass_kg
    sideways = np.linalg.norm(f_B[:, :2] - drag_B, axis=1) > SIDEWAYS_TOLERANCE_M_S2
    infeasible = float(np.mean(np.any((U < lo) | (U > hi), axis=1) | sideways))
    sensors = flight_sensors(cfg, n)
    w_rotors = rotor_speeds(vehicle, U)
    for k in range(n):
        sensors.sample_motion(k, m.omega_B[k], R_WB[k], m.p_W[k], m.v_W[k])
        sensors.sample_accel(k, f_B[k], w_rotors[k])
    X = np.hstack([m.p_W, m.v_W, m.q_WB, m.omega_B])
    flight = Flight(
        IMPORTED, t_ns, X, U, U.copy(), m.a_W, np.zeros((n, 3)), sensors.measurements(),
        t_ns[:: cfg.sim.camera_every_n_steps], None,
    )  # fmt: skip
    return Replay(flight, infeasible)
