"""Conventional MEMS estimator (paper §2): TRIAD attitude and double integration (eqs. 7-10).

Choices the paper leaves open, made here:

- **How TRIAD and eq. 10 combine.** The gyro-propagated quaternion of eq. 10 is blended towards
  the TRIAD attitude with gain ``triad_gain`` (a complementary filter:
  ``q_k = nlerp(q_prop, q_TRIAD, α)``). α = 1 is "attitude from TRIAD" read literally; α = 0 is
  eq. 10 alone. TRIAD takes the accelerometer as the gravity direction, which only holds when
  the vehicle does not accelerate, so a TRIAD sample is used only when the measured specific
  force is within ``triad_accel_gate`` (relative) of g; a small α keeps eq. 10's smoothness while
  TRIAD bounds its drift.
- **Which sample eq. 8 uses.** The step from k-1 to k uses the samples stamped k (the newest
  one available when the estimate for k is formed), as the paper's ``Ẍ_k``.
- **Gravity.** An accelerometer measures specific force, so eq. 7 is ``Ẍ = R_b^I A - G e_z``.
- **Initial state.** The integrators start from the true initial position, velocity and
  attitude (the paper's simulation starts from the known initial state; a random start is
  usually a manoeuvre, where TRIAD's gravity assumption fails); nothing else comes from the truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.config import Config
from pipeline.estimators.common import Estimate, SensorLog
from pipeline.geometry import FloatArray, rotmat_to_quat


def triad(v1_B: FloatArray, v2_B: FloatArray, v1_W: FloatArray, v2_W: FloatArray) -> FloatArray:
    """TRIAD (Black 1964): rotation ``R_WB`` from two vector pairs; ``v1`` is trusted most.

    Parameters
    ----------
    v1_B, v2_B : (3,)
        The two vectors measured in the body frame (e.g. specific force and magnetic field).
    v1_W, v2_W : (3,)
        The same vectors' reference directions in the world frame.
    """

    def frame(a: FloatArray, b: FloatArray) -> FloatArray:
        t1 = a / np.linalg.norm(a)
        t2 = np.cross(a, b)
        t2 = t2 / np.linalg.norm(t2)
        return np.column_stack([t1, t2, np.cross(t1, t2)])

    return frame(np.asarray(v1_W), np.asarray(v2_W)) @ frame(np.asarray(v1_B), np.asarray(v2_B)).T


@dataclass(frozen=True)
class MemsState:
    """What the conventional integrator carries from step to step."""

    p_W: FloatArray  # (3,) [m]
    v_W: FloatArray  # (3,) [m s^-1]
    q_WB: FloatArray  # (4,) wxyz


@dataclass(frozen=True)
class MemsModel:
    """Constants of the conventional estimator."""

    dt_s: float
    gravity_m_s2: float
    mag_field_W_mG: FloatArray  # (3,)
    triad_gain: float
    triad_accel_gate: float  # use TRIAD only if | |a| - g | <= gate * g


def triad_quat(model: MemsModel, accel_B: FloatArray, mag_B: FloatArray) -> FloatArray:
    """Attitude ``q_WB`` from one accelerometer and magnetometer sample (TRIAD)."""
    R = triad(accel_B, mag_B, np.array([0.0, 0.0, 1.0]), model.mag_field_W_mG)
    return rotmat_to_quat(R)


def mems_step(
    model: MemsModel, prev: MemsState, gyro_B: FloatArray, accel_B: FloatArray, mag_B: FloatArray
) -> MemsState:
    """One step of paper eqs. 7-10 from ``prev`` (step k-1) with the samples of step k."""
    dt = model.dt_s
    wx, wy, wz = gyro_B
    q0, q1, q2, q3 = prev.q_WB
    q_dot = 0.5 * np.array(
        [
            -wx * q1 - wy * q2 - wz * q3,
            wx * q0 + wz * q2 - wy * q3,
            wy * q0 - wz * q1 + wx * q3,
            wz * q0 + wy * q1 - wx * q2,
        ]
    )
    q = prev.q_WB + q_dot * dt  # eq. 10
    g = model.gravity_m_s2
    quasi_static = abs(float(np.linalg.norm(accel_B)) - g) <= model.triad_accel_gate * g
    if model.triad_gain > 0.0 and quasi_static:
        q_t = triad_quat(model, accel_B, mag_B)
        if np.dot(q_t, q) < 0.0:
            q_t = -q_t
        q = (1.0 - model.triad_gain) * q + model.triad_gain * q_t
    q = q / np.linalg.norm(q)
    w, x, y, z = q
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    a_W = R @ accel_B
    a_W[2] -= model.gravity_m_s2  # eq. 7
    v = prev.v_W + a_W * dt  # eq. 8
    p = prev.p_W + v * dt  # eq. 9
    return MemsState(p, v, q)


def run_conventional(
    model: MemsModel, log: SensorLog, p0_W: FloatArray, v0_W: FloatArray, q0_WB: FloatArray
) -> Estimate:
    """Run the conventional estimator over a whole sensor log.

    Parameters
    ----------
    p0_W, v0_W, q0_WB : (3,), (3,), (4,)
        Initial position [m], velocity [m s^-1] and attitude (wxyz): the integrators' start.
    """
    n = len(log.timestamps_ns)
    P = np.empty((n, 3))
    V = np.empty((n, 3))
    Q = np.empty((n, 4))
    state = MemsState(np.asarray(p0_W, float), np.asarray(v0_W, float), np.asarray(q0_WB, float))
    P[0], V[0], Q[0] = state.p_W, state.v_W, state.q_WB
    for k in range(1, n):
        state = mems_step(model, state, log.gyro_B[k], log.accel_B[k], log.mag_B[k])
        P[k], V[k], Q[k] = state.p_W, state.v_W, state.q_WB
    return Estimate(log.timestamps_ns.copy(), P, Q, V)


def mems_model(cfg: Config) -> MemsModel:
    """The conventional estimator's constants from a run's config."""
    c = cfg.estimators.conventional
    return MemsModel(
        cfg.sim.dt_s, cfg.vehicle.gravity_m_s2, np.asarray(cfg.sensors.mag_field_W_mG, float),
        c.triad_gain, c.triad_accel_gate,
    )  # fmt: skip
