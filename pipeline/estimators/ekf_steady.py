"""The onboard filter's start: the covariance a GPS-aided ``ekf`` settles to in a level hover.

Used to start the onboard filter of ``controller.feedback: estimate`` and ``vision``
(:func:`pipeline.flight.onboard_covariance`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pipeline.estimators.ekf import Ekf
from pipeline.estimators.ekf_model import EkfModel, initial_covariance
from pipeline.estimators.ekf_state import (
    GP,
    N_ERR,
    P_,
    TH,
    V_,
    NominalState,
    propagate_covariance,
    transition,
    update_covariance,
)
from pipeline.geometry import FloatArray, quat_to_rotmat, skew


def steady_state_covariance(
    model: EkfModel, gps_every_steps: int, yaw_rad: float = 0.0, duration_s: float = 120.0
) -> FloatArray:
    """The covariance (31, 31) a filter without vision settles to in a level hover at a heading.

    The filter is run on measurements that agree exactly with its state (zero residuals), so
    only the covariance recursion acts: what an onboard filter running since before take-off
    carries. It is run in the heading frame (yaw 0, the field rotated by ``-yaw_rad``), and the
    world-frame blocks δp, δv are rotated back. About 12,000 covariance steps (≈ 0.3 s of CPU).
    Used to start the onboard ``gps_ekf`` of ``controller.feedback: estimate``.
    """
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    model = dataclasses.replace(model, mag_field_W_mG=Rz.T @ model.mag_field_W_mG)
    z3 = np.zeros(3)
    x = NominalState(z3, z3, np.array([1.0, 0.0, 0.0, 0.0]), z3, z3, z3, z3)
    nav = np.concatenate([
        np.full(3, model.gps_fix_std_m), np.full(3, model.gps_velocity_std_m_s),
        np.full(3, model.triad_attitude_std_rad),
    ])  # fmt: skip
    P = initial_covariance(model, nav, True)
    ekf = Ekf(dataclasses.replace(model, use_vision=False, gate_probability=1.0))
    # The state stays at x (zero residuals: no correction, the reset the identity), so each
    # step is the same map of P alone: Ekf.step's covariance, bit for bit, 10 x cheaper.
    Phi = transition(model, quat_to_rotmat(x.q_WB), z3, np.array([0.0, 0.0, model.gravity_m_s2]))
    if model.use_magnetometer:
        ekf.H_mag[:, TH] = skew(quat_to_rotmat(x.q_WB).T @ model.mag_field_W_mG)
    for k in range(1, int(round(duration_s / model.dt_s)) + 1):
        P = propagate_covariance(P, Phi, ekf.q_diag)
        if model.use_magnetometer:
            P = update_covariance(P, ekf.H_mag, ekf.R_mag)
        if model.use_gps and k % gps_every_steps == 0:
            P = update_covariance(P, ekf.H_gps, ekf.R_gps)
    T = np.eye(N_ERR)
    T[P_, P_] = Rz
    T[V_, V_] = Rz
    T[GP, GP] = Rz  # the receiver's error is a world-frame vector too
    return T @ P @ T.T
