"""The error-state model of our EKF (:mod:`pipeline.estimators.ekf`): state, propagation, update.

:class:`NominalState` is the nominal state ``(p_W [m], v_W [m/s], q_WB (wxyz), b_g [rad/s],
b_a [m/s²], b_m [mG], b_gps_W [m], s_a [])``; the error state has ``N_ERR`` = 31 components:
the 18 of a navigation filter ``(δp, δv, δθ, δb_g, δb_a, δb_m)`` in the slices ``P_, V_, TH,
BG, BA, BM``, the receiver's error ``GP``, the accelerometer's scale factors ``SA`` and the seven
consider states of a vision pose's run-constant
errors (``KC`` the intrinsics', ``BS`` the print's shape), the attitude error in the
body frame, ``q_true = q ⊗ Exp(δθ)``. :func:`propagate` advances state and covariance by one
IMU step (the error dynamics' Jacobian F, ``Φ = I + F Δt + ½ (F Δt)²``,
``P = Φ P Φᵀ + Q_d``); :func:`update` applies one measurement given its residual, its Jacobian
H and its covariance (χ² gate, Joseph form, injection and reset);
:func:`attitude_residual` is the attitude error convention. The equations are in the
docstring of :mod:`pipeline.estimators.ekf`, where :class:`~pipeline.estimators.ekf.Ekf`
builds the measurement models (H and R of vision, GPS and magnetometer).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.estimators.ekf_model import EkfModel
from pipeline.estimators.vision_input import N_CONSIDER
from pipeline.geometry import (
    FloatArray,
    quat_conj,
    quat_from_rotvec,
    quat_mul,
    quat_normalize,
    quat_to_rotmat,
    quat_to_rotvec,
    skew,
)

N_ERR = 31
N_NAV = 18  # p, v, θ and the three IMU/compass biases: the states a navigation filter has
#: the receiver's wander GP and the accelerometer's scale factors SA follow the navigation states
P_, V_, TH, BG, BA, BM, GP, SA = (slice(3 * i, 3 * i + 3) for i in range(8))
#: the calibrated intrinsics' error (δf_x, δf_y, δc_x, δc_y) [px]
KC = slice(24, 28)
#: the print's shape (curl, sag, lift) [m]
#: (:func:`pipeline.estimators.vision_input.board_shape_modes`)
BS = slice(28, 31)
#: the pose's rows (δp, δθ) in the error state: what a vision pose measures
POSE = np.r_[0:3, 6:9]
#: the consider states (Schmidt): never updated, their uncertainty carried; a vision pose's
#: run-constant errors, in :data:`pipeline.estimators.vision_input.N_CONSIDER`'s order
CONSIDER = slice(N_ERR - N_CONSIDER, N_ERR)
assert KC.start == CONSIDER.start and BS.stop == CONSIDER.stop


@dataclass(frozen=True)
class NominalState:
    """The filter's nominal state at one step."""

    p_W: FloatArray  # (3,) [m]
    v_W: FloatArray  # (3,) [m/s]
    q_WB: FloatArray  # (4,) wxyz
    b_g: FloatArray  # (3,) gyro bias [rad/s]
    b_a: FloatArray  # (3,) accelerometer bias [m/s²]
    b_m: FloatArray  # (3,) magnetometer bias [mG]
    b_gps_W: FloatArray  # (3,) GPS position error (Gauss-Markov) [m]
    #: (3,) accelerometer scale-factor error per axis [] (the sensitivity's: ``a_m = (1 + s) a``)
    s_a: FloatArray = field(default_factory=lambda: np.zeros(3))


_DIAG = np.diag_indices(N_ERR)


def propagate(
    model: EkfModel,
    x: NominalState,
    P: FloatArray,
    gyro_B: FloatArray,
    accel_B: FloatArray,
    q_diag: FloatArray,
) -> tuple[NominalState, FloatArray]:
    """One IMU step: nominal state and covariance from step k-1 to k.

    Parameters
    ----------
    gyro_B, accel_B : (3,)
        The step's angular rate [rad/s] (mean of the samples stamped k-1 and k) and specific
        force [m/s²] (the sample stamped k-1), biases and scale factors not yet removed.
    q_diag : (31,)
        ``process_noise(model)``.
    """
    dt = model.dt_s
    w = gyro_B - x.b_g
    a = (accel_B - x.b_a) / (1.0 + x.s_a)
    q = quat_normalize(quat_mul(x.q_WB, quat_from_rotvec(w * dt)))
    R = quat_to_rotmat(x.q_WB)
    # R at mid-step, R Exp(ω Δt/2) ≈ R (I + [ω Δt/2]×): the dropped term is O(|ω Δt|²/8) ≤ 1e-5.
    a_W = R @ (a + 0.5 * dt * (skew(w) @ a))
    a_W[2] -= model.gravity_m_s2
    p = x.p_W + x.v_W * dt + 0.5 * a_W * dt * dt
    v = x.v_W + a_W * dt
    P_new = propagate_covariance(P, transition(model, R, w, a), q_diag)
    b_gps = x.b_gps_W * model.gps_decay
    return NominalState(p, v, q, x.b_g, x.b_a, x.b_m, b_gps, x.s_a), P_new


