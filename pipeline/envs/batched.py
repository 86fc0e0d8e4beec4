"""The dynamics of :mod:`pipeline.dynamics`, vectorised over a batch of N vehicles.

Training PPO needs millions of steps; :func:`pipeline.dynamics.derivatives` is written with
scalar arithmetic for one vehicle (≈150 µs per RK4 substep in Python), so the training vector
environment integrates all its vehicles at once with these array versions of the *same*
equations (paper eqs. 1-6 with the corrections documented in :mod:`pipeline.dynamics`). They are
not a second model: ``tests/test_ppo_env.py`` checks that :func:`step_batch` matches
:func:`pipeline.dynamics.step` to 1e-9 over random flights, and the controller is validated on
:func:`pipeline.dynamics.step` itself.

Flat state rows are ``[p_W (3), v_W (3), q_WB wxyz (4), omega_B (3)]`` as in
:meth:`pipeline.dynamics.State.to_vector`.
"""

from __future__ import annotations

import numpy as np

from pipeline.dynamics import Vehicle
from pipeline.geometry import FloatArray, quat_to_euler321


def derivatives_batch(vehicle: Vehicle, x: FloatArray, u: FloatArray) -> FloatArray:
    """Time derivative of N flat states.

    Parameters
    ----------
    vehicle : Vehicle
        Vehicle constants.
    x : (N, 13) array
        Flat states.
    u : (N, 4) array
        Motor forces [N] (already clipped to the motor range).

    Returns
    -------
    (N, 13) array
        ``dx/dt``, row by row equal to :func:`pipeline.dynamics.derivatives`.
    """
    cfg = vehicle.config
    vx, vy, vz = x[:, 3], x[:, 4], x[:, 5]
    q0, q1, q2, q3 = x[:, 6], x[:, 7], x[:, 8], x[:, 9]
    wx, wy, wz = x[:, 10], x[:, 11], x[:, 12]
    f, mx, my, mz = (u @ vehicle.mixer.T).T  # [thrust, m_x, m_y, m_z] per vehicle, eq. 1
    r00 = 1 - 2 * (q2 * q2 + q3 * q3)
    r01 = 2 * (q1 * q2 - q0 * q3)
    r02 = 2 * (q1 * q3 + q0 * q2)
    r10 = 2 * (q1 * q2 + q0 * q3)
    r11 = 1 - 2 * (q1 * q1 + q3 * q3)
    r12 = 2 * (q2 * q3 - q0 * q1)
    r20 = 2 * (q1 * q3 - q0 * q2)
    r21 = 2 * (q2 * q3 + q0 * q1)
    r22 = 1 - 2 * (q1 * q1 + q2 * q2)
    # Body-frame translational drag (eq. 2), rotated to W, plus gravity (eq. 3).
    bx = r00 * vx + r10 * vy + r20 * vz
    by = r01 * vx + r11 * vy + r21 * vz
    bz = r02 * vx + r12 * vy + r22 * vz
    cx, cy, cz = vehicle.trans_drag
    fx = -cx * np.abs(bx) * bx
    fy = -cy * np.abs(by) * by
    fz = f - cz * np.abs(bz) * bz
    m = cfg.mass_kg
    out = np.empty_like(x)
    out[:, 0:3] = x[:, 3:6]
    out[:, 3] = (r00 * fx + r01 * fy + r02 * fz) / m
    out[:, 4] = (r10 * fx + r11 * fy + r12 * fz) / m
    out[:, 5] = (r20 * fx + r21 * fy + r22 * fz) / m - cfg.gravity_m_s2
    # Torques: mixer, rotational drag (eq. 4), gyroscopic -ω × H_R.
    dx, dy, dz = vehicle.rot_drag
    tx = mx - dx * np.abs(wx) * wx
    ty = my - dy * np.abs(wy) * wy
    tz = mz - dz * np.abs(wz) * wz
    if cfg.gyroscopic:
        s = np.sqrt(np.maximum(u, 0.0) / cfg.thrust_coeff_N_s2)  # rotor speeds [rad/s]
        h = -cfg.rotor_inertia_kg_m2 * (-s[:, 0] + s[:, 1] - s[:, 2] + s[:, 3])
        tx = tx - wy * h
        ty = ty + wx * h
    # Euler's equation (eq. 5): ω̇ = J⁻¹ (τ - ω × J ω).
    w = x[:, 10:13]
    jw = w @ vehicle.J.T
    g = np.stack(
        [
            tx - (wy * jw[:, 2] - wz * jw[:, 1]),
            ty - (wz * jw[:, 0] - wx * jw[:, 2]),
            tz - (wx * jw[:, 1] - wy * jw[:, 0]),
        ],
        axis=1,
    )
    out[:, 10:13] = g @ vehicle.J_inv.T
    # Quaternion kinematics (eq. 6 with the ½).
    out[:, 6] = 0.5 * (-wx * q1 - wy * q2 - wz * q3)
    out[:, 7] = 0.5 * (wx * q0 + wz * q2 - wy * q3)
    out[:, 8] = 0.5 * (wy * q0 - wz * q1 + wx * q3)
    out[:, 9] = 0.5 * (wz * q0 + wy * q1 - wx * q2)
    return out


def step_batch(
    vehicle: Vehicle, x: FloatArray, u: FloatArray, dt_s: float, substeps: int = 1
) -> FloatArray:
    """Advance N flat states by ``dt_s`` (RK4, zero-order hold), as :func:`pipeline.dynamics.step`.

    Parameters
    ----------
    x : (N, 13) array
        Flat states; not modified.
    u : (N, 4) array
        Motor forces [N]; clipped to the motor range here, as in :func:`~pipeline.dynamics.step`.
    dt_s : float
        Step [s].
    substeps : int
        Equal RK4 substeps; the quaternions are renormalised after each.

    Returns
    -------
    (N, 13) array
        The new states.
    """
    c = vehicle.config
    u = np.clip(np.asarray(u, dtype=np.float64), c.motor_force_min_N, c.motor_force_max_N)
    h = dt_s / substeps
    for _ in range(substeps):
        k1 = derivatives_batch(vehicle, x, u)
        k2 = derivatives_batch(vehicle, x + 0.5 * h * k1, u)
        k3 = derivatives_batch(vehicle, x + 0.5 * h * k2, u)
        k4 = derivatives_batch(vehicle, x + h * k3, u)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        x[:, 6:10] /= np.sqrt(np.sum(x[:, 6:10] ** 2, axis=1, keepdims=True))
    return x


def error_state_batch(x: FloatArray, p_ref_W: FloatArray) -> FloatArray:
    """:func:`pipeline.controllers.error_state` of N flat states ``x`` (N, 13) -> (N, 12)."""
    return np.concatenate(
        [x[:, 0:3] - p_ref_W, x[:, 3:6], quat_to_euler321(x[:, 6:10]), x[:, 10:13]], axis=1
    )
