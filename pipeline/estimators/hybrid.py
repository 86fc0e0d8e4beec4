"""The paper's hybrid estimator (§5, eqs. 17-18): vision poses replace the MEMS integrators' state.

Every ``N = sim.camera_every_n_steps`` steps a frame is taken. When the board was found in the
frame stamped ``t_j`` (IMU step ``j``), the position and quaternion from the image *replace* the
propagated ones at step ``j``, and the next integration step starts from them:

    X_{j+1} = X_{j,img} + Ẋ_{j+1} Δt        (paper eq. 17)
    q_{j+1} = q_{j,img} + q̇_{j+1} Δt        (paper eq. 18)

so the estimate stored for step ``j`` is the vision pose itself. On every other step, and when the
board was not found, the propagation is exactly the conventional estimator's (paper eqs. 7-10,
:func:`pipeline.estimators.conventional.mems_step`); with no vision pose at all the hybrid equals
the conventional estimator sample for sample.

Choices the paper leaves open, made here:

- **Velocity** is not replaced (the paper replaces position and attitude only); it keeps the
  accelerometer's integral, so its drift sets how far the position wanders between frames.
- **Latency.** A frame's timestamp is the instant its pose was taken from, and the pose is applied
  at that timestamp, i.e. as if detection were instantaneous (offline evaluation). On board the
  result would arrive ``detect_ms + pnp_ms`` later (reported in Table V); the paper's suggestion of
  a second core does not remove that delay.
- **Initial state** as the conventional estimator (the truth or the sensors' cold start), unless
  the frame at t = 0 is found, which then replaces p0 and q0.
"""

from __future__ import annotations

import numpy as np

from pipeline.errors import InputError
from pipeline.estimators.common import Estimate, SensorLog
from pipeline.estimators.conventional import MemsModel, MemsState, mems_step, step_samples
from pipeline.estimators.vision_input import VisionPoses
from pipeline.geometry import FloatArray


def frame_steps(log_timestamps_ns: np.ndarray, frame_timestamps_ns: np.ndarray) -> np.ndarray:
    """IMU step index of every frame timestamp (InputError if one is not on the IMU clock)."""
    t = np.asarray(log_timestamps_ns)
    f = np.asarray(frame_timestamps_ns)
    idx = np.searchsorted(t, f)
    ok = idx < len(t)
    ok[ok] = t[idx[ok]] == f[ok]
    if not np.all(ok):
        bad = int(f[np.argmin(ok)])
        raise InputError(f"vision pose at {bad} ns is not on the IMU clock")
    return idx


def run_hybrid(
    model: MemsModel,
    log: SensorLog,
    vision: VisionPoses,
    p0_W: FloatArray,
    v0_W: FloatArray,
    q0_WB: FloatArray,
) -> Estimate:
    """Run the hybrid estimator (paper eqs. 17-18) over a whole sensor log.

    Parameters
    ----------
    model : MemsModel
        The conventional estimator's constants (the propagation between frames is the same).
    vision : VisionPoses
        Per-frame vision poses; only the found ones are used.
    p0_W, v0_W, q0_WB : (3,), (3,), (4,)
        Initial position [m], velocity [m s^-1] and attitude (wxyz).

    Returns
    -------
    Estimate
        On the IMU clock; at every found frame's step it equals the vision pose exactly.
    """
    n = len(log.timestamps_ns)
    steps = frame_steps(log.timestamps_ns, vision.timestamps_ns)
    replace_at = np.full(n, -1, dtype=np.int64)
    replace_at[steps[vision.found]] = np.flatnonzero(vision.found)
    P = np.empty((n, 3))
    V = np.empty((n, 3))
    Q = np.empty((n, 4))
    state = MemsState(np.asarray(p0_W, float), np.asarray(v0_W, float), np.asarray(q0_WB, float))
    for k in range(n):
        if k > 0:
            state = mems_step(model, state, *step_samples(model, log, k))
        j = replace_at[k]
        if j >= 0:  # the image's pose replaces the propagated one before the next step
            state = MemsState(vision.p_WB[j].copy(), state.v_W, vision.q_WB[j].copy())
        P[k], V[k], Q[k] = state.p_W, state.v_W, state.q_WB
    return Estimate(log.timestamps_ns.copy(), P, Q, V)