def transition(model: EkfModel, R_WB: FloatArray, w_B: FloatArray, a_B: FloatArray) -> FloatArray:
    """Φ (31, 31) of one step: the error state's transition at attitude ``R_WB``, bias-free
    rate ``w_B`` [rad/s] and corrected specific force ``a_B`` [m/s²] (second order in F Δt)."""
    dt = model.dt_s
    F: FloatArray = np.zeros((N_ERR, N_ERR))
    F[P_, V_] = np.eye(3)
    F[V_, TH] = -R_WB @ skew(a_B)
    F[V_, BA] = -R_WB
    F[V_, SA] = -R_WB * a_B  # -R diag(a): a scale error reads (1 + s) a
    F[TH, TH] = -skew(w_B)
    F[TH, BG] = -np.eye(3)
    Fdt = F * dt
    Phi: FloatArray = np.asarray(np.eye(N_ERR) + Fdt + 0.5 * Fdt @ Fdt, dtype=np.float64)
    Phi[GP, GP] = np.eye(3) * model.gps_decay  # Gauss-Markov: exp(-Δt/τ) (1: white GPS)
    return Phi


def propagate_covariance(P: FloatArray, Phi: FloatArray, q_diag: FloatArray) -> FloatArray:
    """``Φ P Φᵀ + diag(q)``."""
    P_new = Phi @ P @ Phi.T
    P_new[_DIAG] += q_diag
    return P_new


def inv3(S: FloatArray) -> FloatArray:
    """Inverse of a 3x3 matrix by the adjugate (cheaper than LAPACK at 100 Hz)."""
    (a, b, c), (d, e, f), (g, h, i) = S.tolist()
    adj = np.array(
        [
            [e * i - f * h, c * h - b * i, b * f - c * e],
            [f * g - d * i, a * i - c * g, c * d - a * f],
            [d * h - e * g, b * g - a * h, a * e - b * d],
        ]
    )
    return adj / (a * adj[0, 0] + b * adj[1, 0] + c * adj[2, 0])


def update(
    x: NominalState,
    P: FloatArray,
    residual: FloatArray,
    H: FloatArray,
    R_meas: FloatArray,
    gate_chi2: float,
) -> tuple[NominalState, FloatArray, bool]:
    """One EKF update with Mahalanobis gating, injection and reset (Schmidt for the consider
    states: their gain rows are zero, the Joseph form keeps P right for that gain).

    Parameters
    ----------
    residual : (m,)
        ``z - h(x)`` (the attitude part as a body-frame rotation vector).
    H : (m, 31)
        Jacobian of ``h`` with respect to the error state.
    R_meas : (m, m)
        Measurement covariance.
    gate_chi2 : float
        Reject when ``rᵀ S⁻¹ r`` exceeds this (``inf`` disables the gate).

    Returns
    -------
    x, P, accepted
    """
    PHt = P @ H.T
    S = H @ PHt + R_meas
    S_inv = inv3(S) if S.shape == (3, 3) else np.linalg.inv(S)
    if float(residual @ S_inv @ residual) > gate_chi2:
        return x, P, False
    K = _gain(PHt, S_inv)
    dx = K @ residual
    P = _joseph(P, K, H, R_meas)
    x = NominalState(
        x.p_W + dx[P_],
        x.v_W + dx[V_],
        quat_normalize(quat_mul(x.q_WB, quat_from_rotvec(dx[TH]))),
        x.b_g + dx[BG],
        x.b_a + dx[BA],
        x.b_m + dx[BM],
        x.b_gps_W + dx[GP],
        x.s_a + dx[SA],
    )
    G = np.eye(N_ERR)
    G[TH, TH] -= 0.5 * skew(dx[TH])
    P = G @ P @ G.T
    return x, 0.5 * (P + P.T), True


def _gain(PHt: FloatArray, S_inv: FloatArray) -> FloatArray:
    """The Schmidt gain ``P Hᵀ S⁻¹``, its consider rows zero."""
    K = PHt @ S_inv
    K[CONSIDER] = 0.0
    return K


def _joseph(P: FloatArray, K: FloatArray, H: FloatArray, R_meas: FloatArray) -> FloatArray:
    """``(I - K H) P (I - K H)ᵀ + K R Kᵀ``: right for any gain, the Schmidt one too."""
    IKH = np.eye(N_ERR) - K @ H
    return IKH @ P @ IKH.T + K @ R_meas @ K.T


def update_covariance(P: FloatArray, H: FloatArray, R_meas: FloatArray) -> FloatArray:
    """P after an update whose residual is zero (the state does not move, the reset is the
    identity): :func:`update`'s covariance, bit for bit, without its state arithmetic."""
    PHt = P @ H.T
    S = H @ PHt + R_meas
    S_inv = inv3(S) if S.shape == (3, 3) else np.linalg.inv(S)
    P = _joseph(P, _gain(PHt, S_inv), H, R_meas)
    return 0.5 * (P + P.T)


def attitude_residual(q_WB: FloatArray, q_meas_WB: FloatArray) -> FloatArray:
    """Body-frame rotation vector ``Log(q⁻¹ ⊗ q_meas)`` [rad] (the attitude error convention)."""
    return quat_to_rotvec(quat_mul(quat_conj(q_WB), q_meas_WB))
