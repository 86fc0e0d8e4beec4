"""The dynamics of :mod:`pipeline.dynamics`, vectorised over a batch of N vehicles.

Training PPO needs millions of steps, so the training vector environment integrates all its
vehicles at once: :func:`pipeline.dynamics.rates` (paper eqs. 1-6) is written with arithmetic
that works on Python floats and NumPy arrays alike, and this module feeds it arrays of N
vehicles. There is one model, not two: ``tests/test_ppo_env.py`` checks that
:func:`step_batch` matches :func:`pipeline.dynamics.step` to 1e-9 over random flights, and
the controller is validated on :func:`pipeline.dynamics.step` itself.

Flat state rows are ``[p_W (3), v_W (3), q_WB wxyz (4), omega_B (3)]`` as in
:meth:`pipeline.dynamics.State.to_vector`.
"""

from __future__ import annotations

import numpy as np

from pipeline.dynamics import Vehicle, rates, rk4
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
    w_r = np.zeros(len(x))
    if cfg.gyroscopic:
        s = np.sqrt(np.maximum(u, 0.0) / cfg.thrust_coeff_N_s2)  # rotor speeds [rad/s]
        w_r = -s[:, 0] + s[:, 1] - s[:, 2] + s[:, 3]
    wrench = (u @ vehicle.mixer.T).T  # [thrust, m_x, m_y, m_z] per vehicle, eq. 1
    cols = list(x.T)  # 13 (N,) columns
    out = rates(vehicle, cols[3:6], cols[6:10], cols[10:13], list(wrench), w_r)
    return np.stack(out, axis=1)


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
    return rk4(derivatives_batch, vehicle, x, u, dt_s, substeps)


def error_state_batch(x: FloatArray, p_ref_W: FloatArray) -> FloatArray:
    """:func:`pipeline.controllers.error_state` of N flat states ``x`` (N, 13) -> (N, 12)."""
    return np.concatenate(
        [x[:, 0:3] - p_ref_W, x[:, 3:6], quat_to_euler321(x[:, 6:10]), x[:, 10:13]], axis=1
    )
