"""Classical controller: discrete LQR about hover on the 12-state linearisation.

The model is linearised numerically at hover from :func:`pipeline.dynamics.derivatives` (so it
is the project's own dynamics, drag and gyroscopic terms included), discretised with the
zero-order-hold exponential at the system rate, and the discrete Riccati equation gives the
gain. The state fed to the gain is the 12-vector of :func:`pipeline.controllers.error_state`
with the position and velocity errors clipped to configured norms, which keeps the commanded
tilt moderate from far-away starts; the motor forces are clipped to their range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from pipeline.config import LqrConfig
from pipeline.controllers import error_state
from pipeline.dynamics import State, Vehicle, derivatives
from pipeline.geometry import FloatArray, euler321_to_quat, quat_to_euler321


def _x13_from_x12(x12: FloatArray) -> FloatArray:
    q = euler321_to_quat(x12[6], x12[7], x12[8])
    return np.concatenate([x12[0:3], x12[3:6], q, x12[9:12]])


def _f12(vehicle: Vehicle, x12: FloatArray, u: FloatArray) -> FloatArray:
    """12-state derivative (Euler-angle rates by finite difference of the attitude)."""
    x13 = _x13_from_x12(x12)
    d = derivatives(vehicle, x13, u)
    h = 1e-6
    q_next = x13[6:10] + h * d[6:10]
    e_dot = (quat_to_euler321(q_next) - x12[6:9]) / h
    return np.concatenate([d[0:6], e_dot, d[10:13]])


def linearize_hover(vehicle: Vehicle) -> tuple[FloatArray, FloatArray]:
    """Continuous-time ``A`` (12x12) and ``B`` (12x4) at hover (central differences)."""
    x0 = np.zeros(12)
    u0 = np.full(4, vehicle.hover_force_N)
    eps = 1e-5
    A = np.zeros((12, 12))
    B = np.zeros((12, 4))
    for i in range(12):
        dx = np.zeros(12)
        dx[i] = eps
        A[:, i] = (_f12(vehicle, x0 + dx, u0) - _f12(vehicle, x0 - dx, u0)) / (2 * eps)
    for i in range(4):
        du = np.zeros(4)
        du[i] = eps
        B[:, i] = (_f12(vehicle, x0, u0 + du) - _f12(vehicle, x0, u0 - du)) / (2 * eps)
    return A, B


@dataclass(frozen=True)
class LqrController:
    """``u = u_hover - K x̃`` with the clipped error state x̃."""

    vehicle: Vehicle
    K: FloatArray  # (4, 12)
    cfg: LqrConfig

    @staticmethod
    def design(vehicle: Vehicle, cfg: LqrConfig, dt_s: float) -> LqrController:
        """Solve the discrete LQR for the configured weights at step ``dt_s``."""
        A, B = linearize_hover(vehicle)
        n, m = A.shape[0], B.shape[1]
        M = np.zeros((n + m, n + m))
        M[:n, :n], M[:n, n:] = A * dt_s, B * dt_s
        E = scipy.linalg.expm(M)
        Ad, Bd = E[:n, :n], E[:n, n:]
        q = [cfg.q_position] * 3 + [cfg.q_velocity] * 3 + [cfg.q_angle] * 2 + [cfg.q_yaw]
        q += [cfg.q_rate] * 3
        Q = np.diag(q)
        R = np.eye(m) * cfg.r_force
        P = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
        K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
        return LqrController(vehicle, K, cfg)

    def __call__(self, state: State, p_ref_W: FloatArray) -> FloatArray:
        x = error_state(state, p_ref_W)
        x[0:3] = _clip_norm(x[0:3], self.cfg.max_position_error_m)
        x[3:6] = _clip_norm(x[3:6], self.cfg.max_velocity_error_m_s)
        u = self.vehicle.hover_force_N - self.K @ x
        c = self.vehicle.config
        return np.clip(u, c.motor_force_min_N, c.motor_force_max_N)

    def forces_batch(self, e: FloatArray) -> FloatArray:
        """Motor forces (n, 4) [N] of error states ``e`` (n, 12): :meth:`__call__` for many
        vehicles at once (``pipeline.controllers.validation.final_norms_batch`` flies them)."""
        x = np.array(e, dtype=np.float64)
        x[:, 0:3] = _clip_norm_rows(x[:, 0:3], self.cfg.max_position_error_m)
        x[:, 3:6] = _clip_norm_rows(x[:, 3:6], self.cfg.max_velocity_error_m_s)
        u = self.vehicle.hover_force_N - x @ self.K.T
        c = self.vehicle.config
        return np.clip(u, c.motor_force_min_N, c.motor_force_max_N)


def _clip_norm_rows(v: FloatArray, limit: float) -> FloatArray:
    n = np.linalg.norm(v, axis=1, keepdims=True)
    return np.where(n <= limit, v, v * (limit / np.maximum(n, 1e-300)))


def _clip_norm(v: FloatArray, limit: float) -> FloatArray:
    n = float(np.linalg.norm(v))
    return v if n <= limit else v * (limit / n)
