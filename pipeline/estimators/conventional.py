"""Conventional MEMS estimator (paper §2): TRIAD attitude and double integration (eqs. 7-10).

Choices the paper leaves open, made here:

- **How TRIAD and eq. 10 combine.** The gyro-propagated quaternion of eq. 10 is blended towards
  the TRIAD attitude with gain ``triad_gain`` (a complementary filter:
  ``q_k = nlerp(q_prop, q_TRIAD, α)``). α = 1 is "attitude from TRIAD" read literally; α = 0 is
  eq. 10 alone. TRIAD takes the accelerometer as the gravity direction, which only holds when
  the vehicle does not accelerate, so a TRIAD sample is used only when the measured specific
  force is within ``triad_accel_gate`` (relative) of g; a small α keeps eq. 10's smoothness while
  TRIAD bounds its drift.
- **Which sample eq. 8 uses** (``accel_sample``). A sample stamped t_k is the specific force
  of the motor forces applied from t_k, so the step from k-1 to k integrates the sample stamped
  k-1 (``previous``, the default, as the ``ekf``), rotated at the step's mid attitude
  (normalised mean of q_{k-1} and q_k). The paper's ``Ẍ_k`` reads as the sample stamped k
  (``current``, kept by ``configs/paper.yaml``): a force that acts only from t_k, one step
  early, so the integrated velocity is off by ``Δt (a(t) - a(0))`` under a changing thrust.
  TRIAD always takes the sample of step k with the magnetometer sample it is paired with.
- **Gravity.** An accelerometer measures specific force, so eq. 7 is ``Ẍ = R_b^I A - G e_z``.
- **Initial state** (``estimators.ekf.initialisation``, shared by every estimator): ``truth``
  starts the integrators from the true p0, v0, q0 (the paper's simulation starts from the known
  state); ``sensors`` (the default) from :func:`cold_start`: TRIAD of the first accelerometer
  and magnetometer samples and the first GPS fix, as a vehicle does that knows nothing else.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from pipeline.config import Config
from pipeline.errors import InputError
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

    F_W = triad_frame(np.asarray(v1_W), np.asarray(v2_W))
    return F_W @ triad_frame(np.asarray(v1_B), np.asarray(v2_B)).T


def triad_frame(a: FloatArray, b: FloatArray) -> FloatArray:
    """Orthonormal triad ``[t1 t2 t3]`` (columns): t1 ∥ a, t2 ∥ a × b, t3 = t1 × t2."""
    t1 = a / np.linalg.norm(a)
    t2 = np.cross(a, b)
    t2 = t2 / np.linalg.norm(t2)
    return np.column_stack([t1, t2, np.cross(t1, t2)])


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
    accel_previous: bool = True  # step k-1 → k integrates sample k-1 (else sample k, the paper)

    @functools.cached_property
    def triad_frame_W(self) -> list[list[float]]:
        """TRIAD's reference triad ``[t1 t2 t3]`` in W (3x3 nested list) for up and the field."""
        R = triad_frame(np.array([0.0, 0.0, 1.0]), self.mag_field_W_mG)
        return R.tolist()  # type: ignore[no-any-return]


def triad_quat(model: MemsModel, accel_B: FloatArray, mag_B: FloatArray) -> FloatArray:
    """Attitude ``q_WB`` from one accelerometer and magnetometer sample (TRIAD)."""
    R = triad(accel_B, mag_B, np.array([0.0, 0.0, 1.0]), model.mag_field_W_mG)
    return rotmat_to_quat(R)


def _unit(x: float, y: float, z: float) -> tuple[float, float, float]:
    n = math.sqrt(x * x + y * y + z * z)
    return x / n, y / n, z / n


def _triad_quat_fast(
    model: MemsModel, a: tuple[float, float, float], m: tuple[float, float, float]
) -> tuple[float, float, float, float]:
    """TRIAD quaternion in scalar arithmetic (same result as :func:`triad_quat`)."""
    t1 = _unit(*a)
    t2 = _unit(a[1] * m[2] - a[2] * m[1], a[2] * m[0] - a[0] * m[2], a[0] * m[1] - a[1] * m[0])
    t3 = (
        t1[1] * t2[2] - t1[2] * t2[1],
        t1[2] * t2[0] - t1[0] * t2[2],
        t1[0] * t2[1] - t1[1] * t2[0],
    )
    W = model.triad_frame_W
    # R_WB = F_W F_B^T, with F = [t1 t2 t3] as columns.
    R = [[W[i][0] * t1[j] + W[i][1] * t2[j] + W[i][2] * t3[j] for j in range(3)] for i in range(3)]
    tr = R[0][0] + R[1][1] + R[2][2]
    if tr > 0.0:
        k = 2.0 * math.sqrt(1.0 + tr)
        q = (0.25 * k, (R[2][1] - R[1][2]) / k, (R[0][2] - R[2][0]) / k, (R[1][0] - R[0][1]) / k)
    elif R[0][0] >= R[1][1] and R[0][0] >= R[2][2]:
        k = 2.0 * math.sqrt(1.0 + R[0][0] - R[1][1] - R[2][2])
        q = ((R[2][1] - R[1][2]) / k, 0.25 * k, (R[0][1] + R[1][0]) / k, (R[0][2] + R[2][0]) / k)
    elif R[1][1] >= R[2][2]:
        k = 2.0 * math.sqrt(1.0 + R[1][1] - R[0][0] - R[2][2])
        q = ((R[0][2] - R[2][0]) / k, (R[0][1] + R[1][0]) / k, 0.25 * k, (R[1][2] + R[2][1]) / k)
    else:
        k = 2.0 * math.sqrt(1.0 + R[2][2] - R[0][0] - R[1][1])
        q = ((R[1][0] - R[0][1]) / k, (R[0][2] + R[2][0]) / k, (R[1][2] + R[2][1]) / k, 0.25 * k)
    return q


