"""Motor and propeller response: a first-order lag and thrust noise between command and force.

A brushless motor with its propeller does not produce a commanded force at once: the force
follows ``τ ḟ = u_cmd - f`` (time constant ``disturbances.motors.time_constant_s``). With the
command held over a system step Δt from the force ``f_k`` at its start, exactly

    f_{k+1} = u + (f_k - u) e^{-Δt/τ}
    f̄_k     = u + (f_k - u) (τ / Δt) (1 - e^{-Δt/τ})      (the mean force over the step)

and the dynamics hold ``f̄_k (1 + σ n_k)`` over the step (``n_k ~ N(0, 1)`` per motor on the
``motors`` stream, σ = ``thrust_noise_frac``), clipped to the motor range, so the impulse over
every step is exact. τ = 0 is the paper's instantaneous motor (``f̄_k = u``).
"""

from __future__ import annotations

import math

from pipeline.config import MotorConfig
from pipeline.geometry import FloatArray


def motor_step(
    cfg: MotorConfig, f_W: FloatArray, u_cmd: FloatArray, dt_s: float, noise: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Mean force over the step (before clipping) and the force at its end [N] (module docs).

    Parameters
    ----------
    f_W : (4,) force of each motor at the step's start [N] (ignored when τ = 0)
    u_cmd : (4,) commanded forces, held over the step [N]
    noise : (4,) standard normal draws of the step
    """
    tau = cfg.time_constant_s
    if tau > 0.0:
        decay = math.exp(-dt_s / tau)
        mean = u_cmd + (f_W - u_cmd) * (tau / dt_s * (1.0 - decay))
        end = u_cmd + (f_W - u_cmd) * decay
    else:
        mean, end = u_cmd, u_cmd
    if cfg.thrust_noise_frac > 0.0:
        mean = mean * (1.0 + cfg.thrust_noise_frac * noise)
    return mean, end
