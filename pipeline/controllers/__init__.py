"""Controllers acting on the four motor forces.

A controller is a callable ``controller(state: State, p_ref_W: (3,)) -> u (4,) [N]`` that drives
all 12 states (position, velocity, Euler angles, body rates) to the hover set-point ``p_ref_W``
with zero velocity, level attitude, zero yaw and zero rates.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Protocol

import numpy as np

from pipeline.config import ControllerConfig
from pipeline.dynamics import State, Vehicle
from pipeline.errors import PolicyError
from pipeline.geometry import FloatArray

if TYPE_CHECKING:
    from pipeline.controllers.ppo import NumpyPolicy


class Controller(Protocol):
    def __call__(self, state: State, p_ref_W: FloatArray) -> FloatArray: ...


def error_state(state: State, p_ref_W: FloatArray) -> FloatArray:
    """The 12 states about the set-point: ``[p - p_ref, v, roll, pitch, yaw, omega_B]``.

    Its Euclidean norm is the paper's convergence criterion (≤ 0.01 counts as converged).
    """
    w, x, y, z = state.q_WB.tolist()  # unit quaternion; scalar form of quat_to_euler321
    euler = (
        math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
        math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x)))),
        math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)),
    )
    out = np.empty(12)
    out[0:3] = state.p_W - p_ref_W
    out[3:6] = state.v_W
    out[6:9] = euler
    out[9:12] = state.omega_B
    return out


def make_controller(
    cfg: ControllerConfig, vehicle: Vehicle, dt_s: float, policy: NumpyPolicy | None = None
) -> Controller:
    """Build the configured controller: ``classical`` LQR, or ``ppo`` flying ``policy`` (read
    by the caller: :func:`pipeline.files.policy.flight_policy`).

    Raises
    ------
    PolicyError
        ``kind: ppo`` without a policy, or one trained for another vehicle.
    """
    if cfg.kind == "classical":
        from pipeline.controllers.classical import LqrController

        return LqrController.design(vehicle, cfg.lqr, dt_s)
    from pipeline.controllers.ppo import policy_controller

    if policy is None:
        raise PolicyError(f"controller.kind ppo needs its policy ({cfg.ppo_policy})")
    return policy_controller(policy, vehicle, cfg.ppo_policy)