def mems_step(
    model: MemsModel, prev: MemsState, gyro_B: FloatArray, accel_B: FloatArray, mag_B: FloatArray,
    accel_step_B: FloatArray | None = None,
) -> MemsState:  # fmt: skip
    """One step of paper eqs. 7-10 from ``prev`` (step k-1) with the samples of step k.

    ``accel_step_B``: the specific force integrated over the step (default ``accel_B``, the
    paper's reading; :func:`run_conventional` passes sample k-1 under ``accel_previous``).
    Scalar arithmetic throughout: this is the estimator's per-step hot path.
    """
    dt = model.dt_s
    wx, wy, wz = gyro_B.tolist()
    ax, ay, az = accel_B.tolist()
    q0, q1, q2, q3 = prev.q_WB.tolist()
    h = 0.5 * dt  # eq. 10: q_k = q_{k-1} + ½ Ω(ω) q_{k-1} Δt
    w = q0 + h * (-wx * q1 - wy * q2 - wz * q3)
    x = q1 + h * (wx * q0 + wz * q2 - wy * q3)
    y = q2 + h * (wy * q0 - wz * q1 + wx * q3)
    z = q3 + h * (wz * q0 + wy * q1 - wx * q2)
    g = model.gravity_m_s2
    quasi_static = abs(math.sqrt(ax * ax + ay * ay + az * az) - g) <= model.triad_accel_gate * g
    if model.triad_gain > 0.0 and quasi_static:
        tw, tx, ty, tz = _triad_quat_fast(model, (ax, ay, az), tuple(mag_B.tolist()))
        if tw * w + tx * x + ty * y + tz * z < 0.0:
            tw, tx, ty, tz = -tw, -tx, -ty, -tz
        a = model.triad_gain
        w, x, y, z = (w + a * (tw - w), x + a * (tx - x), y + a * (ty - y), z + a * (tz - z))
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    rw, rx, ry, rz = w, x, y, z  # the attitude the force is rotated with
    if accel_step_B is not None:  # the force over the step, at the step's mid attitude
        ax, ay, az = accel_step_B.tolist()
        rw, rx, ry, rz = w + q0, x + q1, y + q2, z + q3
        n = math.sqrt(rw * rw + rx * rx + ry * ry + rz * rz)
        rw, rx, ry, rz = rw / n, rx / n, ry / n, rz / n
    # eq. 7: rotate the specific force to W and remove gravity.
    awx = (
        (1 - 2 * (ry * ry + rz * rz)) * ax + 2 * (rx * ry - rw * rz) * ay
        + 2 * (rx * rz + rw * ry) * az
    )  # fmt: skip
    awy = (
        2 * (rx * ry + rw * rz) * ax + (1 - 2 * (rx * rx + rz * rz)) * ay
        + 2 * (ry * rz - rw * rx) * az
    )  # fmt: skip
    awz = (
        2 * (rx * rz - rw * ry) * ax + 2 * (ry * rz + rw * rx) * ay
        + (1 - 2 * (rx * rx + ry * ry)) * az - g
    )  # fmt: skip
    vx, vy, vz = prev.v_W.tolist()
    px, py, pz = prev.p_W.tolist()
    vx, vy, vz = vx + awx * dt, vy + awy * dt, vz + awz * dt  # eq. 8
    p = np.array([px + vx * dt, py + vy * dt, pz + vz * dt])  # eq. 9
    return MemsState(p, np.array([vx, vy, vz]), np.array([w, x, y, z]))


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
        state = mems_step(model, state, *step_samples(model, log, k))
        P[k], V[k], Q[k] = state.p_W, state.v_W, state.q_WB
    return Estimate(log.timestamps_ns.copy(), P, Q, V)


def step_samples(
    model: MemsModel, log: SensorLog, k: int
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray | None]:
    """The samples :func:`mems_step` takes for the step k-1 → k (gyro, accel, mag, integrated)."""
    a_step = log.accel_B[k - 1] if model.accel_previous else None
    return log.gyro_B[k], log.accel_B[k], log.mag_B[k], a_step


def cold_start(model: MemsModel, log: SensorLog) -> tuple[FloatArray, FloatArray, FloatArray]:
    """p0, v0, q0 from the sensors alone: the first GPS fix and TRIAD of the first samples.

    Raises
    ------
    InputError
        No GPS fix at the first IMU sample.
    """
    if not len(log.gps_timestamps_ns) or log.gps_timestamps_ns[0] != log.timestamps_ns[0]:
        raise InputError("a cold start needs a GPS fix at the first IMU sample")
    q0 = triad_quat(model, log.accel_B[0], log.mag_B[0])
    return log.gps_p_W[0].copy(), log.gps_v_W[0].copy(), q0


def mems_model(cfg: Config) -> MemsModel:
    """The conventional estimator's constants from a run's config."""
    c = cfg.estimators.conventional
    return MemsModel(
        cfg.sim.dt_s, cfg.vehicle.gravity_m_s2, np.asarray(cfg.sensors.mag_field_W_mG, float),
        c.triad_gain, c.triad_accel_gate, c.accel_sample == "previous",
    )  # fmt: skip
